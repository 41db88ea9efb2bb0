#pragma once
// Static storage for an object constructed in main() (no heap), for the
// images' loops and links that need the parameters loaded at boot.
// Calling context: emplace() once from main() in thread mode, before the
// interrupts that use the object are enabled. Never destroyed.

#include <cstddef>
#include <new>
#include <utility>

namespace ballwheel::target {

template <class T>
class Late {
 public:
  template <class... Args>
  T& emplace(Args&&... args) {
    object_ = new (storage_) T(std::forward<Args>(args)...);
    return *object_;
  }
  T& operator*() const { return *object_; }
  T* operator->() const { return object_; }

 private:
  alignas(T) std::byte storage_[sizeof(T)]{};
  T* object_ = nullptr;
};

}  // namespace ballwheel::target
