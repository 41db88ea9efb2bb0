#pragma once
// Processor in the loop, the board's side (docs/pil.md): the image runs its
// ControlLoop on sensors that arrive over the link and answers with what the
// loop wrote. The loop is the same ControlLoop::tick() as on the rig; only its
// hal::Peripherals backend (LinkPeripherals) and its tick source differ.
//
//   host                               board (this file)
//   PilStart  ------------------------> a new loop from the parameters in use,
//             <------------------------ PilStartAck   the wheel's reference, arm
//   PilSensor k ----------------------> LinkPeripherals::load(), ControlLoop::tick()
//             <------------------------ PilActuator k (DAC code, enable, telemetry)
//
// Two clocks (PilStart::clock):
//   lockstep   a tick runs when a sensor frame arrives: handle() queues it, the
//              main loop sees take_tick_request() and pends the TIM2
//              interrupt, which calls run_pending(); the period count is the host's.
//   real time  TIM2's 1 kHz update runs the tick (timer_period()) on the latest
//              frame; a tick without a new frame is late (counted, reported in
//              every PilActuator); the period count is the board's own.
// Link faults, latched by the loop (ControlLoop::report_fault()), with 0 V and
// the amplifier off from that tick on:
//   kLinkTimeout  no sensor frame for more than PilStart::timeout_ticks board
//                 periods (timer_period() counts them in both clocks); the
//                 board then runs one tick on its own (kPilUnsolicited) so
//                 that its 0 V is written and reported at once;
//   kLinkCorrupt  a frame the deframer drops (COBS, CRC, truncated, oversized),
//                 a sensor payload that is not a PilSensor, or a sensor tick
//                 out of sequence (a frame lost or repeated), during a session.
//
// Contexts: handle(), corrupt_frame() and poll() in thread mode (the main
// loop, inside and after Application::poll()); timer_period() and
// run_pending() in the tick interrupt (one priority: they never preempt each
// other). Between them only SPSC queues and atomics. No heap, no exceptions,
// float only; compiles for the host, where the tests run it over an
// in-process byte link. handle() makes no indirect call (it only queues; the
// answers go out from poll()), so the image's stack bound stays computable.

#include <atomic>
#include <cstdint>
#include <optional>

#include "ballwheel/app/application.hpp"
#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/spsc_queue.hpp"
#include "ballwheel/hal/peripherals.hpp"
#include "ballwheel/link/messages.hpp"

namespace ballwheel::pil {

/// hal::Peripherals over the link: what the loop reads is the latest
/// PilSensor's, what it writes is kept for the PilActuator answer. Every
/// method is a load or a store (well inside the interface's 2 us).
// final, never deleted through hal::Peripherals (protected destructor).
class LinkPeripherals final : public hal::Peripherals {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  LinkPeripherals() = default;

  /// Tick context, before ControlLoop::tick(): this tick's sensors and the
  /// period count the loop's first read returns (lockstep: the host's; real
  /// time: the board's). The outputs are cleared to 0 V, amplifier off.
  void load(const link::PilSensor& s, std::uint16_t period_count);

  /// What the latest tick wrote.
  [[nodiscard]] std::uint16_t dac_code() const { return dac_code_; }
  [[nodiscard]] bool amplifier_enabled() const { return enabled_; }
  [[nodiscard]] bool completed() const { return completed_; }

  // ---- hal::Peripherals (from ControlLoop::tick()) ----
  std::uint16_t encoder_count() override { return in_.encoder_count; }
  std::uint16_t ball_adc_code() override { return in_.adc_code; }
  bool ball_sample_fresh() override { return (in_.flags & link::kPilSampleFresh) != 0U; }
  bool encoder_index(std::uint16_t& count) override;
  bool main_loop_ran() override { return (in_.flags & link::kPilMainLoopRan) != 0U; }
  void write_motor_dac(std::uint16_t code) override { dac_code_ = code; }
  void set_amplifier_enabled(bool enabled) override { enabled_ = enabled; }
  /// The first read of a tick returns the loaded count; later reads return
  /// it +1 when the frame says the period ended during the tick (kPilOverrun).
  std::uint16_t tick_period_count() override;
  void tick_completed() override { completed_ = true; }

 private:
  link::PilSensor in_{};
  std::uint16_t period_count_ = 0;
  std::uint8_t period_reads_ = 0;
  bool index_pending_ = false;
  std::uint16_t dac_code_ = 0;
  bool enabled_ = false;
  bool completed_ = false;
};

// final, never deleted through app::LinkExtension (whose destructor is protected).
class PilServer final : public app::LinkExtension {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  static constexpr std::size_t kSensorQueue = 8;    ///< frames waiting for their tick (lockstep)
  static constexpr std::size_t kActuatorQueue = 8;  ///< answers waiting for the port

  /// `loop` holds the ControlLoop on `hw` that `app` drives; a PilStart
  /// rebuilds it in place from its own configuration (the parameters in use).
  PilServer(std::optional<firmware::ControlLoop>& loop, LinkPeripherals& hw, app::Application& app);

  // ---- thread mode ----
  bool handle(const link::FrameView& f) override;
  void corrupt_frame() override;
  /// Sends a PilStartAck and the queued answers that fit the port (after
  /// Application::poll()).
  void poll();
  /// Whether a sensor frame waits for its tick: the caller then pends the
  /// tick interrupt (board: NVIC set-pending of TIM2). Clears the request.
  [[nodiscard]] bool take_tick_request();

  // ---- tick interrupt ----
  /// Every period of the board's tick timer (TIM2 update, 1 ms): the link's
  /// time-out in both clocks; with the real-time clock, the tick itself.
  /// Budget: the tick's (~1000 instructions) plus ~150 for the frame's copy.
  void timer_period();
  /// Lockstep: runs the tick of the oldest queued sensor frame, if any (and
  /// pends itself again when more wait). Same budget.
  void run_pending();

  /// The board's cycle counter (optional; without it the answers carry 0):
  /// now() a count, since(c) the counts elapsed since c. With it, every
  /// answer's telemetry.tick_cycles is its tick's cost in the tick interrupt
  /// (LinkPeripherals::load(), ControlLoop::tick(), the answer built), and
  /// frame_cycles what note_frame_cycles() last gave. Call once before the
  /// tick interrupt starts.
  struct CycleCounter {
    std::uint32_t (*now)() = nullptr;
    std::uint32_t (*since)(std::uint32_t start) = nullptr;
  };
  void set_cycle_counter(CycleCounter c) { cycles_ = c; }

  // ---- thread mode: the main loop's measurement of its own frame work ----
  /// Sensor frames handle() took and answers poll() sent, since boot: a main
  /// loop pass that changed either moved a frame.
  [[nodiscard]] std::uint32_t frames_moved() const { return frames_in_ + answers_out_; }
  /// The cost of such a pass, the tick interrupt's time taken out [core
  /// cycles]: carried in the next answers' frame_cycles.
  void note_frame_cycles(std::uint32_t cycles) { frame_cycles_.store(cycles, std::memory_order_relaxed); }
  /// The tick interrupt's measured cost summed since boot (modulo 2^32) [core cycles].
  [[nodiscard]] std::uint32_t tick_cycles_total() const { return tick_cycles_total_.load(std::memory_order_relaxed); }

  // ---- either (relaxed atomics) ----
  [[nodiscard]] bool session_active() const { return active_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint32_t late_frames() const { return late_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint32_t answers_dropped() const { return dropped_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint32_t ticks_run() const { return ticks_.load(std::memory_order_relaxed); }

 private:
  void run_tick(const link::PilSensor& s, bool new_frame, bool unsolicited);
  void apply_start();

  std::optional<firmware::ControlLoop>& loop_;
  LinkPeripherals& hw_;
  app::Application& app_;

  // Thread mode -> tick.
  firmware::SpscQueue<link::PilSensor, kSensorQueue> sensors_{};
  link::PilStart start_{};  ///< written by thread mode only while start_pending_ is false
  std::atomic<bool> start_pending_{false};
  std::atomic<bool> corrupt_{false};  ///< a corrupt frame during the session
  std::atomic<bool> tick_requested_{false};
  // Tick -> thread mode.
  firmware::SpscQueue<link::PilActuator, kActuatorQueue> answers_{};
  std::atomic<bool> active_{false};  ///< a session started (and the loop rebuilt)
  std::atomic<bool> lockstep_{true};  ///< the session's clock (mirror of clock_ for thread mode)
  std::atomic<bool> balancing_{false};
  std::atomic<std::uint32_t> late_{0};
  std::atomic<std::uint32_t> dropped_{0};
  std::atomic<std::uint32_t> ticks_{0};

  // Cost measurement (set_cycle_counter()).
  CycleCounter cycles_{};
  std::atomic<std::uint32_t> frame_cycles_{0};       ///< thread mode -> tick
  std::atomic<std::uint32_t> tick_cycles_total_{0};  ///< tick -> thread mode
  std::uint32_t frames_in_ = 0;    ///< thread mode: sensor frames queued
  std::uint32_t answers_out_ = 0;  ///< thread mode: answers written

  // Thread-mode state.
  link::PilActuator answer_{};  ///< popped, not yet written
  bool have_answer_ = false;
  link::PilStartAck ack_{};     ///< to send (before any answer)
  bool ack_pending_ = false;

  // Tick-interrupt state.
  link::PilClock clock_ = link::PilClock::kLockstep;
  std::uint16_t timeout_ticks_ = 0;
  std::uint32_t silent_periods_ = 0;  ///< board periods since the latest sensor frame
  bool timed_out_ = false;            ///< reported for this silence
  bool have_frame_ = false;           ///< a sensor frame of this session arrived
  link::PilSensor latest_{};          ///< the latest frame (real time: what a late tick runs on)
  std::uint32_t expected_tick_ = 0;   ///< the next PilSensor::tick in sequence
  std::uint16_t board_periods_ = 0;   ///< the board's own period count (real time)
  bool frame_since_period_ = false;   ///< a frame arrived since the previous timer period
};

}  // namespace ballwheel::pil
