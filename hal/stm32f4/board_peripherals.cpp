#include "stm32f4/board_peripherals.hpp"

#include "stm32f4/cycle_counter.hpp"
#include "stm32f4/gpio.hpp"
#include "stm32f4/registers.hpp"
#include "stm32f4/tick_timer.hpp"
#include "stm32f4/watchdog.hpp"

namespace ballwheel::hal::stm32f4 {

namespace {
constexpr std::uint16_t kDacMaxCode = 4095;
}

void BoardPeripherals::init(const ClockTree& clocks, const Stm32f4Board& board, SampleTrigger trigger,
                            SupplyReading supply) {
  using namespace reg;
  board_ = &board;
  trigger_ = trigger;
  supply_forced_low_ = supply == SupplyReading::kLowForEmulatorTest;
  const std::uint16_t zero_volt_code = board.description().dac_code_for_voltage(0.0F);
  Rcc& rcc = reg::rcc();

  // Amplifier off and the codec held in reset before anything else moves
  // (safe_outputs_at_reset() did the first two at reset already).
  gpio::configure_output_low(board.amplifier_enable);
  gpio::configure_output_low(board.codec_reset);
  gpio::configure_output_low(board.led_enabled);

  // DAC channel 1, buffered, at the 0 V code before it is enabled (RM0090 §14.2).
  gpio::configure(board.motor_dac, gpio_mode::kAnalog, gpio_pull::kNone);
  rcc.APB1ENR = rcc.APB1ENR | rcc_apb1enr::kDacen;
  (void)rcc.APB1ENR;
  dac().DHR12R1 = zero_volt_code;
  dac().CR = dac_cr::kEn1;

  // Encoder: TIM3 CH1/CH2, encoder mode 3 (x4), full 16-bit range
  // (RM0090 §18.3.12: ARR set before the counter is enabled); channel 3
  // captures the count at the index's rising edge (§18.3.5), filtered like A/B.
  gpio::configure(board.encoder_a, gpio_mode::kAlternate, gpio_pull::kUp);
  gpio::configure(board.encoder_b, gpio_mode::kAlternate, gpio_pull::kUp);
  gpio::configure(board.encoder_index, gpio_mode::kAlternate, gpio_pull::kDown);
  rcc.APB1ENR = rcc.APB1ENR | rcc_apb1enr::kTim3en;
  (void)rcc.APB1ENR;
  Tim& enc = tim3();
  enc.CR1 = 0;
  enc.PSC = 0;
  enc.ARR = 0xFFFFU;
  enc.CCMR1 = tim_ccmr1::kCc1sTi1 | (board.encoder_filter << tim_ccmr1::kIc1fShift) |
              tim_ccmr1::kCc2sTi2 | (board.encoder_filter << tim_ccmr1::kIc2fShift);
  enc.CCMR2 = tim_ccmr2::kCc3sTi3 | (board.encoder_filter << tim_ccmr2::kIc3fShift);
  enc.CCER = tim_ccer::kCc1e | tim_ccer::kCc2e | tim_ccer::kCc3e;  // A, B non-inverted; index rising
  enc.SMCR = tim_smcr::kSmsEncoderMode3;
  enc.CNT = 0;
  enc.SR = 0;
  enc.CR1 = tim_cr1::kCen;

  // Ball sensor: ADC1, 12 bits, right aligned, one regular conversion of the
  // sensor channel, 15-cycle sampling (RM0090 §13.13), started by the rising
  // edge of TIM2's CC2 (tick_timer.cpp), or by software under QEMU.
  gpio::configure(board.ball_sensor, gpio_mode::kAnalog, gpio_pull::kNone);
  rcc.APB2ENR = rcc.APB2ENR | rcc_apb2enr::kAdc1en;
  (void)rcc.APB2ENR;
  adc_common().CCR = board.adc_prescaler_code << adc::kCcrAdcpreShift;
  Adc& a = adc1();
  a.CR1 = 0;  // RES = 00: 12 bits
  a.SMPR2 = adc::kSmp15Cycles << (3U * board.ball_adc_channel);
  a.SQR1 = 0;  // L = 0: one conversion
  a.SQR3 = board.ball_adc_channel;
  a.CR2 = adc::kCr2Adon | (trigger == SampleTrigger::kTimerCompare
                               ? adc::kCr2ExtenRising | adc::kCr2ExtselTim2Cc2
                               : 0U);
  // t_STAB: the ADC needs 3 us after ADON before the first conversion
  // (datasheet 6.3.21); the first trigger comes a period after the timer starts.
  const std::uint32_t t0 = cycles::now();
  while (cycles::since(t0) < cycles::from_us(3, clocks.sysclk_hz)) {
  }
  a.SR = 0;
}

std::uint16_t BoardPeripherals::encoder_count() {
  return static_cast<std::uint16_t>(reg::tim3().CNT & 0xFFFFU);
}

std::uint16_t BoardPeripherals::ball_adc_code() {
  reg::Adc& a = reg::adc1();
  if (trigger_ == SampleTrigger::kSoftwareForEmulator) {
    a.CR2 = reg::adc::kCr2Adon | reg::adc::kCr2Swstart;
    sample_fresh_ = true;
  } else {
    // The conversion the compare event started before this period: done, or
    // it will not be in time for this tick.
    sample_fresh_ = (a.SR & reg::adc::kSrEoc) != 0U;
    if (!sample_fresh_) ++stale_samples_;
  }
  // Reading DR clears EOC. Without EOC it holds the previous conversion.
  return static_cast<std::uint16_t>(a.DR & 0x0FFFU);
}

bool BoardPeripherals::encoder_index(std::uint16_t& count) {
  reg::Tim& t = reg::tim3();
  if ((t.SR & reg::tim_sr::kCc3if) == 0U) return false;
  // Reading CCR3 clears CC3IF; an over-capture (two edges in one period, the
  // wheel at 1 rev/ms) leaves the latest in CCR3, and its flag is dropped.
  count = static_cast<std::uint16_t>(t.CCR3 & 0xFFFFU);
  t.SR = ~reg::tim_sr::kCc3of;  // rc_w0
  return true;
}

void BoardPeripherals::write_motor_dac(std::uint16_t code) {
  reg::dac().DHR12R1 = code > kDacMaxCode ? kDacMaxCode : code;
}

void BoardPeripherals::set_amplifier_enabled(bool enabled) {
  amplifier_enabled_ = enabled;
  gpio::write(board_->amplifier_enable, enabled);
  gpio::write(board_->led_enabled, enabled);
}

std::uint16_t BoardPeripherals::tick_period_count() {
  return static_cast<std::uint16_t>(stm32f4::tick_period_count() & 0xFFFFU);
}

void BoardPeripherals::tick_completed() { watchdog::refresh(); }

void emergency_stop() {
  constexpr const Stm32f4Board& b = kStm32f4Board;
  constexpr std::uint16_t kZero = b.zero_volt_dac_code();
  reg::dac().DHR12R1 = kZero;
  gpio::clear(b.amplifier_enable);
  gpio::clear(b.led_enabled);
  gpio::set(b.led_fault);
}

void safe_outputs_at_reset() {
  using namespace reg;
  constexpr const Stm32f4Board& b = kStm32f4Board;
  // The enable line low first: its level before the pin becomes an output.
  gpio::configure_output_low(b.amplifier_enable);
  gpio::configure_output_low(b.led_enabled);
  // The DAC at the 0 V code, then on: PA4 leaves its floating reset state at
  // 1.50 V, 0 V at the motor (the amplifier is off anyway).
  gpio::configure(b.motor_dac, gpio_mode::kAnalog, gpio_pull::kNone);
  Rcc& rcc = reg::rcc();
  rcc.APB1ENR = rcc.APB1ENR | rcc_apb1enr::kDacen;
  (void)rcc.APB1ENR;
  dac().DHR12R1 = b.zero_volt_dac_code();
  dac().CR = dac_cr::kEn1;
}

}  // namespace ballwheel::hal::stm32f4
