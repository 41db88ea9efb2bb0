#pragma once
// The link's messages, each defined once (docs/link.md has the table of ids,
// sizes and what answers what). Every message is a plain struct with its id
// (kId) and its fields listed in order in fields(); frame.hpp encodes and
// decodes them with wire.hpp's visitors, so the image and the host tools read
// and write the very same layout.
//
// Ids: 0x01..0x3F host -> board, 0x41..0x7F board -> host. An id is never
// reused for another layout; a changed layout bumps kProtocolVersion.
//
// Enumerations travel as std::uint8_t (their numbers are stable and listed
// here); the receiver checks the value before it acts on it.
//
// Freestanding, header-only: only <cstdint>, <cstddef> and the link's headers.

#include <cstddef>
#include <cstdint>

#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/wire.hpp"

namespace ballwheel::link {

enum class MessageId : std::uint8_t {
  // host -> board
  kHelloRequest = 0x01,    ///< -> Hello
  kCommand = 0x02,         ///< -> CommandAck or Nack
  kLogControl = 0x03,      ///< -> LogAck or Nack
  kCountersRequest = 0x04, ///< -> Counters
  kParamList = 0x10,       ///< -> ParamInfo for every parameter, then ParamListEnd
  kParamGet = 0x11,        ///< -> ParamInfo or Nack
  kParamSet = 0x12,        ///< -> ParamSetAck or Nack
  kParamSave = 0x13,       ///< -> ParamSaveAck or Nack
  kParamDefaults = 0x14,   ///< -> ParamSetAck or Nack
  kPilSensor = 0x20,       ///< processor in the loop: one tick's sensors -> PilActuator
  kPilStart = 0x21,        ///< processor in the loop: a new session -> PilStartAck or Nack
  kPilStop = 0x22,         ///< processor in the loop: the session ends -> PilStopAck
  // 0x23..0x2D: reserved for processor-in-the-loop messages
  kRigAction = 0x2E,       ///< the virtual rig only (ballwheel-sim rig, host_sim/rig/): a board refuses it (kUnknownMessage)
  // board -> host
  kHello = 0x41,
  kCommandAck = 0x42,
  kTelemetry = 0x43,
  kCounters = 0x44,
  kNack = 0x45,
  kLogAck = 0x46,
  kParamInfo = 0x50,
  kParamSetAck = 0x51,
  kParamSaveAck = 0x52,
  kParamListEnd = 0x53,
  kPilActuator = 0x60,     ///< processor in the loop: one tick's outputs and telemetry
  kPilStartAck = 0x61,     ///< processor in the loop: the session started
  kPilStopAck = 0x62,      ///< processor in the loop: the session ended
  // 0x63..0x6D: reserved for processor-in-the-loop messages
  kRigActionAck = 0x6E,    ///< the virtual rig's answer to kRigAction
};

/// Command codes of the Command message.
enum class Command : std::uint8_t {
  kArm = 1,              ///< ControlLoop::arm(); the ack carries the arm result of that tick
  kDisarm = 2,           ///< ControlLoop::disarm()
  kResetFault = 3,       ///< ControlLoop::reset_fault()
  kZeroWheel = 4,        ///< ControlLoop::zero_wheel() (refused while balancing)
  kStartExperiment = 5,  ///< zero the wheel, arm and start logging, in one tick (arg: decimation, 0 = 1)
};
inline constexpr std::uint8_t kCommandCount = 5;

/// CommandAck::status.
enum class CommandStatus : std::uint8_t {
  kApplied = 0,            ///< done at CommandAck::tick (an arm's outcome: CommandAck::arm)
  kRefusedBalancing = 1,   ///< zero_wheel / start refused while balancing: nothing changed
  kRefusedSaving = 2,      ///< arm / start refused while the parameters are being written to flash
};

/// Where the parameters in use came from (Hello::param_source).
enum class ParamSource : std::uint8_t { kDefaults = 0, kSlot0 = 1, kSlot1 = 2 };

/// Why a request was refused (Nack::reason).
enum class NackReason : std::uint8_t {
  kUnknownMessage = 1,     ///< no such request id (or one this image does not serve)
  kMalformed = 2,          ///< the payload is not a valid message of its id
  kWrongVersion = 3,       ///< the frame's protocol version is not this image's (Hello has it)
  kReplayed = 4,           ///< the sequence number is not newer than the last accepted one
  kUnknownCommand = 5,
  kUnknownParameter = 6,   ///< no parameter with that id or name
  kBelowMinimum = 7,       ///< Nack::bound is the minimum
  kAboveMaximum = 8,       ///< Nack::bound is the maximum
  kNotFinite = 9,
  kNotInteger = 10,        ///< an integer parameter got a fraction
  kNotASign = 11,          ///< a sign parameter takes -1 or +1
  kUnstableGains = 12,     ///< K1..K4 fail Routh-Hurwitz: the closed loop (38)-(42) would be unstable
  kRefusedBalancing = 13,  ///< parameters change and are saved only while the loop is not balancing
  kFlashError = 14,        ///< the flash did not take the write (the previous slot is intact)
  kBadValue = 15,          ///< out of range for another reason (e.g. decimation 0 or above 1000)
  kUnstableStateFeedback = 16,  ///< controller.law lqr: A - B K_x on the board's model would be unstable
  kInfeasibleReference = 17,    ///< the reference would exceed a limit; Nack::bound is that limit (V, A, N or rad)
  kNoSession = 18,              ///< a PilSensor without a processor-in-the-loop session (none started, or it ended: PilStop, its time-out)
};

/// Nack::bound_kind.
enum class BoundKind : std::uint8_t { kNone = 0, kMinimum = 1, kMaximum = 2 };

// ---------------------------------------------------------------- host -> board

struct HelloRequest {
  static constexpr MessageId kId = MessageId::kHelloRequest;
  template <class S, class V>
  static constexpr void fields(S& /*self*/, V& /*v*/) {}
  friend constexpr bool operator==(const HelloRequest&, const HelloRequest&) = default;
};

struct CommandRequest {
  static constexpr MessageId kId = MessageId::kCommand;
  std::uint8_t command = 0;  ///< Command
  std::uint16_t arg = 0;     ///< kStartExperiment: log decimation (0: 1); else 0
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.command);
    v(s.arg);
  }
  friend constexpr bool operator==(const CommandRequest&, const CommandRequest&) = default;
};

struct LogControl {
  static constexpr MessageId kId = MessageId::kLogControl;
  std::uint16_t decimation = 0;  ///< 0: telemetry off; 1..1000: one Telemetry frame every that many ticks
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.decimation);
  }
  friend constexpr bool operator==(const LogControl&, const LogControl&) = default;
};
inline constexpr std::uint16_t kMaxDecimation = 1000;

struct CountersRequest {
  static constexpr MessageId kId = MessageId::kCountersRequest;
  template <class S, class V>
  static constexpr void fields(S& /*self*/, V& /*v*/) {}
  friend constexpr bool operator==(const CountersRequest&, const CountersRequest&) = default;
};

inline constexpr std::size_t kMaxNameLength = 48;
inline constexpr std::size_t kMaxUnitLength = 16;

/// A parameter by stable id (id != 0) or by name (id == 0).
struct ParamSelector {
  std::uint16_t id = 0;
  Text<kMaxNameLength> name{};
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.id);
    v(s.name);
  }
  friend constexpr bool operator==(const ParamSelector&, const ParamSelector&) = default;
};

struct ParamListRequest {
  static constexpr MessageId kId = MessageId::kParamList;
  template <class S, class V>
  static constexpr void fields(S& /*self*/, V& /*v*/) {}
  friend constexpr bool operator==(const ParamListRequest&, const ParamListRequest&) = default;
};

struct ParamGetRequest {
  static constexpr MessageId kId = MessageId::kParamGet;
  ParamSelector which{};
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    ParamSelector::fields(s.which, v);
  }
  friend constexpr bool operator==(const ParamGetRequest&, const ParamGetRequest&) = default;
};

/// One value to set. Every parameter travels as a float: integer, sign and
/// enumeration parameters hold small integers, which a float holds exactly.
struct ParamAssignment {
  ParamSelector which{};
  float value = 0.0F;
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    ParamSelector::fields(s.which, v);
    v(s.value);
  }
  friend constexpr bool operator==(const ParamAssignment&, const ParamAssignment&) = default;
};

/// Up to four values set together, all or none (e.g. K1..K4, which must give
/// a stable closed loop together).
struct ParamSetRequest {
  static constexpr MessageId kId = MessageId::kParamSet;
  List<ParamAssignment, 4> values{};
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.values);
  }
  friend constexpr bool operator==(const ParamSetRequest&, const ParamSetRequest&) = default;
};

/// How long the board may take to answer a ParamSave [ms], beyond the link's
/// usual round trip (docs/link.md "Saving"): the STM32F405/407's worst sector
/// erase and programming (DS8626 "Flash memory programming": a 128 KB sector
/// at x32 2 s at most, a byte 100 us at most, 404 B at most: 2.04 s) is well
/// inside it; the flash driver reports an erase past 4 s as a failure once the
/// flash is idle, and at 8 s stops waiting (the watchdog resets the board).
/// So the answer, a ParamSaveAck or a Nack, comes within 8 s plus the
/// record's 40 ms. The USART is deaf meanwhile: a host sends nothing else.
inline constexpr std::uint32_t kParamSaveMaxMs = 8100;

struct ParamSaveRequest {
  static constexpr MessageId kId = MessageId::kParamSave;
  template <class S, class V>
  static constexpr void fields(S& /*self*/, V& /*v*/) {}
  friend constexpr bool operator==(const ParamSaveRequest&, const ParamSaveRequest&) = default;
};

/// Every parameter back to its default (in RAM; ParamSave makes it stick).
struct ParamDefaultsRequest {
  static constexpr MessageId kId = MessageId::kParamDefaults;
  template <class S, class V>
  static constexpr void fields(S& /*self*/, V& /*v*/) {}
  friend constexpr bool operator==(const ParamDefaultsRequest&, const ParamDefaultsRequest&) = default;
};

/// PilSensor::flags.
inline constexpr std::uint8_t kPilSampleFresh = 1U << 0U;  ///< hal::Peripherals::ball_sample_fresh()
inline constexpr std::uint8_t kPilIndexEdge = 1U << 1U;  ///< hal::Peripherals::encoder_index() returns true with index_count
inline constexpr std::uint8_t kPilMainLoopRan = 1U << 2U;  ///< hal::Peripherals::main_loop_ran() (the host's simulated main loop)
inline constexpr std::uint8_t kPilOverrun = 1U << 3U;  ///< the tick's period ends while it runs (the period count's second read is +1)

/// Processor in the loop (docs/pil.md): the host's simulated sensors for one
/// tick, what hal::Peripherals would return on the rig: the board runs
/// ControlLoop::tick() on them and answers with PilActuator.
struct PilSensor {
  static constexpr MessageId kId = MessageId::kPilSensor;
  std::uint32_t tick = 0;           ///< the host's tick number k (0 at the session's start), +1 per frame
  std::uint16_t encoder_count = 0;  ///< raw 16-bit count
  std::uint16_t adc_code = 0;       ///< raw 12-bit ball-sensor code
  std::uint16_t period_count = 0;   ///< the simulated tick timer's period count (lockstep clock)
  std::uint8_t flags = kPilSampleFresh | kPilMainLoopRan;  ///< kPil* sensor flags
  std::uint16_t index_count = 0;    ///< the count latched at the index edge (with kPilIndexEdge)
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.tick);
    v(s.encoder_count);
    v(s.adc_code);
    v(s.period_count);
    v(s.flags);
    v(s.index_count);
  }
  friend constexpr bool operator==(const PilSensor&, const PilSensor&) = default;
};

/// PilStart::clock.
enum class PilClock : std::uint8_t {
  kLockstep = 0,  ///< a tick runs when a sensor frame arrives (as fast as the link allows)
  kRealTime = 1,  ///< TIM2 runs the tick every 1 ms on the latest frame; late frames are counted
};
/// PilStart::flags.
inline constexpr std::uint8_t kPilWheelReference = 1U << 0U;  ///< ControlLoop::set_wheel_reference(reference_count, reference_theta2_rad)
inline constexpr std::uint8_t kPilArm = 1U << 1U;  ///< ControlLoop::arm() before the first tick

/// Processor in the loop: a new session. The board builds its loop anew from
/// the parameters in use (as at boot: tick 0, estimators empty, idle), then
/// applies the wheel's reference and the arm request before the session's
/// first tick; the session's first PilSensor must have tick 0. Refused
/// (Nack kRefusedBalancing) while the loop is balancing.
struct PilStart {
  static constexpr MessageId kId = MessageId::kPilStart;
  std::uint8_t clock = 0;                  ///< PilClock
  std::uint16_t timeout_ticks = 0;         ///< link time-out: kLinkTimeout after this many board periods without a sensor frame (1..10000)
  std::uint8_t flags = 0;                  ///< kPilWheelReference, kPilArm
  std::uint16_t reference_count = 0;       ///< with kPilWheelReference: the count ...
  float reference_theta2_rad = 0.0F;       ///< ... at this wheel angle [rad]
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.clock);
    v(s.timeout_ticks);
    v(s.flags);
    v(s.reference_count);
    v(s.reference_theta2_rad);
  }
  friend constexpr bool operator==(const PilStart&, const PilStart&) = default;
};
inline constexpr std::uint16_t kMaxPilTimeoutTicks = 10000;

/// Processor in the loop: the session ends. The board answers, after the
/// answers to every sensor frame sent before it, with PilStopAck; from then on
/// it takes no PilSensor (Nack kNoSession) until the next PilStart, and it
/// serves the other requests as between sessions. Answered also when no
/// session runs (PilStopAck::ended says how the last one ended).
struct PilStop {
  static constexpr MessageId kId = MessageId::kPilStop;
  template <class S, class V>
  static constexpr void fields(S& /*self*/, V& /*v*/) {}
  friend constexpr bool operator==(const PilStop&, const PilStop&) = default;
};

// ---------------------------------------------------------------- board -> host

/// The previous boot's fault record: hal/stm32f4's FaultRecord (issue 10)
/// field by field; valid = false when the board kept none.
struct FaultRecord {
  bool valid = false;
  std::uint8_t exception = 0;  ///< IPSR: 2 NMI, 3 HardFault, 4 MemManage, 5 BusFault, 6 UsageFault, 16+n IRQ n
  std::uint32_t pc = 0;        ///< stacked PC (0xFFFFFFFF: not readable)
  std::uint32_t lr = 0;        ///< stacked LR
  std::uint32_t xpsr = 0;      ///< stacked xPSR
  std::uint32_t cfsr = 0;
  std::uint32_t hfsr = 0;
  std::uint32_t mmfar = 0;
  std::uint32_t bfar = 0;
  std::uint32_t sp = 0;          ///< SP at the handler's entry (in the guard: a stack overflow)
  std::uint32_t exc_return = 0;  ///< LR at the handler's entry
  std::uint32_t flags = 0;       ///< bit 0: the motor-off stores ran; bit 1: the stacked frame was read
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.valid);
    v(s.exception);
    v(s.pc);
    v(s.lr);
    v(s.xpsr);
    v(s.cfsr);
    v(s.hfsr);
    v(s.mmfar);
    v(s.bfar);
    v(s.sp);
    v(s.exc_return);
    v(s.flags);
  }
  friend constexpr bool operator==(const FaultRecord&, const FaultRecord&) = default;
};

/// Hello::clock_source: what the core clock runs from (hal/stm32f4/clock.hpp).
enum class ClockSource : std::uint8_t {
  kUnknown = 0,  ///< not a board (the host's in-process images)
  kHsePll = 1,   ///< the crystal through the PLL: the planned clock
  kHsiPll = 2,   ///< the crystal failed: the internal RC (+-1 %) through the PLL
  kHsi = 3,      ///< no PLL: the internal 16 MHz RC
};
/// Hello::board_flags.
inline constexpr std::uint8_t kBoardClockPlanned = 1U << 0U;  ///< the clock, tick and baud are the planned ones: the loop may arm
inline constexpr std::uint8_t kBoardClockCheckWaived = 1U << 1U;  ///< the image arms on any clock (emulator: QEMU models no clock tree; PIL: no motor)
inline constexpr std::uint8_t kBoardBaudOk = 1U << 2U;  ///< the USART's divider gives the baud within tolerance
inline constexpr std::uint8_t kBoardSupplyLowAtBoot = 1U << 3U;  ///< the supply was below the PVD's threshold at boot

struct Hello {
  static constexpr MessageId kId = MessageId::kHello;
  std::uint8_t protocol_version = kProtocolVersion;
  Text<32> image_name{};
  Text<40> git_hash{};
  Text<16> build_type{};
  Text<16> reset_cause{};
  std::uint32_t tick_period_us = 0;   ///< the loop's period: t = tick * this
  std::uint32_t uptime_ticks = 0;     ///< the loop's tick counter now
  std::uint16_t next_rx_sequence = 0; ///< the sequence number the board accepts next (host: continue from it)
  std::uint16_t param_count = 0;
  std::uint32_t param_set_hash = 0;   ///< CRC-32 of the parameter set in use (docs/link.md)
  std::uint8_t param_source = 0;      ///< ParamSource
  std::uint32_t param_generation = 0; ///< the loaded slot's save counter (0: defaults)
  std::uint8_t param_load_detail = 0; ///< firmware::LoadDetail: why these parameters
  std::uint16_t log_decimation = 0;   ///< 0: telemetry off
  FaultRecord last_fault{};
  std::uint8_t clock_source = 0;       ///< ClockSource
  std::uint32_t core_clock_hz = 0;     ///< SYSCLK as configured (0: unknown)
  std::uint32_t tick_rate_millihz = 0;     ///< the tick timer's rate as configured [millihertz] (1000000: 1 kHz; 0: no tick)
  std::uint32_t uart_baud = 0;         ///< the link's baud as its divider gives it (0: unknown)
  std::uint8_t board_flags = 0;        ///< kBoard* flags
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.protocol_version);
    v(s.image_name);
    v(s.git_hash);
    v(s.build_type);
    v(s.reset_cause);
    v(s.tick_period_us);
    v(s.uptime_ticks);
    v(s.next_rx_sequence);
    v(s.param_count);
    v(s.param_set_hash);
    v(s.param_source);
    v(s.param_generation);
    v(s.param_load_detail);
    v(s.log_decimation);
    FaultRecord::fields(s.last_fault, v);
    v(s.clock_source);
    v(s.core_clock_hz);
    v(s.tick_rate_millihz);
    v(s.uart_baud);
    v(s.board_flags);
  }
  friend constexpr bool operator==(const Hello&, const Hello&) = default;
};

struct CommandAck {
  static constexpr MessageId kId = MessageId::kCommandAck;
  std::uint16_t request_sequence = 0;
  std::uint8_t command = 0;  ///< Command
  std::uint8_t status = 0;   ///< CommandStatus
  std::uint32_t tick = 0;    ///< the tick (Telemetry::tick) whose start applied it
  std::uint8_t arm = 0;      ///< arm / start: firmware::ArmResult of that tick; else 0
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.request_sequence);
    v(s.command);
    v(s.status);
    v(s.tick);
    v(s.arm);
  }
  friend constexpr bool operator==(const CommandAck&, const CommandAck&) = default;
};

/// One tick of the loop (firmware::Telemetry, plus the tick's own cost).
struct Telemetry {
  static constexpr MessageId kId = MessageId::kTelemetry;
  std::uint32_t tick = 0;
  std::uint8_t mode = 0;       ///< firmware::Mode
  std::uint8_t fault = 0;      ///< firmware::FaultReason
  std::uint8_t arm = 0;        ///< firmware::ArmResult of the latest request
  std::uint8_t law_flags = 0;  ///< control::LawFlags
  std::uint16_t encoder_count = 0;  ///< raw 16-bit counter
  std::uint16_t adc_code = 0;       ///< raw 12-bit ball-sensor code
  float theta1_rad = 0.0F;          ///< measured
  float theta2_rad = 0.0F;          ///< measured (unwrapped, from the wheel's origin)
  float theta1_dot_rad_s = 0.0F;    ///< estimated
  float theta2_dot_rad_s = 0.0F;    ///< estimated
  float normal_force_n = 0.0F;      ///< N of (16) from the measured angle and estimated rate
  float normal_force_check_n = 0.0F;  ///< the N the supervisor compares (lag-compensated rate)
  float law_v = 0.0F;               ///< (37) before saturation
  float commanded_v = 0.0F;         ///< what the DAC was asked for
  std::uint16_t dac_code = 0;
  std::uint16_t skipped_periods = 0;
  std::uint32_t tick_cycles = 0;    ///< the tick interrupt's own cost [core cycles]
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.tick);
    v(s.mode);
    v(s.fault);
    v(s.arm);
    v(s.law_flags);
    v(s.encoder_count);
    v(s.adc_code);
    v(s.theta1_rad);
    v(s.theta2_rad);
    v(s.theta1_dot_rad_s);
    v(s.theta2_dot_rad_s);
    v(s.normal_force_n);
    v(s.normal_force_check_n);
    v(s.law_v);
    v(s.commanded_v);
    v(s.dac_code);
    v(s.skipped_periods);
    v(s.tick_cycles);
  }
  friend constexpr bool operator==(const Telemetry&, const Telemetry&) = default;
};

/// Everything the board counted on the link since boot.
struct Counters {
  static constexpr MessageId kId = MessageId::kCounters;
  std::uint32_t rx_bytes = 0;
  std::uint32_t frames_ok = 0;          ///< good CRC and version
  std::uint32_t cobs_errors = 0;
  std::uint32_t too_short = 0;          ///< truncated
  std::uint32_t crc_errors = 0;         ///< corrupted
  std::uint32_t oversized = 0;
  std::uint32_t wrong_version = 0;
  std::uint32_t unknown_message = 0;
  std::uint32_t malformed = 0;          ///< good frame, bad payload
  std::uint32_t replayed = 0;
  std::uint32_t rx_overruns = 0;        ///< bytes the UART driver lost before the application read them
  std::uint32_t telemetry_dropped = 0;  ///< ticks whose telemetry did not reach the wire (queue or link full)
  std::uint32_t tx_frames = 0;
  std::uint32_t commands_received = 0;  ///< Command frames accepted
  std::uint32_t commands_applied = 0;   ///< ... applied by the tick
  std::uint32_t nacks = 0;
  std::uint32_t tick_isr_max_cycles = 0;  ///< the tick interrupt's largest cost since boot, entry to return [core cycles; 0: not measured]
  std::uint32_t uart_isr_max_cycles = 0;  ///< the USART interrupt's largest cost per entry since boot [core cycles; 0: not measured]
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.rx_bytes);
    v(s.frames_ok);
    v(s.cobs_errors);
    v(s.too_short);
    v(s.crc_errors);
    v(s.oversized);
    v(s.wrong_version);
    v(s.unknown_message);
    v(s.malformed);
    v(s.replayed);
    v(s.rx_overruns);
    v(s.telemetry_dropped);
    v(s.tx_frames);
    v(s.commands_received);
    v(s.commands_applied);
    v(s.nacks);
    v(s.tick_isr_max_cycles);
    v(s.uart_isr_max_cycles);
  }
  friend constexpr bool operator==(const Counters&, const Counters&) = default;
};

struct Nack {
  static constexpr MessageId kId = MessageId::kNack;
  std::uint16_t request_sequence = 0;
  std::uint8_t request_id = 0;   ///< MessageId of the refused request
  std::uint8_t reason = 0;       ///< NackReason
  std::uint16_t param_id = 0;    ///< the offending parameter (0: none)
  std::uint8_t bound_kind = 0;   ///< BoundKind
  float bound = 0.0F;            ///< the violated minimum or maximum
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.request_sequence);
    v(s.request_id);
    v(s.reason);
    v(s.param_id);
    v(s.bound_kind);
    v(s.bound);
  }
  friend constexpr bool operator==(const Nack&, const Nack&) = default;
};

struct LogAck {
  static constexpr MessageId kId = MessageId::kLogAck;
  std::uint16_t request_sequence = 0;
  std::uint16_t decimation = 0;
  std::uint32_t tick = 0;  ///< the first tick logged at the new rate
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.request_sequence);
    v(s.decimation);
    v(s.tick);
  }
  friend constexpr bool operator==(const LogAck&, const LogAck&) = default;
};

/// firmware::ParamType on the wire.
struct ParamInfo {
  static constexpr MessageId kId = MessageId::kParamInfo;
  std::uint16_t request_sequence = 0;
  std::uint16_t index = 0;  ///< row in the table, 0..count-1
  std::uint16_t count = 0;  ///< rows in the table
  std::uint16_t id = 0;     ///< stable id
  std::uint8_t type = 0;    ///< firmware::ParamType
  float value = 0.0F;
  float minimum = 0.0F;
  float maximum = 0.0F;
  float default_value = 0.0F;
  Text<kMaxNameLength> name{};
  Text<kMaxUnitLength> unit{};
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.request_sequence);
    v(s.index);
    v(s.count);
    v(s.id);
    v(s.type);
    v(s.value);
    v(s.minimum);
    v(s.maximum);
    v(s.default_value);
    v(s.name);
    v(s.unit);
  }
  friend constexpr bool operator==(const ParamInfo&, const ParamInfo&) = default;
};

struct ParamSetAck {
  static constexpr MessageId kId = MessageId::kParamSetAck;
  std::uint16_t request_sequence = 0;
  std::uint8_t count = 0;          ///< values changed
  std::uint32_t tick = 0;          ///< the tick whose start put them into the loop
  std::uint32_t param_set_hash = 0;
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.request_sequence);
    v(s.count);
    v(s.tick);
    v(s.param_set_hash);
  }
  friend constexpr bool operator==(const ParamSetAck&, const ParamSetAck&) = default;
};

struct ParamSaveAck {
  static constexpr MessageId kId = MessageId::kParamSaveAck;
  std::uint16_t request_sequence = 0;
  std::uint8_t slot = 0;            ///< 0 or 1
  std::uint32_t generation = 0;     ///< the slot's save counter
  std::uint32_t param_set_hash = 0;
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.request_sequence);
    v(s.slot);
    v(s.generation);
    v(s.param_set_hash);
  }
  friend constexpr bool operator==(const ParamSaveAck&, const ParamSaveAck&) = default;
};

struct ParamListEnd {
  static constexpr MessageId kId = MessageId::kParamListEnd;
  std::uint16_t request_sequence = 0;
  std::uint16_t count = 0;
  std::uint32_t param_set_hash = 0;
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.request_sequence);
    v(s.count);
    v(s.param_set_hash);
  }
  friend constexpr bool operator==(const ParamListEnd&, const ParamListEnd&) = default;
};

/// PilActuator::flags.
inline constexpr std::uint8_t kPilTickCompleted = 1U << 0U;  ///< hal::Peripherals::tick_completed() was called (the watchdog's refresh)
inline constexpr std::uint8_t kPilUnsolicited = 1U << 1U;  ///< a tick the board ran without a new sensor frame (a link time-out)

/// Processor in the loop: the board's answer to a PilSensor frame (or, with
/// kPilUnsolicited, a tick it ran on its own clock): what the loop wrote to
/// the DAC and the amplifier's enable in that tick, and the tick's telemetry.
struct PilActuator {
  static constexpr MessageId kId = MessageId::kPilActuator;
  std::uint16_t dac_code = 0;
  bool amplifier_enabled = false;
  std::uint32_t sensor_tick = 0;   ///< PilSensor::tick of the sensors the tick ran on
  std::uint8_t flags = 0;          ///< kPilTickCompleted, kPilUnsolicited
  std::uint16_t late_frames = 0;   ///< real-time clock: ticks since the session's start that ran without a new frame (saturates)
  /// Thread mode's cost of the latest earlier exchange that moved a frame:
  /// its sensor frame in (deframe, checks, queue) and its answer out (encode,
  /// the port's write), the tick interrupt's time excluded [core cycles];
  /// 0 where the image does not measure it. (telemetry.tick_cycles is the
  /// tick interrupt's cost for this answer's own tick.)
  std::uint32_t frame_cycles = 0;
  Telemetry telemetry{};  ///< that tick's
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.dac_code);
    v(s.amplifier_enabled);
    v(s.sensor_tick);
    v(s.flags);
    v(s.late_frames);
    v(s.frame_cycles);
    Telemetry::fields(s.telemetry, v);
  }
  friend constexpr bool operator==(const PilActuator&, const PilActuator&) = default;
};

/// The answer to PilStart: the session is set up (applied in the tick at `tick`).
struct PilStartAck {
  static constexpr MessageId kId = MessageId::kPilStartAck;
  std::uint16_t request_sequence = 0;
  std::uint8_t clock = 0;           ///< PilClock
  std::uint16_t timeout_ticks = 0;
  std::uint32_t param_set_hash = 0; ///< the parameters the new loop runs with
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.request_sequence);
    v(s.clock);
    v(s.timeout_ticks);
    v(s.param_set_hash);
  }
  friend constexpr bool operator==(const PilStartAck&, const PilStartAck&) = default;
};

/// PilStopAck::ended.
enum class PilEnd : std::uint8_t {
  kStopped = 0,    ///< this PilStop ended the session
  kTimedOut = 1,   ///< the session had already ended at its link time-out (kLinkTimeout)
  kNoSession = 2,  ///< no session since boot or since the previous PilStop
};

/// The answer to PilStop: the session is over (its every answer sent before this).
struct PilStopAck {
  static constexpr MessageId kId = MessageId::kPilStopAck;
  std::uint16_t request_sequence = 0;
  std::uint8_t ended = 0;           ///< PilEnd
  std::uint32_t ticks = 0;          ///< ticks the ended session ran (0 with kNoSession)
  template <class S, class V>
  static constexpr void fields(S& s, V& v) {
    v(s.request_sequence);
    v(s.ended);
    v(s.ticks);
  }
  friend constexpr bool operator==(const PilStopAck&, const PilStopAck&) = default;
};

static_assert(max_payload_size<Hello>() <= kMaxPayload);
static_assert(max_payload_size<ParamInfo>() <= kMaxPayload);
static_assert(max_payload_size<ParamSetRequest>() <= kMaxPayload);
static_assert(max_payload_size<PilActuator>() <= kMaxPayload);
static_assert(fixed_size<Telemetry>() && max_payload_size<Telemetry>() == 52);

}  // namespace ballwheel::link
