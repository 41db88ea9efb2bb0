#pragma once
// A single-producer single-consumer queue of fixed capacity, lock-free: one
// side may be the tick interrupt, the other thread mode. push() on a full
// queue and pop() on an empty one return false and change nothing; neither
// ever waits. The producer writes the slot, then publishes it with a release
// store of head; the consumer reads head with acquire before it reads the slot
// (and the same for tail the other way), so a slot is never read while it is
// written. std::atomic<std::uint32_t> loads and stores are plain LDR/STR on the
// Cortex-M4: no lock, no LDREX/STREX loop.
//
// Static storage (no heap), no exceptions; push and pop copy one T.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

namespace ballwheel::firmware {

template <class T, std::size_t N>
class SpscQueue {
  static_assert(N >= 2 && (N & (N - 1)) == 0, "the capacity is a power of two");
  static_assert(std::atomic<std::uint32_t>::is_always_lock_free);

 public:
  static constexpr std::size_t kCapacity = N;

  /// Producer side: false (and nothing queued) when full.
  bool push(const T& item) {
    const std::uint32_t head = head_.load(std::memory_order_relaxed);
    const std::uint32_t tail = tail_.load(std::memory_order_acquire);
    if (head - tail >= N) return false;
    slots_[head & (N - 1U)] = item;
    head_.store(head + 1U, std::memory_order_release);
    return true;
  }

  /// Consumer side: false when empty.
  bool pop(T& out) {
    const std::uint32_t tail = tail_.load(std::memory_order_relaxed);
    const std::uint32_t head = head_.load(std::memory_order_acquire);
    if (head == tail) return false;
    out = slots_[tail & (N - 1U)];
    tail_.store(tail + 1U, std::memory_order_release);
    return true;
  }

  /// Items queued now (either side; a snapshot).
  [[nodiscard]] std::size_t size() const {
    // tail first: head can only have grown since, so the difference is never negative.
    const std::uint32_t tail = tail_.load(std::memory_order_acquire);
    return head_.load(std::memory_order_acquire) - tail;
  }
  [[nodiscard]] bool empty() const { return size() == 0; }

 private:
  std::array<T, N> slots_{};
  std::atomic<std::uint32_t> head_{0};
  std::atomic<std::uint32_t> tail_{0};
};

}  // namespace ballwheel::firmware
