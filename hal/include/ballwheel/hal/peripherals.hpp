#pragma once
// The one interface through which the control loop reaches hardware.
//
// Backends: hal/host (peripherals driven by the simulated plant, host_sim/) and
// hal/stm32f4 (registers of the STM32F405/407). The loop (firmware/) sees only
// this class; which backend it gets is decided in one place per build: the
// simulator constructs a host::SimulatedPeripherals, the board's main() a
// stm32f4::BoardPeripherals.
//
// Calling context: every method is called from ControlLoop::tick(), i.e. from
// the 1 kHz timer interrupt on the board (single-threaded in the simulator).
// Time budget: each call returns within 2 us and never blocks unbounded (a
// wait on a hardware flag has a time-out); none allocates or throws.
//
// The destructor is protected and non-virtual: the loop never owns or deletes
// its peripherals (and the board image needs no operator delete).

#include <cstdint>

namespace ballwheel::hal {

class Peripherals {
 public:
  Peripherals(const Peripherals&) = delete;
  Peripherals& operator=(const Peripherals&) = delete;

  /// Raw quadrature count of the wheel encoder: 16 bits, wraps modulo 65536,
  /// 4 counts per encoder line (board.hpp: counts_per_rev). Counting up is
  /// counter-clockwise (theta2 increasing) once board.encoder_sign is applied.
  virtual std::uint16_t encoder_count() = 0;

  /// Ball-sensor sample of this tick: a 12-bit ADC code 0..4095 of the
  /// conditioned sensor voltage (board.hpp: conditioning), sampled at a fixed
  /// instant just before the tick's period began (board: TIM2's compare event
  /// 5 us before the update starts the conversion; host: the sample instant).
  /// Never waits.
  virtual std::uint16_t ball_adc_code() = 0;

  /// Whether the code the latest ball_adc_code() returned was converted for
  /// this tick. false: the converter did not deliver in time, and the code is
  /// the previous conversion's (or 0); the loop latches
  /// FaultReason::kSensorTimeout if it is balancing. Called once per tick,
  /// right after ball_adc_code(); one register read. (Board: ADC1's
  /// end-of-conversion flag; host: true unless a converter time-out is
  /// injected.)
  virtual bool ball_sample_fresh() = 0;

  /// The encoder's index pulse. Returns true if an index edge came since the
  /// previous call, with `count` set to the counter value the hardware latched
  /// at that edge (the same 16-bit counter as encoder_count(); the latest edge
  /// if several came); false otherwise, `count` untouched. Called once per
  /// tick. Default: no index wired, always false. (Board: TIM3 channel 3's
  /// input capture; host: the simulated encoder's index.)
  virtual bool encoder_index(std::uint16_t& /*count*/) { return false; }

  /// Whether the board's thread-mode loop (main(): telemetry out, commands
  /// in) completed a pass since the previous call. The loop latches
  /// FaultReason::kMainLoopStalled when it has not for more than
  /// LoopConfig::max_main_loop_silence_ticks ticks while balancing. Called
  /// once per tick. (Board: a flag main() raises every pass; host: true, the
  /// simulator is the main loop, unless a stall is injected.)
  virtual bool main_loop_ran() = 0;

  /// Motor command: a 12-bit DAC code 0..4095 into the power amplifier
  /// (board.hpp: dac_code_for_voltage). Values above 4095 are clamped.
  virtual void write_motor_dac(std::uint16_t code) = 0;

  /// Amplifier enable (and, on the board, the fault LED's complement). false
  /// removes power from the motor whatever the DAC says.
  virtual void set_amplifier_enabled(bool enabled) = 0;

  /// Hardware count of elapsed tick-timer periods (the 1 kHz tick of
  /// board.hpp's tick_period_s), modulo 2^16. It advances by one at every
  /// period boundary whether or not the tick ran, and nothing in software
  /// advances it. The loop reads it at the start of tick(): an advance of more
  /// than one since the previous tick's start means periods passed without a
  /// tick (skipped ticks); and at the end of tick(): a change within the tick
  /// means the tick ran into the next period (an overrun). It is never used as
  /// a clock for control: the period stays the constant tick_period_s.
  /// (Board: TIM5 counting TIM2's update events; host: the simulated timer.)
  virtual std::uint16_t tick_period_count() = 0;

  /// Called once at the very end of every tick() that completes, after the
  /// outputs of the tick are written. On the board it refreshes the
  /// independent watchdog, so only completed ticks keep the MCU out of reset
  /// (a hung or missing tick interrupt resets the board into idle with the
  /// amplifier off); the host counts the calls.
  virtual void tick_completed() = 0;

  /// Whether the board's supply is below its supervisor's threshold now
  /// (board: the PVD's output PWR_CSR.PVDO, 2.8 V; hal/stm32f4/power.hpp).
  /// The loop refuses to arm while it is (ArmResult::kRefusedSupplyLow) and
  /// latches FaultReason::kSupplyLow at a balancing tick that finds it. Called
  /// at an arm's evaluation and once per balancing tick; one register read.
  /// Default: false (no supervisor).
  virtual bool supply_low() { return false; }

  /// Whether the board runs on the clock the loop was designed for (board:
  /// the crystal through the PLL, its 1 kHz tick and the link's baud within
  /// tolerance; an emulator image, on QEMU's clock, says true and Hello says
  /// so). The loop refuses to arm otherwise (ArmResult::kRefusedClock).
  /// Called at an arm's evaluation only; a load. Default: true.
  virtual bool clock_as_planned() { return true; }

  /// Test seam for the simulator's quantization-free runs (hal/host only; the
  /// board's backend keeps this default). Returning true hands the loop the
  /// exact angles [rad] of this tick's sample, which it then uses instead of
  /// converting the codes it read. Default: false, the codes are used.
  virtual bool exact_angles(float& /*theta1_rad*/, float& /*theta2_rad*/) { return false; }

 protected:
  Peripherals() = default;
  ~Peripherals() = default;
};

}  // namespace ballwheel::hal
