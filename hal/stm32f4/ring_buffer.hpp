#pragma once
// Single-producer single-consumer byte queue, lock-free: one side may be an
// interrupt, the other the main loop. Fixed capacity (a power of two), static
// storage, never blocks: push() on a full queue drops the byte and counts it.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

namespace ballwheel::hal::stm32f4 {

template <std::size_t Capacity>
class RingBuffer {
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0, "a power of two");

 public:
  /// Producer side. False (and the byte dropped) when full.
  bool push(std::uint8_t b) {
    const std::uint32_t head = head_.load(std::memory_order_relaxed);
    const std::uint32_t tail = tail_.load(std::memory_order_acquire);
    if (head - tail >= Capacity) {
      dropped_.store(dropped_.load(std::memory_order_relaxed) + 1U, std::memory_order_relaxed);
      return false;
    }
    data_[head & (Capacity - 1)] = b;
    head_.store(head + 1U, std::memory_order_release);
    return true;
  }
  /// Consumer side. False when empty.
  bool pop(std::uint8_t& b) {
    const std::uint32_t tail = tail_.load(std::memory_order_relaxed);
    const std::uint32_t head = head_.load(std::memory_order_acquire);
    if (head == tail) return false;
    b = data_[tail & (Capacity - 1)];
    tail_.store(tail + 1U, std::memory_order_release);
    return true;
  }
  [[nodiscard]] bool empty() const {
    return head_.load(std::memory_order_acquire) == tail_.load(std::memory_order_acquire);
  }
  [[nodiscard]] std::size_t free_space() const {
    return Capacity - (head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire));
  }
  [[nodiscard]] std::uint32_t dropped() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  std::array<std::uint8_t, Capacity> data_{};
  std::atomic<std::uint32_t> head_{0};
  std::atomic<std::uint32_t> tail_{0};
  std::atomic<std::uint32_t> dropped_{0};
};

}  // namespace ballwheel::hal::stm32f4
