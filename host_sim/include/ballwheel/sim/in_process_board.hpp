#pragma once
// The board image's processor-in-the-loop side (pil::PilServer with the
// app::Application and a ControlLoop on pil::LinkPeripherals), compiled for
// the host and reached over an in-process byte link: what the PIL image runs,
// minus the cross compiler, the USART and the board's timer. The tests
// compare it tick by tick with the local loop; `ballwheel-sim run --loop pil
// --port inprocess` measures the host's own cost per PIL tick with it.
//
// The board's clock is the caller's: each read() that finds nothing to answer
// advances it by one period (timer_period()), so a host that stops sending
// sees the board's link time-out after PilStart::timeout_ticks reads.
//
// Host only; single-threaded.

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>

#include "ballwheel/sim/pil.hpp"

namespace ballwheel::sim {

class InProcessBoard final : public ByteStream {
 public:
  /// A board booted with the parameters' defaults (as an image with an empty
  /// parameter sector).
  InProcessBoard();
  ~InProcessBoard() override;

  void write(std::span<const std::uint8_t> bytes) override;
  std::size_t read(std::span<std::uint8_t> out, std::chrono::milliseconds timeout) override;

  /// n periods of the board's tick timer without anything from the host.
  void advance_periods(std::uint32_t n);
  /// Bytes written to the board as they are, bypassing the framing (a corrupt frame).
  void inject_bytes(std::span<const std::uint8_t> bytes);
  /// The loop's mode and fault now, and the server's counts.
  [[nodiscard]] firmware::Telemetry telemetry() const;
  [[nodiscard]] std::uint32_t ticks_run() const;
  [[nodiscard]] std::uint32_t stale_frames() const;
  /// Periods of the board's tick timer since construction (advance_periods()
  /// and reads that found nothing to answer).
  [[nodiscard]] std::uint64_t periods() const { return periods_; }

 private:
  struct Impl;
  void pump();
  std::unique_ptr<Impl> impl_;
  std::uint64_t periods_ = 0;
};

}  // namespace ballwheel::sim
