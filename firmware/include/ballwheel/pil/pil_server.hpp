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
//   PilStop   ------------------------> the session ends, the loop idle again
//             <------------------------ PilStopAck (after every answer before it)
//
// A session lasts from its PilStart to a PilStop, to the link's time-out, or
// to the next PilStart (which ends a session that is not balancing). Between
// sessions and after them the application's requests (parameters, commands)
// are served as on the rig: at the next tick, or at once when no tick is due
// (take_tick_request() pends the tick interrupt for them). A sensor frame
// outside a session gets Nack kNoSession; frames queued for a session that
// ended are dropped, never run in the next one.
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
//                 that its 0 V is written and reported at once, and the
//                 session ends there;
//   kLinkCorrupt  a frame the deframer drops (COBS, CRC, truncated, oversized),
//                 a sensor payload that is not a PilSensor, or a sensor tick
//                 out of sequence (a frame lost or repeated), during a session.
//
// Contexts: handle(), corrupt_frame(), poll(), take_tick_request() and
// idle() in thread mode (the main loop, inside and after
// Application::poll()); timer_period() and run_pending() in the tick
// interrupt (one priority: they never preempt each other; the tick runs to
// its end before thread mode goes on). Between them only SPSC queues and
// atomics. A new session's loop is prepared (filter design, ~1 KB of stack)
// in thread mode; the tick only copies it in. No heap, no exceptions,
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
  /// rebuilds it in place from the parameters in use (app.loop_config()).
  PilServer(std::optional<firmware::ControlLoop>& loop, LinkPeripherals& hw, app::Application& app);

  // ---- thread mode ----
  bool handle(const link::FrameView& f) override;
  void corrupt_frame() override;
  /// Prepares a started session's loop (the filter design) and hands it to
  /// the tick, then sends the PilStartAck, the queued answers that fit the
  /// port and the PilStopAck, in that order (after Application::poll()).
  void poll();
  /// Whether the tick interrupt has work now: a sensor frame waiting for its
  /// tick (lockstep), a session to start or stop, or the application's
  /// requests when no tick is due (between sessions, or a lockstep session
  /// waiting for its host). The caller then pends the tick interrupt (board:
  /// NVIC set-pending of TIM2), whose run_pending() does it.
  [[nodiscard]] bool take_tick_request();
  /// Whether poll() has nothing it could send now (the main loop's check
  /// before it sleeps, with take_tick_request() false). A few loads.
  [[nodiscard]] bool idle() const;

  // ---- tick interrupt ----
  /// Every period of the board's tick timer (TIM2 update, 1 ms): the link's
  /// time-out in both clocks; with the real-time clock, the tick itself.
  /// Budget: the tick's (~1000 instructions) plus ~150 for the frame's copy.
  void timer_period();
  /// Every entry of the tick interrupt, after timer_period(): applies a
  /// pending start or stop, runs the tick of the oldest queued sensor frame
  /// (lockstep; it pends itself again when more wait), or else applies the
  /// application's queued requests. Same budget; a start or a stop copies
  /// the prepared configuration into a new loop (~400 B, no filter design).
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
  /// Whether the tick runs a session now.
  [[nodiscard]] bool session_active() const { return running_.load(std::memory_order_relaxed) != 0U; }
  [[nodiscard]] std::uint32_t late_frames() const { return late_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint32_t answers_dropped() const { return dropped_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint32_t ticks_run() const { return ticks_.load(std::memory_order_relaxed); }
  /// Sensor frames of an ended session that its tick never ran (discarded).
  [[nodiscard]] std::uint32_t stale_frames() const { return stale_.load(std::memory_order_relaxed); }

 private:
  /// A sensor frame and the session it was received in (thread mode's number).
  struct Queued {
    link::PilSensor sensor{};
    std::uint8_t session = 0;
  };
  /// Thread mode: a session started and not ended (the tick may not have applied the start yet).
  [[nodiscard]] bool in_session() const;
  [[nodiscard]] bool handle_sensor(const link::FrameView& f);
  [[nodiscard]] bool handle_start(const link::FrameView& f);
  [[nodiscard]] bool handle_stop(const link::FrameView& f);
  /// Tick, while a session runs: the oldest queued frame of it (those of an
  /// ended session, still queued, are dropped and counted).
  bool pop_current(link::PilSensor& s);
  void run_tick(const link::PilSensor& s, bool new_frame, bool unsolicited);
  void apply_start();
  /// Tick: the running session ends; the loop is rebuilt idle, as a start leaves it.
  void end_session(link::PilEnd how);

  std::optional<firmware::ControlLoop>& loop_;
  LinkPeripherals& hw_;
  app::Application& app_;

  // Thread mode -> tick.
  firmware::SpscQueue<Queued, kSensorQueue> sensors_{};
  /// The session to start, its number and its loop's configuration, prepared
  /// in thread mode (the filter design); written by thread mode only while no
  /// session runs and start_pending_ is false, read by the tick only while
  /// one runs or start_pending_ is true.
  link::PilStart start_{};
  std::uint8_t start_session_ = 0;
  firmware::PreparedConfig prepared_{};
  std::atomic<bool> start_pending_{false};
  std::atomic<bool> stop_pending_{false};
  std::atomic<bool> corrupt_{false};  ///< a corrupt frame during the session
  std::atomic<bool> tick_requested_{false};
  // Tick -> thread mode.
  firmware::SpscQueue<link::PilActuator, kActuatorQueue> answers_{};
  /// The session the tick runs (start_session_ once applied; 0: none).
  /// apply_start() stores it before it clears start_pending_.
  std::atomic<std::uint8_t> running_{0};
  std::atomic<std::uint8_t> last_end_{static_cast<std::uint8_t>(link::PilEnd::kNoSession)};  ///< link::PilEnd
  std::atomic<std::uint32_t> session_ticks_{0};  ///< ticks of the running or the latest session
  std::atomic<bool> balancing_{false};
  std::atomic<std::uint32_t> late_{0};
  std::atomic<std::uint32_t> dropped_{0};
  std::atomic<std::uint32_t> ticks_{0};
  std::atomic<std::uint32_t> stale_{0};

  // Cost measurement (set_cycle_counter()).
  CycleCounter cycles_{};
  std::atomic<std::uint32_t> frame_cycles_{0};       ///< thread mode -> tick
  std::atomic<std::uint32_t> tick_cycles_total_{0};  ///< tick -> thread mode
  std::uint32_t frames_in_ = 0;    ///< thread mode: sensor frames queued
  std::uint32_t answers_out_ = 0;  ///< thread mode: answers written

  // Thread-mode state.
  bool start_requested_ = false;  ///< a PilStart taken; poll() prepares its loop and publishes it
  std::uint8_t session_ = 0;     ///< the latest session started (1..255, then 1 again)
  bool open_ = false;            ///< session_ started and no PilStop since
  bool lockstep_ = true;         ///< session_'s clock
  link::PilActuator answer_{};  ///< popped, not yet written
  bool have_answer_ = false;
  link::PilStartAck ack_{};     ///< to send (before any answer)
  bool ack_pending_ = false;
  link::PilStopAck stop_ack_{};  ///< to send once the stop is applied and the answers before it are out
  bool stop_ack_pending_ = false;
  bool stop_from_tick_ = false;  ///< the tick applies the stop: its ack says how the session ended
  std::uint8_t reported_ = 0;    ///< the session whose end a PilStopAck already reported

  // Tick-interrupt state.
  link::PilClock clock_ = link::PilClock::kLockstep;
  std::uint16_t timeout_ticks_ = 0;
  std::uint32_t silent_periods_ = 0;  ///< board periods since the latest sensor frame
  bool have_frame_ = false;           ///< a sensor frame of this session arrived
  link::PilSensor latest_{};          ///< the latest frame (real time: what a late tick runs on)
  std::uint32_t expected_tick_ = 0;   ///< the next PilSensor::tick in sequence
  std::uint16_t board_periods_ = 0;   ///< the board's own period count (real time)
};

}  // namespace ballwheel::pil
