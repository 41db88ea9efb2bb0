#pragma once
// The board's application layer on the link (docs/link.md): the command table,
// the parameter protocol, telemetry, log decimation, counters and Hello. The
// same code runs in the image and, against a fake byte link, in the host
// tests. The loop (ControlLoop) knows nothing of it; it drives the loop
// through arm(), disarm(), reset_fault(), zero_wheel() and reconfigure().
//
// Two contexts, and what each may do:
//
//   tick interrupt   tick_begin() before ControlLoop::tick(), tick_end() after
//                    it. Bounded, cheap work only: apply the requests queued
//                    for the tick, in order (at most kMaxRequestsPerTick; an
//                    arm or a start ends the tick's batch, so that its ack
//                    carries that tick's arm result), then copy the tick's
//                    telemetry into a queue when the log decimation says so.
//                    No encoding, no CRC, no UART access: a request is a few
//                    loads and stores, a parameter change a copy of a
//                    PreparedConfig (~350 B), the snapshot ~70 B.
//   thread mode      poll(), from the main loop: read received bytes, deframe,
//                    check, answer; hand commands and prepared configurations
//                    to the tick through a queue; encode the queued telemetry
//                    and the answers into frames and write each only if it
//                    fits whole. Parameter changes are validated and prepared
//                    (filter coefficients, derived limits) here. A save writes
//                    the flash from here, after the tick has confirmed the
//                    loop is not balancing and locked out arming until it ends.
//
// Nothing is lost silently: a request that cannot be taken now (its queue
// full, a reply not yet written) stays where it is (the received bytes in the
// port's buffer) until it can; every command of a burst is applied in order and
// acknowledged. Answers come in the order of the requests: one that thread
// mode answers (Hello, counters, a parameter read or list) waits until the
// tick has answered the requests before it (a Nack for a refused request may
// come at once). Telemetry that does not fit (queue full) is dropped and
// counted. Frames that are corrupt, truncated, oversized, of another protocol
// version, replayed (sequence not newer than the last accepted) or carry a bad
// payload are counted and never acted on; only those with a good CRC get a
// Nack.
//
// No heap, no exceptions, no double. Queues and buffers are members: size
// with sizeof(Application) (docs/link.md has the figure).

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameter_store.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/firmware/spsc_queue.hpp"
#include "ballwheel/hal/board.hpp"
#include "ballwheel/hal/serial_port.hpp"
#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"

namespace ballwheel::app {

/// What Hello says about the image (the build fills it in). The views, and
/// BootInfo's reset_cause, must outlive the Application (static strings).
struct ImageInfo {
  std::string_view image_name;
  std::string_view git_hash;
  std::string_view build_type;
};

/// Applied to every configuration the application derives, after
/// make_loop_config(): the emulator image's research overrides (opened arming
/// window, timing checks off). nullptr: none.
using ConfigAdjust = void (*)(firmware::LoopConfig&);

/// The loop's configuration for settings on a board, as the application
/// derives it; the image constructs its ControlLoop from this at boot.
[[nodiscard]] firmware::LoopConfig loop_config_for(const firmware::LoopSettings<float>& s,
                                                   const hal::BoardDescription& board, ConfigAdjust adjust);

/// The clock and supply the board booted on, as Hello reports them
/// (link::Hello::clock_source .. board_flags); all zero on the host.
struct BoardState {
  link::ClockSource clock_source = link::ClockSource::kUnknown;
  std::uint32_t core_clock_hz = 0;      ///< SYSCLK as configured
  std::uint32_t tick_rate_millihz = 0;  ///< the tick timer's rate as configured (0: no tick)
  std::uint32_t uart_baud = 0;          ///< the link's baud as its divider gives it
  std::uint8_t flags = 0;               ///< link::kBoard* flags
};

/// What the boot found: the parameters the store loaded (or the defaults),
/// the reset cause, the previous boot's fault record, the clock and supply.
struct BootInfo {
  firmware::StoredParameters parameters{};
  std::string_view reset_cause;
  link::FaultRecord last_fault{};
  BoardState board{};
};

/// The Telemetry message of a tick: firmware::Telemetry plus the tick's cost.
[[nodiscard]] link::Telemetry to_wire(const firmware::Telemetry& t, std::uint32_t tick_cycles);

/// The frames of the processor-in-the-loop ids (0x20..0x2F) that passed the
/// version and replay checks, and every corrupt frame: issue 11's PIL server
/// (firmware/include/ballwheel/pil/pil_server.hpp) takes them. Thread mode
/// (inside Application::poll()); each call is bounded, never blocks.
class LinkExtension {
 public:
  LinkExtension(const LinkExtension&) = delete;
  LinkExtension& operator=(const LinkExtension&) = delete;
  /// A frame with an id 0x20..0x2F. false: it cannot be taken now (retried
  /// at the next poll(), as the application's own requests are).
  virtual bool handle(const link::FrameView& f) = 0;
  /// The deframer dropped a frame (COBS error, truncated, bad CRC, oversized).
  virtual void corrupt_frame() = 0;

 protected:
  LinkExtension() = default;
  ~LinkExtension() = default;
};

class Application {
 public:
  static constexpr std::size_t kRequestQueue = 32;    ///< commands and changes queued for the tick
  static constexpr std::size_t kTelemetryQueue = 16;  ///< ticks of telemetry awaiting encoding (16 ms)
  static constexpr std::uint32_t kMaxRequestsPerTick = 8;

  /// `loop` runs with loop_config_for(boot.parameters.settings, board, adjust).
  /// `store` may be nullptr (a board without a parameter sector: saves are refused).
  Application(firmware::ControlLoop& loop, hal::SerialPort& port, firmware::ParameterStore* store,
              const hal::BoardDescription& board, const BootInfo& boot, const ImageInfo& image,
              ConfigAdjust adjust = nullptr);

  // ---- Tick interrupt ----
  /// Before ControlLoop::tick(): applies the queued requests for this tick.
  void tick_begin();
  /// After ControlLoop::tick(): the arm result of this tick's arm, and the
  /// tick's telemetry into the queue (every log-decimation-th tick while on).
  /// tick_cycles: the interrupt's cost so far, as the board measures it.
  void tick_end(std::uint32_t tick_cycles);
  /// Where no loop tick is due (the PIL image between sessions): applies the
  /// queued requests as tick_begin() does; an arm's ack carries the loop's
  /// latest arm result. No telemetry. Same context and budget as tick_begin().
  void apply_requests();
  /// The loop was rebuilt outside a tick (the PIL image's session ended): its
  /// mode and tick counter are read again. A few stores.
  void loop_replaced();
  /// The very end of the tick interrupt: its whole cost [core cycles], kept
  /// as the largest since boot (Counters::tick_isr_max_cycles). A compare
  /// and a store.
  void note_interrupt_cycles(std::uint32_t cycles) {
    if (cycles > tick_isr_max_.load(std::memory_order_relaxed)) tick_isr_max_.store(cycles, std::memory_order_relaxed);
  }

  // ---- Thread mode ----
  /// Moves bytes and frames; returns after a bounded amount of work (at most
  /// one port read, the queued acks and telemetry that fit).
  void poll();
  /// Queues an unsolicited Hello (at boot; sent by the next poll()).
  void announce();
  /// Whether poll() has nothing it can do before the next interrupt, given
  /// whether the port's receive ring is empty (`port_empty`): no received
  /// byte but those behind a frame that waits for the tick (its queue full,
  /// an answer before it not yet back: the tick's interrupt ends the sleep),
  /// no answer, result, Hello, listing or telemetry to send. The main loop
  /// checks it with interrupts masked before it sleeps (WFI), so that work the
  /// tick queued after poll() returned is not left until the next interrupt.
  /// Inline loads only (no call, no port access): its instructions are part of
  /// the longest stretch with interrupts masked (docs/performance.md
  /// "Interrupts").
  [[nodiscard]] bool idle(bool port_empty) const {
    return (frame_waiting_ || (rx_pos_ == rx_size_ && port_empty)) && reply_size_ == 0U && results_.empty() &&
           !hello_queued_ && !listing_ && telemetry_.empty();
  }
  /// Requests queued that the tick has not taken yet (the PIL image pends its
  /// tick for them when no tick is due).
  [[nodiscard]] bool requests_waiting() const { return !requests_.empty(); }
  /// Requests the tick has not answered yet, or a change or save in progress.
  [[nodiscard]] bool requests_in_flight() const { return in_flight_ != 0U || pending_ != Pending::kNone; }
  /// The loop's configuration for the parameters in use (what a new loop is
  /// built from). Thread mode; make_loop_config()'s cost.
  [[nodiscard]] firmware::LoopConfig loop_config() const { return loop_config_for(settings_, board_, adjust_); }

  /// The PIL server (nullptr: none; frames 0x20..0x2F get Nack kUnknownMessage).
  /// Before the first poll().
  void set_extension(LinkExtension* extension) { extension_ = extension; }
  /// Thread mode: m as one frame with the board's next sequence number, if it
  /// fits the port whole now; false (nothing written) if not.
  template <class M>
  bool send(const M& m) {
    if (port_.write_space() < link::frame_size(link::max_payload_size<M>())) return false;
    const std::size_t n = link::encode_frame(m, tx_sequence_++, frame_);
    (void)port_.write(std::span<const std::uint8_t>(frame_.data(), n));
    ++counters_.tx_frames;
    return true;
  }
  /// Thread mode: a Nack for a frame the extension refuses.
  void refuse(const link::FrameView& f, link::NackReason reason) { nack(f, reason); }
  /// Thread mode: the extension counts a frame whose payload is not its message.
  void count_malformed() { ++counters_.malformed; }

  [[nodiscard]] link::Counters counters() const;
  [[nodiscard]] const firmware::LoopSettings<float>& settings() const { return settings_; }
  [[nodiscard]] std::uint16_t log_decimation() const { return decimation_.load(std::memory_order_relaxed); }

 private:
  enum class RequestKind : std::uint8_t { kCommand, kLog, kReconfigure, kSaveLock, kSaveUnlock };
  struct TickRequest {
    RequestKind kind = RequestKind::kCommand;
    std::uint8_t command = 0;
    std::uint16_t arg = 0;
    std::uint16_t sequence = 0;
  };
  struct TickResult {
    RequestKind kind = RequestKind::kCommand;
    std::uint8_t command = 0;
    std::uint8_t status = 0;  ///< link::CommandStatus
    std::uint8_t arm = 0;
    std::uint16_t arg = 0;
    std::uint16_t sequence = 0;
    std::uint32_t tick = 0;
  };
  struct Sample {
    firmware::Telemetry telemetry{};
    std::uint32_t tick_cycles = 0;
  };
  enum class Pending : std::uint8_t { kNone, kReconfigure, kSaveLock };

  // Thread mode.
  bool send_reply();   ///< writes reply_ if it fits; true when nothing is left
  template <class M>
  void reply(const M& m);
  void nack(const link::FrameView& f, link::NackReason reason, std::uint16_t param_id = 0,
            link::BoundKind kind = link::BoundKind::kNone, float bound = 0.0F);
  bool handle(const link::FrameView& f);  ///< false: cannot be taken now, retry
  bool handle_command(const link::FrameView& f);
  bool handle_log(const link::FrameView& f);
  bool handle_set(const link::FrameView& f);
  bool handle_defaults(const link::FrameView& f);
  bool handle_save(const link::FrameView& f);
  void handle_get(const link::FrameView& f);
  bool stage(const firmware::LoopSettings<float>& candidate, const link::FrameView& f, std::uint8_t count);
  bool push_request(const TickRequest& r);
  void handle_result(const TickResult& r);
  link::Hello hello() const;
  link::ParamInfo info(std::size_t index) const;
  void param_nack(const link::FrameView& f, const firmware::ParamCheck<float>& c);
  bool tick_busy() const { return in_flight_ >= kRequestQueue; }

  // Shared, fixed at construction.
  firmware::ControlLoop& loop_;
  hal::SerialPort& port_;
  firmware::ParameterStore* store_;
  hal::BoardDescription board_;
  BootInfo boot_;
  ImageInfo image_;
  ConfigAdjust adjust_;
  LinkExtension* extension_ = nullptr;

  // Between the contexts.
  firmware::SpscQueue<TickRequest, kRequestQueue> requests_{};
  firmware::SpscQueue<TickResult, kRequestQueue> results_{};
  firmware::SpscQueue<Sample, kTelemetryQueue> telemetry_{};
  /// Written by thread mode only while no kReconfigure request is in flight;
  /// read by the tick only while it applies one.
  firmware::PreparedConfig staged_{};
  std::atomic<std::uint16_t> decimation_{0};       ///< written by the tick (mirrors decimation for Hello)
  std::atomic<std::uint8_t> mode_{0};              ///< the loop's mode after the latest tick
  std::atomic<std::uint32_t> tick_{0};             ///< the loop's tick counter after the latest tick
  std::atomic<std::uint32_t> commands_applied_{0};
  std::atomic<std::uint32_t> telemetry_dropped_{0};
  std::atomic<std::uint32_t> tick_isr_max_{0};     ///< note_interrupt_cycles()

  // Tick-interrupt state.
  std::uint16_t tick_decimation_ = 0;
  std::uint16_t tick_phase_ = 0;
  bool save_lock_ = false;
  bool holding_ = false;  ///< an arm or start whose ack waits for this tick's arm result
  TickResult held_{};
  void release_held();  ///< the held arm's result with the loop's arm result now

  // Thread-mode state.
  firmware::LoopSettings<float> settings_{};  ///< the set the loop runs with
  firmware::LoopSettings<float> candidate_{};  ///< staged, applied when its ack comes
  std::uint8_t candidate_count_ = 0;
  Pending pending_ = Pending::kNone;
  std::uint16_t pending_sequence_ = 0;
  std::uint8_t pending_request_id_ = 0;
  std::size_t in_flight_ = 0;  ///< requests pushed whose result has not been popped
  link::Deframer deframer_{};
  bool frame_waiting_ = false;  ///< deframer_.frame() could not be taken yet
  std::array<std::uint8_t, 64> rx_{};
  std::size_t rx_size_ = 0;
  std::size_t rx_pos_ = 0;
  link::FrameBuffer reply_{};
  std::size_t reply_size_ = 0;
  link::FrameBuffer frame_{};  ///< a telemetry frame being written
  bool hello_queued_ = false;
  bool listing_ = false;
  std::size_t list_index_ = 0;
  std::uint16_t list_sequence_ = 0;
  std::uint16_t tx_sequence_ = 0;
  bool have_rx_sequence_ = false;
  std::uint16_t last_rx_sequence_ = 0;
  link::Counters counters_{};  ///< the thread-mode counts
};

}  // namespace ballwheel::app
