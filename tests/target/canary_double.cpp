// Canary for the no-double check: one double multiplication, which on the
// single-precision Cortex-M4F links libgcc's __aeabi_dmul (and the conversions
// __aeabi_f2d, __aeabi_d2f). The test target.no_double_check_bites expects
// stm32f4_report.py no-double to reject this image.
extern "C" void TIM2_IRQHandler() {}
extern "C" void USART1_IRQHandler() {}

volatile float g_input = 1.5F;
volatile float g_output = 0.0F;

int main() {
  const double x = static_cast<double>(g_input);
  g_output = static_cast<float>(x * 1.000000001);
  return 0;
}
