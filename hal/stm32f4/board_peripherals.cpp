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

void BoardPeripherals::init(const ClockTree& clocks, const Stm32f4Board& board) {
  using namespace reg;
  board_ = &board;
  zero_volt_code_ = board.description().dac_code_for_voltage(0.0F);
  adc_timeout_counts_ = cycles::from_us(board.adc_timeout_us, clocks.sysclk_hz);
  Rcc& rcc = reg::rcc();

  // Amplifier off and the codec held in reset before anything else moves.
  gpio::configure_output_low(board.amplifier_enable);
  gpio::configure_output_low(board.codec_reset);
  gpio::configure_output_low(board.led_enabled);

  // DAC channel 1, buffered, at the 0 V code before it is enabled (RM0090 §14.2).
  gpio::configure(board.motor_dac, gpio_mode::kAnalog, gpio_pull::kNone);
  rcc.APB1ENR = rcc.APB1ENR | rcc_apb1enr::kDacen;
  (void)rcc.APB1ENR;
  dac().DHR12R1 = zero_volt_code_;
  dac().CR = dac_cr::kEn1;

  // Encoder: TIM3 CH1/CH2, encoder mode 3 (x4), full 16-bit range
  // (RM0090 §18.3.12: ARR set before the counter is enabled).
  gpio::configure(board.encoder_a, gpio_mode::kAlternate, gpio_pull::kUp);
  gpio::configure(board.encoder_b, gpio_mode::kAlternate, gpio_pull::kUp);
  rcc.APB1ENR = rcc.APB1ENR | rcc_apb1enr::kTim3en;
  (void)rcc.APB1ENR;
  Tim& enc = tim3();
  enc.CR1 = 0;
  enc.PSC = 0;
  enc.ARR = 0xFFFFU;
  enc.CCMR1 = tim_ccmr1::kCc1sTi1 | (board.encoder_filter << tim_ccmr1::kIc1fShift) |
              tim_ccmr1::kCc2sTi2 | (board.encoder_filter << tim_ccmr1::kIc2fShift);
  enc.CCER = tim_ccer::kCc1e | tim_ccer::kCc2e;  // both inputs non-inverted
  enc.SMCR = tim_smcr::kSmsEncoderMode3;
  enc.CNT = 0;
  enc.CR1 = tim_cr1::kCen;

  // Ball sensor: ADC1, 12 bits, right aligned, one regular conversion of the
  // sensor channel, 15-cycle sampling (RM0090 §13.13).
  gpio::configure(board.ball_sensor, gpio_mode::kAnalog, gpio_pull::kNone);
  rcc.APB2ENR = rcc.APB2ENR | rcc_apb2enr::kAdc1en;
  (void)rcc.APB2ENR;
  adc_common().CCR = board.adc_prescaler_code << adc::kCcrAdcpreShift;
  Adc& a = adc1();
  a.CR1 = 0;  // RES = 00: 12 bits
  a.SMPR2 = adc::kSmp15Cycles << (3U * board.ball_adc_channel);
  a.SQR1 = 0;  // L = 0: one conversion
  a.SQR3 = board.ball_adc_channel;
  a.CR2 = adc::kCr2Adon;
  // t_STAB: the ADC needs 3 us after ADON before the first conversion (datasheet 6.3.21).
  const std::uint32_t t0 = cycles::now();
  while (cycles::since(t0) < cycles::from_us(3, clocks.sysclk_hz)) {
  }
}

void BoardPeripherals::start_ball_conversion() {
  reg::adc1().CR2 = reg::adc::kCr2Adon | reg::adc::kCr2Swstart;
}

std::uint16_t BoardPeripherals::encoder_count() {
  return static_cast<std::uint16_t>(reg::tim3().CNT & 0xFFFFU);
}

std::uint16_t BoardPeripherals::ball_adc_code() {
  reg::Adc& a = reg::adc1();
  if (!sensor_fault_) {
    const bool done = cycles::wait_until([&] { return (a.SR & reg::adc::kSrEoc) != 0U; },
                                         adc_timeout_counts_);
    if (done) {
      consecutive_timeouts_ = 0;
    } else {
      ++adc_timeouts_;
      if (++consecutive_timeouts_ >= board_->adc_timeouts_to_fault) {
        sensor_fault_ = true;
        write_motor_dac(zero_volt_code_);
        set_amplifier_enabled(false);
      }
    }
  }
  // Reading DR clears EOC. After a time-out it holds the previous conversion.
  return static_cast<std::uint16_t>(a.DR & 0x0FFFU);
}

void BoardPeripherals::write_motor_dac(std::uint16_t code) {
  const std::uint16_t c = sensor_fault_ ? zero_volt_code_ : (code > kDacMaxCode ? kDacMaxCode : code);
  reg::dac().DHR12R1 = c;
}

void BoardPeripherals::set_amplifier_enabled(bool enabled) {
  const bool on = enabled && !sensor_fault_;
  amplifier_enabled_ = on;
  gpio::write(board_->amplifier_enable, on);
  gpio::write(board_->led_enabled, on);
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

}  // namespace ballwheel::hal::stm32f4
