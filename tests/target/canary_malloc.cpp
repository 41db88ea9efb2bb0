// Canary for the no-heap link rule: this image calls malloc, so its link must
// fail ("undefined reference to `__wrap_malloc'"). Built only by the test
// target.malloc_link_fails (BALLWHEEL_TARGET_CANARIES=ON).
#include <cstdlib>

extern "C" void TIM2_IRQHandler() {}
extern "C" void USART1_IRQHandler() {}

int main() {
  void* volatile p = std::malloc(16);
  return p != nullptr ? 0 : 1;
}
