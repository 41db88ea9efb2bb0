#pragma once
// The STM32F4-Discovery board (STM32F407VG; the image also runs on an
// STM32F405, QEMU's netduinoplus2) as wired in docs/hardware.md: pin map,
// clocks, which peripheral does what, and the rig's analog scaling.
//
// Everything a port to another STM32F4 board changes is in this file (and, for
// another MCU family, in the rest of hal/stm32f4/: docs/porting.md). The
// conversions between codes and physical units stay in the shared
// hal/include/ballwheel/hal/board.hpp; this file only supplies its numbers.
//
// constexpr only, no code runs from here.

#include <cstdint>

#include "ballwheel/hal/board.hpp"

namespace ballwheel::hal::stm32f4 {

/// GPIO ports by index (RM0090 §2.3: GPIOA at 0x40020000, one port per 0x400).
enum class Port : std::uint8_t { kA = 0, kB = 1, kC = 2, kD = 3, kE = 4 };

struct Pin {
  Port port;
  std::uint8_t number;     ///< 0..15
  std::uint8_t alternate;  ///< AF number for alternate-function pins (RM0090 §8.3.2; datasheet Table 9)
};

/// Clock plan. The Discovery has an 8 MHz crystal (X2) on OSC_IN/OSC_OUT.
struct ClockPlan {
  std::uint32_t hse_hz = 8'000'000;
  std::uint32_t hsi_hz = 16'000'000;  ///< internal RC, +-1 % at 25 C (datasheet 6.3.9)
  // PLL (RM0090 §7.2.3): VCO input = source / M must be 1..2 MHz (2 MHz for
  // least jitter), VCO = input * N in 100..432 MHz, SYSCLK = VCO / P.
  std::uint32_t pll_m_hse = 4;   ///< 8 MHz / 4 = 2 MHz
  std::uint32_t pll_m_hsi = 8;   ///< 16 MHz / 8 = 2 MHz (fallback when the crystal fails)
  std::uint32_t pll_n = 168;     ///< 336 MHz VCO
  std::uint32_t pll_p = 2;       ///< 168 MHz SYSCLK
  std::uint32_t pll_q = 7;       ///< 48 MHz (USB, SDIO, RNG; unused here)
  std::uint32_t ahb_div = 1;     ///< HCLK = 168 MHz (max 168)
  std::uint32_t apb1_div = 4;    ///< PCLK1 = 42 MHz (max 42); APB1 timers x2 = 84 MHz
  std::uint32_t apb2_div = 2;    ///< PCLK2 = 84 MHz (max 84)
  /// RM0090 §3.5.1 Table 10: 168 MHz at VDD 2.7-3.6 V needs 5 wait states
  /// (the Discovery's VDD is 3.0 V).
  std::uint32_t flash_wait_states_pll = 5;
  // Time-outs of the clock start-up, counted in SysTick cycles of the 16 MHz
  // HSI the part runs on while they elapse.
  std::uint32_t hse_startup_timeout_us = 100'000;  ///< crystal start: typically 2 ms
  std::uint32_t pll_lock_timeout_us = 2'000;       ///< lock: typically 100 us
  std::uint32_t switch_timeout_us = 1'000;         ///< SYSCLK switch: a few cycles
  [[nodiscard]] constexpr std::uint32_t pll_sysclk_hz() const {
    return hse_hz / pll_m_hse * pll_n / pll_p;
  }
};

struct Stm32f4Board {
  ClockPlan clocks{};

  // Tick timer: TIM2 (APB1, 32-bit; emulated by QEMU). Counter at 1 MHz,
  // period tick_counts -> update interrupt at exactly 1 kHz.
  std::uint32_t tick_counter_hz = 1'000'000;
  std::uint32_t tick_counts = 1'000;
  std::uint32_t tick_irq = 28;        ///< TIM2 global interrupt (RM0090 §12.2 Table 61)
  /// NVIC priority byte (4 bits used): 2, below USART1's receive (which must
  /// read each byte within one byte time, whatever the tick costs) and above
  /// nothing else in use; the PVD and the faults preempt both.
  std::uint8_t tick_priority = 0x20;

  // Wheel encoder: TIM3 in encoder mode 3 (x4), CH1 = A, CH2 = B, 16-bit count.
  Pin encoder_a{Port::kB, 4, 2};  ///< PB4 TIM3_CH1 (AF2)
  Pin encoder_b{Port::kB, 5, 2};  ///< PB5 TIM3_CH2 (AF2)
  /// The encoder's index (Z) into TIM3 channel 3's input capture: the
  /// counter's value is latched in hardware at the index's rising edge (no
  /// interrupt, no latency, no jitter), and the tick reads it. PC8 is 5 V
  /// tolerant like PB4/PB5 (PB0, the other TIM3_CH3 pin, is an analog pin and
  /// is not) and free on the Discovery. Pulled down: with no index wired it
  /// never rises, and the loop keeps its other origin.
  Pin encoder_index{Port::kC, 8, 2};  ///< PC8 TIM3_CH3 (AF2)
  /// TIMx_CCMR1.ICxF = 0011: f_CK_INT, N = 8: rejects pulses shorter than
  /// 8 / 84 MHz = 95 ns. A 2000-line encoder at 50 rad/s gives 64 k edges/s.
  std::uint32_t encoder_filter = 0x3;

  // Ball sensor: ADC1 channel 1 on PA1, 15-cycle sampling (the conditioning
  // stage's op-amp drives it). Each conversion is started in hardware by
  // TIM2's channel 2 compare event, adc_trigger_lead_counts() before the
  // update that starts the tick, so the result waits in the data register
  // when the tick begins: a fixed sample instant, no waiting in the tick.
  Pin ball_sensor{Port::kA, 1, 0};  ///< PA1 ADC123_IN1
  std::uint32_t ball_adc_channel = 1;
  std::uint32_t adc_prescaler_code = 1;  ///< ADCPRE = 01: PCLK2 / 4 = 21 MHz (max 36)
  std::uint32_t adc_sample_cycles = 15;  ///< SMP = 001 (RM0090 §13.13.5)
  /// Between the end of the conversion and the update [us]: the ADC's trigger
  /// synchronisation (< 2 ADC clocks) and the tick's interrupt entry are far
  /// shorter; the margin keeps the result ready if the sampling time grows.
  std::uint32_t adc_trigger_margin_us = 3;

  /// ADC clock [Hz] for a PCLK2 (ADCPRE: PCLK2 / (2 (code + 1))).
  [[nodiscard]] constexpr std::uint32_t adc_clock_hz(std::uint32_t pclk2_hz) const {
    return pclk2_hz / (2U * (adc_prescaler_code + 1U));
  }
  /// The conversion's start before the update, in TIM2 counts (1 counter
  /// cycle = 1 us): the conversion time, sampling + 12 ADC clocks rounded up,
  /// plus the margin. 5 us at 168 MHz (1.29 us conversion), 10 us on the 16 MHz
  /// HSI fallback (6.75 us).
  [[nodiscard]] constexpr std::uint32_t adc_trigger_lead_counts(std::uint32_t pclk2_hz) const {
    // In us (the counter's 1 MHz) times the ADC clock in MHz: 32 bits suffice.
    const std::uint32_t cycles = adc_sample_cycles + 12U;
    const std::uint32_t adc_mhz = adc_clock_hz(pclk2_hz) / 1'000'000U;
    const std::uint32_t conversion_us = adc_mhz == 0U ? tick_counts : (cycles + adc_mhz - 1U) / adc_mhz;
    return (conversion_us + adc_trigger_margin_us) * (tick_counter_hz / 1'000'000U);
  }

  // Supply supervision: the programmable voltage detector (RM0090 §5.2.3) at
  // PLS = 110, 2.8 V nominal, raises the PVD interrupt (EXTI line 16) while
  // VDD falls, before it reaches the 2.7 V below which 5 flash wait states at
  // 168 MHz are no longer valid (RM0090 §3.5.1, Table 10); 0.2 V below the
  // Discovery's 3.0 V. Its handler is the fault path: motor off, clock to the
  // 16 MHz HSI (0 wait states would do from 1.8 V, the 5 set are more than
  // enough), record, wait for the watchdog. The alternative, BOR level 3 in
  // the option bytes, would program flash at boot (untestable under QEMU,
  // persistent if wrong) and reset without a record (docs/safety.md).
  std::uint32_t pvd_level_code = 6;
  std::uint32_t pvd_irq = 1;  ///< PVD through EXTI line 16 (RM0090 §12.2 Table 61)

  // Motor command: DAC channel 1 on PA4 (buffered). On the Discovery PA4 is
  // also the CS43L22 audio codec's LRCK: the codec is held in reset (PD4 low).
  Pin motor_dac{Port::kA, 4, 0};  ///< PA4 DAC_OUT1
  Pin codec_reset{Port::kD, 4, 0};

  // Amplifier enable: push-pull output, high = enabled. Needs an external
  // 10 kOhm pull-down (docs/hardware.md) so that the amplifier is off while the
  // MCU is in reset or booting.
  Pin amplifier_enable{Port::kD, 10, 0};  ///< PD10

  // LEDs (Discovery LD3..LD6).
  Pin led_heartbeat{Port::kD, 12, 0};  ///< green LD4: toggles every 500 ticks (1 Hz blink)
  Pin led_enabled{Port::kD, 13, 0};    ///< orange LD3: amplifier enabled
  Pin led_fault{Port::kD, 14, 0};      ///< red LD5: loop fault or HAL sensor fault
  Pin led_balancing{Port::kD, 15, 0};  ///< blue LD6: balancing

  // Host link: USART1 (APB2; QEMU's first serial port), 8N1 at
  // hal::kHostLink's 921600 baud (docs/link.md, docs/hardware.md). Receive and
  // transmit by interrupt above the tick (hal/stm32f4/uart.hpp; why not DMA
  // or flow control: docs/performance.md "Interrupts").
  // PB6 is also the codec's I2C SCL (4.7 kOhm pull-up on the board): harmless
  // while the codec is in reset, and a UART line idles high anyway.
  Pin uart_tx{Port::kB, 6, 7};  ///< PB6 USART1_TX (AF7)
  Pin uart_rx{Port::kB, 7, 7};  ///< PB7 USART1_RX (AF7)
  std::uint32_t uart_baud = kHostLink.baud;
  std::uint32_t uart_irq = 37;          ///< USART1 global interrupt (RM0090 §12.2 Table 61)
  /// NVIC priority byte: 1, above the tick's 2. A received byte must leave DR
  /// within one byte time (10.85 us at 921600 8N1) or the next overwrites it
  /// (ORE), and the tick alone can take longer (tracking: ~2100 instructions);
  /// the USART's handler is bounded (a few dozen instructions per byte), so it
  /// delays the tick by microseconds against its 1 ms period. The worst case
  /// of each, and the margins: docs/performance.md "Interrupts".
  std::uint8_t uart_priority = 0x10;
  /// The largest divider error accepted [ppm of the baud]. The receiver
  /// tolerates 3.75 % between both ends at 16x oversampling (RM0090 §30.3.5,
  /// Table 141, 8 data bits, DIV_Fraction = 0); 1.5 % for our divider leaves
  /// 2.25 % for the adapter and the clocks.
  std::uint32_t uart_max_baud_error_ppm = 15'000;

  /// USART1's BRR for a PCLK2 [Hz] (RM0090 §30.3.4, OVER8 = 0: BRR = USARTDIV
  /// x 16 = f_PCLK2 / baud, rounded to nearest).
  [[nodiscard]] constexpr std::uint32_t uart_brr(std::uint32_t pclk2_hz) const {
    return (pclk2_hz + uart_baud / 2U) / uart_baud;
  }
  /// The baud that BRR gives [baud].
  [[nodiscard]] constexpr std::uint32_t uart_actual_baud(std::uint32_t pclk2_hz) const {
    const std::uint32_t brr = uart_brr(pclk2_hz);
    return brr == 0U ? 0U : (pclk2_hz + brr / 2U) / brr;
  }
  /// |actual - nominal| / nominal [ppm].
  [[nodiscard]] constexpr std::uint32_t uart_baud_error_ppm(std::uint32_t pclk2_hz) const {
    const std::uint32_t actual = uart_actual_baud(pclk2_hz);
    const std::uint32_t diff = actual > uart_baud ? actual - uart_baud : uart_baud - actual;
    return static_cast<std::uint32_t>(static_cast<std::uint64_t>(diff) * 1'000'000U / uart_baud);
  }

  // The parameter store's two flash sectors (firmware::ParameterStore; RM0090
  // §3.3 Table 5): sectors 10 and 11, the last two 128 KB sectors of the 1 MB
  // STM32F405/407, which the linker script (firmware/target/stm32f405_407.ld,
  // region PARAMS) keeps out of the image. stm32f4/flash.hpp erases with
  // PSIZE x32 (1-2 s per sector; the PVD guarantees VDD >= 2.8 V while the
  // board runs) and programs bytes (x8).
  std::uint32_t param_first_sector = 10;
  std::uint32_t param_sector_count = 2;
  std::uint32_t param_sector_bytes = 128U * 1024U;
  std::uint32_t param_base_address = 0x080C'0000U;  ///< sector 10
  /// Bounds of the flash operations' waits, from the STM32F405/407 datasheet
  /// (DS8626, "Flash memory programming"): a 128 KB sector erase at x32
  /// parallelism takes 1 s typically and 2 s at most (tERASE128KB), a byte
  /// 16 us typically and 100 us at most (tprog). The erase bound is twice the
  /// maximum: past it the operation is a failure, reported once the flash is
  /// no longer busy (stm32f4/flash_wait.hpp); past the hard limit the flash
  /// is not waited for any longer and the watchdog resets the board.
  std::uint32_t flash_erase_timeout_ms = 4'000;
  std::uint32_t flash_program_timeout_us = 100;
  std::uint32_t flash_hard_limit_ms = 8'000;

  // Independent watchdog (LSI 32 kHz nominal, 17..47 kHz: datasheet 6.3.8):
  // prescaler /4 (PR = 0), reload 160 -> 20 ms nominal, 13.6..37.6 ms.
  std::uint32_t iwdg_prescaler_code = 0;
  std::uint32_t iwdg_reload = 160;

  // The rig's analog scaling, signs and sensor zero are in the shared
  // hal/include/ballwheel/hal/board.hpp (kBoard), so that the simulator
  // predicts exactly the rig this image drives.

  /// The DAC code for 0 V at the motor at compile time, for the fault handlers
  /// (the same rounding as BoardDescription::dac_code_for_voltage(0), which is
  /// not constexpr).
  [[nodiscard]] constexpr std::uint16_t zero_volt_dac_code() const {
    const float code = kBoard.amplifier_zero_v / kBoard.dac_reference_v *
                       static_cast<float>(kBoard.dac_codes);  // positive
    const auto truncated = static_cast<std::uint16_t>(code);
    return code - static_cast<float>(truncated) >= 0.5F ? static_cast<std::uint16_t>(truncated + 1U)
                                                         : truncated;
  }

  /// The shared board description (hal/board.hpp): the rig's conversions.
  [[nodiscard]] constexpr BoardDescription description() const { return kBoard; }
};

inline constexpr Stm32f4Board kStm32f4Board{};

static_assert(kStm32f4Board.clocks.pll_sysclk_hz() == 168'000'000U);
static_assert(kStm32f4Board.tick_counter_hz / kStm32f4Board.tick_counts == 1000U,
              "the loop's period is 1 ms (BoardDescription::tick_period_s)");
static_assert(kStm32f4Board.zero_volt_dac_code() == 2048U);
// 84 MHz / 921600 = 91.15 -> BRR 91: 923077 baud, +0.16 % (docs/link.md).
static_assert(kStm32f4Board.uart_brr(84'000'000U) == 91U);
static_assert(kStm32f4Board.uart_baud_error_ppm(84'000'000U) == 1602U);
static_assert(kStm32f4Board.uart_baud_error_ppm(84'000'000U) <= kStm32f4Board.uart_max_baud_error_ppm,
              "the host link's baud is within tolerance at the intended PCLK2");
static_assert(kStm32f4Board.uart_priority < kStm32f4Board.tick_priority, "USART1's receive preempts the tick");
static_assert(kStm32f4Board.uart_priority > 0x00U, "the PVD (priority 0) preempts USART1");
static_assert(kStm32f4Board.adc_trigger_lead_counts(84'000'000U) == 5U, "5 us at 168 MHz (PCLK2 84 MHz)");
static_assert(kStm32f4Board.adc_trigger_lead_counts(16'000'000U) < kStm32f4Board.tick_counts / 10U,
              "the sample stays within 1 % of the period before the tick even on the HSI");

}  // namespace ballwheel::hal::stm32f4
