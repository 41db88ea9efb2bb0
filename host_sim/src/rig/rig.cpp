// The virtual rig (rig.hpp): the board's code behind a TCP port, its loop
// closed on simulate()'s plant through the remote-loop endpoint, paced at
// one tick per period of the host's clock.
//
// One tick of the rig, on one thread:
//   simulate()   the simulated sensors latch the plant's state at t_k
//   RigBoard     waits for the tick's time; moves the socket's bytes into the
//                simulated USART; poll(); tick_begin(), ControlLoop::tick(),
//                tick_end(); poll(); 92 bytes of the USART's output to the socket
//   simulate()   the DAC code and the amplifier's enable drive the plant; the row
//   Hand         the rig actions that arrived, then the hand holds the ball
//                (and the wheel) unless the loop balances
//   simulate()   the plant integrated to t_k+1 (SUNDIALS, root on N = 0)
// When the ball leaves the wheel simulate() returns; the hand puts it back on
// top (the scenario's initial theta1, at rest) and a new run of the plant
// begins with the same board, which never restarts.
#include "ballwheel/sim/rig/rig.hpp"

#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sched.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <optional>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

#include "ballwheel/app/application.hpp"
#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameter_store.hpp"
#include "ballwheel/hal/board.hpp"
#include "ballwheel/hal/host/simulated_flash.hpp"
#include "ballwheel/pil/pil_server.hpp"
#include "ballwheel/sim/input_checks.hpp"
#include "ballwheel/sim/pil.hpp"
#include "ballwheel/sim/rig/rig_messages.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "uart_line.hpp"

namespace ballwheel::sim::rig {

namespace {

namespace fw = firmware;
using Clock = std::chrono::steady_clock;

/// Thrown from inside a tick to end the rig (stop asked, time up).
struct Stop {};

// ------------------------------------------------------------------ the line

/// A listening TCP socket and the one connection it serves.
class TcpLine {
 public:
  TcpLine(const std::string& listen, std::ostream& log) : log_(log) {
    const std::size_t colon = listen.rfind(':');
    if (colon == std::string::npos || colon == 0) throw ScenarioError("--listen", "expected HOST:PORT, e.g. 127.0.0.1:5555");
    std::string host = listen.substr(0, colon);
    if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
    const std::string port = listen.substr(colon + 1);
    (void)parse_integer_option(port, "--listen's PORT", 0, 65535);
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
    addrinfo* found = nullptr;
    if (::getaddrinfo(host.c_str(), port.c_str(), &hints, &found) != 0 || found == nullptr) {
      throw ScenarioError("--listen", "cannot resolve " + quote_input(host));
    }
    fd_ = ::socket(found->ai_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    const int one = 1;
    if (fd_ >= 0) (void)::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (fd_ < 0 || ::bind(fd_, found->ai_addr, found->ai_addrlen) != 0 || ::listen(fd_, 4) != 0) {
      const std::string why = std::strerror(errno);
      ::freeaddrinfo(found);
      throw std::runtime_error("rig: cannot listen on " + listen + ": " + why);
    }
    ::freeaddrinfo(found);
    sockaddr_storage a{};
    socklen_t len = sizeof a;
    (void)::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    std::array<char, 64> name{};
    std::array<char, 16> serv{};
    (void)::getnameinfo(reinterpret_cast<sockaddr*>(&a), len, name.data(), name.size(), serv.data(), serv.size(),
                        NI_NUMERICHOST | NI_NUMERICSERV);
    const std::string h = name.data();
    address_ = "tcp:" + (h.find(':') != std::string::npos ? "[" + h + "]" : h) + ":" + serv.data();
  }
  ~TcpLine() {
    if (client_ >= 0) ::close(client_);
    if (fd_ >= 0) ::close(fd_);
  }
  TcpLine(const TcpLine&) = delete;
  TcpLine& operator=(const TcpLine&) = delete;

  [[nodiscard]] const std::string& address() const { return address_; }

  /// What the connected host sent, into `uart`; then new connections (a host
  /// that just left is noticed first, so the next one is taken).
  void receive(UartLink& uart) {
    if (client_ >= 0) {
      std::array<std::uint8_t, 4096> buf{};
      const ssize_t n = ::recv(client_, buf.data(), buf.size(), 0);
      if (n > 0) {
        uart.received(std::span<const std::uint8_t>(buf.data(), static_cast<std::size_t>(n)));
      } else if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
        disconnect();
      }
    }
    for (;;) {
      const int c = ::accept4(fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (c < 0) break;
      if (client_ >= 0) {
        // One line, one host: the second is told so by a closed connection.
        log_ << "rig: a second connection closed (the line is in use)\n" << std::flush;
        ::close(c);
        continue;
      }
      const int one = 1;
      (void)::setsockopt(c, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      client_ = c;
      unsent_.clear();
      log_ << "rig: a host connected\n" << std::flush;
    }
  }

  /// The bytes that went out on the line this period; lost when no one listens.
  void transmit(const std::vector<std::uint8_t>& bytes) {
    if (client_ < 0) return;
    unsent_.insert(unsent_.end(), bytes.begin(), bytes.end());
    while (!unsent_.empty()) {
      const ssize_t n = ::send(client_, unsent_.data(), unsent_.size(), MSG_NOSIGNAL);
      if (n <= 0) {
        if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) disconnect();
        break;
      }
      unsent_.erase(unsent_.begin(), unsent_.begin() + n);
    }
    // A host that stops reading: the line has no flow control, its bytes are lost.
    constexpr std::size_t kMaxUnsent = 1U << 16U;
    if (unsent_.size() > kMaxUnsent) unsent_.clear();
  }

 private:
  void disconnect() {
    ::close(client_);
    client_ = -1;
    unsent_.clear();
    log_ << "rig: the host went away (the board runs on)\n" << std::flush;
  }

  std::ostream& log_;
  int fd_ = -1;
  int client_ = -1;
  std::string address_;
  std::vector<std::uint8_t> unsent_;
};

// ------------------------------------------------------------------ the clock

/// One tick per period of the host's steady clock; a tick that starts more
/// than one period after its time is late. 50 ms behind (a stopped process,
/// a loaded machine), the schedule starts afresh instead of racing to catch up.
class Pace {
 public:
  Pace(double period_s, double max_seconds, const std::atomic<bool>& stop)
      : period_(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(period_s))),
        max_seconds_(max_seconds),
        stop_(stop) {}

  void wait() {
    auto now = Clock::now();
    if (ticks_ == 0) {
      start_ = now;
      next_ = now;
    }
    if (stop_.load(std::memory_order_relaxed) ||
        (max_seconds_ > 0.0 && now - start_ > std::chrono::duration<double>(max_seconds_))) {
      throw Stop{};
    }
    if (now < next_) {
      std::this_thread::sleep_until(next_);
      now = Clock::now();
    }
    const auto late = now - next_;
    if (late > period_) {
      ++late_ticks_;
      max_late_ms_ = std::max(max_late_ms_, std::chrono::duration<double, std::milli>(late).count());
    }
    if (late > std::chrono::milliseconds(50)) next_ = now;
    next_ += period_;
    ++ticks_;
  }

  [[nodiscard]] RigReport report() const {
    RigReport r;
    r.ticks = ticks_;
    r.late_ticks = late_ticks_;
    r.max_late_ms = max_late_ms_;
    r.wall_s = ticks_ == 0 ? 0.0 : std::chrono::duration<double>(Clock::now() - start_).count();
    return r;
  }
  [[nodiscard]] std::uint64_t late_ticks() const { return late_ticks_; }

 private:
  Clock::duration period_;
  double max_seconds_;
  const std::atomic<bool>& stop_;
  Clock::time_point start_{};
  Clock::time_point next_{};
  std::uint64_t ticks_ = 0;
  std::uint64_t late_ticks_ = 0;
  double max_late_ms_ = 0.0;
};

// ------------------------------------------------------------------ the board

/// The rig's frames (rig_messages.hpp): queued by thread mode, applied by the
/// hand after the tick, acknowledged from thread mode again.
// final, never deleted through app::LinkExtension (protected destructor).
class RigChannel final : public app::LinkExtension {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  struct Request {
    RigAction action{};
    std::uint16_t sequence = 0;
  };

  void attach(app::Application& a) { app_ = &a; }

  bool handle(const link::FrameView& f) override {
    if (f.message_id != static_cast<std::uint8_t>(link::MessageId::kRigAction)) {
      app_->refuse(f, link::NackReason::kUnknownMessage);  // the PIL ids: this board has no PIL server
      return true;
    }
    RigAction a{};
    if (!link::decode_payload(f, a)) {
      app_->count_malformed();
      app_->refuse(f, link::NackReason::kMalformed);
      return true;
    }
    if (a.action == 0 || a.action > kActionCount ||
        (a.action == static_cast<std::uint8_t>(Action::kInjectFault) && a.index >= kFaultCount)) {
      app_->refuse(f, link::NackReason::kBadValue);
      return true;
    }
    if (pending_.size() >= 8) return false;  // the bytes wait in the port
    pending_.push_back({a, f.sequence});
    return true;
  }
  void corrupt_frame() override {}

  std::deque<Request>& pending() { return pending_; }
  void acknowledge(const RigActionAck& a) { acks_.push_back(a); }
  /// Thread mode: the acks that fit the port.
  void send_acks() {
    while (!acks_.empty() && app_->send(acks_.front())) acks_.pop_front();
  }

 private:
  app::Application* app_ = nullptr;
  std::deque<Request> pending_;
  std::deque<RigActionAck> acks_;
};

/// The board: the image's Application, ControlLoop and ParameterStore, the
/// loop on pil::LinkPeripherals loaded with simulate()'s sensors each tick.
class RigBoard final : public RemoteLoop {
 public:
  RigBoard(const Scenario& s, const RigOptions& o, TcpLine& line, Pace& pace)
      : line_(line), pace_(pace), uart_(BadFrameInjection{o.bad_frames, 20, 10}), store_(flash_) {
    flash_.set_erase_duration(std::chrono::milliseconds(o.flash_erase_ms));
    // The scenario's parameters are the board's: in its flash unless they are the defaults.
    fw::LoopSettings<double> wanted = s.loop;
    wanted.encoder_index_theta2_rad = s.sensors.encoder_index_rad;
    const fw::LoopSettings<float> settings = fw::settings_cast<float>(wanted);
    if (fw::parameter_set_hash(settings) != fw::parameter_set_hash(fw::LoopSettings<float>{})) {
      if (!store_.save(settings).ok) throw std::runtime_error("rig: the simulated flash refused the scenario's parameters");
    }
    boot_.parameters = store_.load();
    if (fw::parameter_set_hash(boot_.parameters.settings) != fw::parameter_set_hash(settings)) {
      throw ScenarioError("controller", "the board refuses the scenario's parameters (ballwheel-link params set names why)");
    }
    loop_.emplace(hw_, app::loop_config_for(boot_.parameters.settings, hal::kBoard, nullptr));
    app_.emplace(*loop_, uart_, &store_, hal::kBoard, boot_, kImage, nullptr);
    channel_.attach(*app_);
    app_->set_extension(&channel_);
    app_->announce();
  }

  /// Before the first tick of the first run: the wheel's origin (the rig was
  /// zeroed); the arm request is the user's, over the link, never the run's.
  void start(const link::PilStart& m) override {
    if (started_) return;
    started_ = true;
    if ((m.flags & link::kPilWheelReference) != 0U) (void)loop_->set_wheel_reference(m.reference_count, m.reference_theta2_rad);
  }

  link::PilActuator exchange(const link::PilSensor& in) override {
    pace_.wait();
    line_.receive(uart_);
    channel_.send_acks();
    app_->poll();
    hw_.load(in, period_count_++);  // the board's own timer: one period per tick
    app_->tick_begin();
    loop_->tick();
    app_->tick_end(0);
    app_->poll();
    line_.transmit(uart_.transmit(kBytesPerTick));
    link::PilActuator out{};
    out.dac_code = hw_.dac_code();
    out.amplifier_enabled = hw_.amplifier_enabled();
    out.sensor_tick = in.tick;
    out.flags = hw_.completed() ? link::kPilTickCompleted : std::uint8_t{0};
    out.telemetry = app::to_wire(loop_->telemetry(), 0);
    return out;
  }

  [[nodiscard]] RigChannel& channel() { return channel_; }
  [[nodiscard]] std::uint32_t tick() const { return loop_->telemetry().tick; }

 private:
  static constexpr app::ImageInfo kImage{"ballwheel_virtual_rig", "0000000000000000", "host"};
  static constexpr std::size_t kBytesPerTick = hal::kHostLink.bytes_per_second() / 1000U;  // 92 at 921600 baud

  TcpLine& line_;
  Pace& pace_;
  UartLink uart_;
  hal::host::SimulatedFlash flash_{2, 1024};
  fw::ParameterStore store_;
  app::BootInfo boot_{{}, "power_on", {}};
  pil::LinkPeripherals hw_;
  std::optional<fw::ControlLoop> loop_;
  RigChannel channel_;
  std::optional<app::Application> app_;
  std::uint16_t period_count_ = 0;
  bool started_ = false;
};

// ------------------------------------------------------------------ the hand

/// The user's hand and the rig's switches: applies the queued actions after
/// the tick, then holds the ball and the wheel unless the loop balances. A
/// hand is not a vise: the held ball trembles by kTremor_rad at kTremor_hz
/// (a physiological tremor's frequency; just over one step of the ball's
/// ADC, 5e-4 rad), as on the rig, where a held ball never reads the same
/// code for long (the loop's frozen-sensor check counts unchanged codes).
class Hand final : public PlantHand {
 public:
  Hand(Scenario& s, double default_tap_rad_s, RigBoard& board, const Pace& pace)
      : s_(s), default_tap_(default_tap_rad_s), board_(board), pace_(pace) {}

  bool after_row(const Row& row, const Plant& /*plant*/, StateVector& xs) override {
    const bool balancing = row.mode == static_cast<std::uint8_t>(fw::Mode::kBalancing);
    last_t_ = row.t_s;
    bool changed = false;
    auto& pending = board_.channel().pending();
    while (!pending.empty()) {
      const RigChannel::Request q = pending.front();
      pending.pop_front();
      RigActionAck ack{};
      ack.request_sequence = q.sequence;
      ack.action = q.action.action;
      std::string detail;
      const bool done = apply(q.action, balancing, xs, detail, changed);
      ack.status = static_cast<std::uint8_t>(done ? ActionStatus::kDone : ActionStatus::kRefused);
      ack.tick = board_.tick();
      ack.late_ticks = static_cast<std::uint32_t>(std::min<std::uint64_t>(pace_.late_ticks(), 0xFFFFFFFFU));
      ack.held = !balancing;
      ack.detail.assign(detail);
      board_.channel().acknowledge(ack);
    }
    if (balancing) {
      holding_ = false;
      return changed;
    }
    if (!holding_) {  // the hand catches the ball where it is
      holding_ = true;
      hold_theta1_ = xs[model::kTheta1];
      hold_theta2_ = xs[model::kTheta2];
    }
    xs[model::kTheta1] = hold_theta1_ + kTremor_rad * std::sin(2.0 * M_PI * kTremor_hz * row.t_s);
    xs[model::kTheta1Dot] = 0.0;
    xs[model::kTheta2] = hold_theta2_;
    xs[model::kTheta2Dot] = 0.0;
    return true;
  }

  /// A new run of the plant after the ball fell: the hand holds it on top.
  void put_back(double theta1_rad, double theta2_rad) {
    holding_ = true;
    hold_theta1_ = theta1_rad;
    hold_theta2_ = theta2_rad;
  }

 private:
  static constexpr double kTremor_rad = 6e-4;
  static constexpr double kTremor_hz = 8.0;

  bool apply(const RigAction& a, bool balancing, StateVector& xs, std::string& detail, bool& changed) {
    std::ostringstream d;
    switch (static_cast<Action>(a.action)) {
      case Action::kPlace: {
        if (!std::isfinite(a.value) || std::abs(a.value) > 1.2F) {
          detail = "place: theta1 must be within +-1.2 rad (on top of the wheel)";
          return false;
        }
        xs[model::kTheta1] = a.value;
        xs[model::kTheta1Dot] = 0.0;
        changed = true;
        if (!balancing) {
          holding_ = true;
          hold_theta1_ = a.value;
          hold_theta2_ = xs[model::kTheta2];
        }
        d << "the ball placed at theta1 = " << a.value << " rad"
          << (balancing ? " and let go" : ", held until the loop balances");
        break;
      }
      case Action::kTap: {
        const double jump = std::isfinite(a.value) ? static_cast<double>(a.value) : default_tap_;
        if (!balancing) {
          detail = "tap: the hand holds the ball (the loop is not balancing): arm first";
          return false;
        }
        if (std::abs(jump) > 10.0) {
          detail = "tap: at most 10 rad/s";
          return false;
        }
        xs[model::kTheta1Dot] += jump;
        changed = true;
        d << "tap: theta1_dot jumped by " << jump << " rad/s";
        break;
      }
      case Action::kInjectFault: {
        // On from the next tick (tick_endpoints.cpp reads s_.faults at every tick).
        const double t_on = last_t_ + 0.5e-3;
        FaultSchedule& f = s_.faults;
        switch (a.index) {
          case 0: f.adc_rail_time_s = t_on; break;
          case 1: f.adc_stuck_time_s = t_on; break;
          case 2: f.adc_timeout_time_s = t_on; break;
          case 3: f.ball_jump_time_s = t_on; break;
          case 4: f.noise_burst_time_s = t_on; break;
          case 5: f.encoder_jump_time_s = t_on; break;
          case 6: f.encoder_missed_time_s = t_on; break;
          case 7: f.dac_stuck_time_s = t_on; break;
          case 8: f.weak_amplifier_time_s = t_on; break;
          default: f.overrun_time_s = t_on; break;
        }
        d << "fault " << kFaultNames[a.index] << " injected (faults." << kFaultNames[a.index]
          << "_* of the scenario)";
        break;
      }
      case Action::kClearFaults: {
        clear_fault_times(s_.faults);
        d << "every injected fault off";
        break;
      }
      case Action::kStatus: {
        for (std::uint8_t i = 0; i < kFaultCount; ++i) d << (i == 0 ? "" : ",") << kFaultNames[i];
        break;
      }
    }
    detail = d.str();
    return true;
  }

 public:
  static void clear_fault_times(FaultSchedule& f) {
    for (double* t : {&f.adc_rail_time_s, &f.adc_stuck_time_s, &f.adc_timeout_time_s, &f.ball_jump_time_s,
                      &f.noise_burst_time_s, &f.encoder_jump_time_s, &f.encoder_missed_time_s, &f.dac_stuck_time_s,
                      &f.weak_amplifier_time_s, &f.skip_ticks_time_s, &f.overrun_time_s}) {
      *t = -1.0;
    }
  }

 private:
  Scenario& s_;
  double default_tap_;
  RigBoard& board_;
  const Pace& pace_;
  double last_t_ = 0.0;
  bool holding_ = true;
  double hold_theta1_ = 0.0;
  double hold_theta2_ = 0.0;
};

}  // namespace

RigReport run_rig(const Scenario& scenario, const RigOptions& o, std::ostream& log, const std::atomic<bool>& stop) {
  if (scenario.mode != Mode::kFirmware) {
    throw ScenarioError("run.mode", "the rig runs the board's loop: firmware mode only");
  }
  // The rig's own copy, which the hand changes between ticks: no taps or
  // faults by the clock (they are the user's, on demand), no end.
  Scenario s = scenario;
  if (s.faults.skip_ticks_time_s >= 0.0) {
    throw ScenarioError("faults.skip_ticks_time_s", "not on the rig (the board's watchdog reset is not simulated)");
  }
  Hand::clear_fault_times(s.faults);
  const double default_tap = s.taps.empty() ? 0.3 : s.taps.front().theta1_dot_jump_rad_s;
  s.taps.clear();
  s.duration_s = 1e6;  // ~11.6 days of ticks in one run of the plant (uint32 ticks)

  // A tick needs ~10-50 us of CPU a period, but on a busy machine the
  // scheduler may wake a normal process milliseconds late: ask for a
  // real-time priority (the kernel's RT throttling still bounds it).
  sched_param prio{};
  prio.sched_priority = 10;
  if (::sched_setscheduler(0, SCHED_FIFO, &prio) == 0) {
    log << "rig: real-time scheduling (SCHED_FIFO, priority 10)\n";
  } else {
    log << "rig: normal scheduling (SCHED_FIFO not permitted: " << std::strerror(errno)
        << "); on a busy machine some ticks will be late\n";
  }
  TcpLine line(o.listen, log);
  Pace pace(tick_period_s(loop_config(s).board), o.max_seconds, stop);
  RigBoard board(s, o, line, pace);
  Hand hand(s, default_tap, board, pace);
  hand.put_back(s.initial[model::kTheta1], s.initial[model::kTheta2]);
  log << "rig: listening on " << line.address() << "\n" << std::flush;

  unsigned falls = 0;
  const RowSink keep_nothing = [](const Row&) {};
  try {
    for (;;) {
      const RunResult r = simulate(s, keep_nothing, &board, &hand);
      if (!r.separation) break;
      ++falls;
      log << "rig: the ball left the wheel (N = 0 at theta1 = " << r.separation->x[model::kTheta1]
          << " rad); the hand puts it back on top\n"
          << std::flush;
      s.initial = {scenario.initial[model::kTheta1], 0.0, r.separation->x[model::kTheta2], 0.0};
      hand.put_back(s.initial[model::kTheta1], s.initial[model::kTheta2]);
    }
  } catch (const Stop&) {
  }
  RigReport rep = pace.report();
  rep.ball_falls = falls;
  return rep;
}

}  // namespace ballwheel::sim::rig
