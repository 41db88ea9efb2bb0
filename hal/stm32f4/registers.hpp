#pragma once
// Every STM32F405/407 register this image touches, in one place, typed.
//
// Written from the reference manual RM0090 (STM32F405/415, STM32F407/417,
// STM32F427/437, STM32F429/439; section numbers of Rev 19) and, for the core
// peripherals (SysTick, NVIC, SCB), the Cortex-M4 Devices Generic User Guide
// (ARM DUI 0553). No vendor header exists as a Debian package, so the blocks
// below are the small subset used, each a struct laid over its base address
// with static_asserts on the offsets. Only peripherals present on the F405 as
// well as the F407 appear (the F405 is what QEMU's netduinoplus2 emulates).
//
// Access rules: every member is volatile (a read or write is one bus access);
// the blocks are reached through the inline accessors at the bottom and are
// never copied.

#include <cstddef>
#include <cstdint>

namespace ballwheel::hal::stm32f4::reg {

using Reg = volatile std::uint32_t;

// ---------------------------------------------------------------------------
// Base addresses: RM0090 §2.3 "Memory map", Table 1.
inline constexpr std::uintptr_t kTim2Base = 0x4000'0000U;
inline constexpr std::uintptr_t kTim3Base = 0x4000'0400U;
inline constexpr std::uintptr_t kTim5Base = 0x4000'0C00U;
inline constexpr std::uintptr_t kIwdgBase = 0x4000'3000U;
inline constexpr std::uintptr_t kPwrBase = 0x4000'7000U;
inline constexpr std::uintptr_t kDacBase = 0x4000'7400U;
inline constexpr std::uintptr_t kUsart1Base = 0x4001'1000U;
inline constexpr std::uintptr_t kAdc1Base = 0x4001'2000U;
inline constexpr std::uintptr_t kAdcCommonBase = 0x4001'2300U;
inline constexpr std::uintptr_t kExtiBase = 0x4001'3C00U;
inline constexpr std::uintptr_t kGpioBase = 0x4002'0000U;  ///< GPIOA; port n at + n * 0x400
inline constexpr std::uintptr_t kGpioStride = 0x400U;
inline constexpr std::uintptr_t kRccBase = 0x4002'3800U;
inline constexpr std::uintptr_t kFlashBase = 0x4002'3C00U;
inline constexpr std::uintptr_t kDbgmcuBase = 0xE004'2000U;  ///< RM0090 §38.16
inline constexpr std::uintptr_t kSysTickBase = 0xE000'E010U;  ///< DUI 0553 §4.4
inline constexpr std::uintptr_t kNvicBase = 0xE000'E100U;     ///< DUI 0553 §4.2
inline constexpr std::uintptr_t kScbBase = 0xE000'ED00U;      ///< DUI 0553 §4.3
inline constexpr std::uintptr_t kMpuBase = 0xE000'ED90U;      ///< DUI 0553 §4.5

// ---------------------------------------------------------------------------
// Embedded flash interface: RM0090 §3.9 "Flash interface registers".
struct Flash {
  Reg ACR, KEYR, OPTKEYR, SR, CR, OPTCR;
};
static_assert(offsetof(Flash, OPTCR) == 0x14);
namespace flash_acr {  // §3.9.1 FLASH_ACR
inline constexpr std::uint32_t kLatencyMask = 0x7U;  ///< LATENCY[2:0], wait states
inline constexpr std::uint32_t kPrften = 1U << 8;    ///< prefetch
inline constexpr std::uint32_t kIcen = 1U << 9;      ///< instruction cache
inline constexpr std::uint32_t kDcen = 1U << 10;     ///< data cache
inline constexpr std::uint32_t kIcrst = 1U << 11;    ///< instruction cache reset (ICEN = 0 first)
inline constexpr std::uint32_t kDcrst = 1U << 12;    ///< data cache reset (DCEN = 0 first)
}  // namespace flash_acr
namespace flash_key {  // §3.9.2 FLASH_KEYR: the unlock sequence of FLASH_CR
inline constexpr std::uint32_t kKey1 = 0x4567'0123U;
inline constexpr std::uint32_t kKey2 = 0xCDEF'89ABU;
}  // namespace flash_key
namespace flash_sr {  // §3.9.4 FLASH_SR (error bits rc_w1)
inline constexpr std::uint32_t kEop = 1U << 0;
inline constexpr std::uint32_t kOperr = 1U << 1;
inline constexpr std::uint32_t kWrperr = 1U << 4;  ///< write protection
inline constexpr std::uint32_t kPgaerr = 1U << 5;  ///< alignment
inline constexpr std::uint32_t kPgperr = 1U << 6;  ///< parallelism (PSIZE vs access width)
inline constexpr std::uint32_t kPgserr = 1U << 7;  ///< sequence
inline constexpr std::uint32_t kBsy = 1U << 16;
inline constexpr std::uint32_t kErrors = kOperr | kWrperr | kPgaerr | kPgperr | kPgserr;
}  // namespace flash_sr
namespace flash_cr {  // §3.9.5 FLASH_CR
inline constexpr std::uint32_t kPg = 1U << 0;
inline constexpr std::uint32_t kSer = 1U << 1;
inline constexpr std::uint32_t kSnbShift = 3;        ///< SNB[3:0]: the sector to erase
inline constexpr std::uint32_t kPsizeX8 = 0U << 8;   ///< byte access: any VDD (1.8-3.6 V)
inline constexpr std::uint32_t kPsizeX32 = 2U << 8;  ///< word parallelism: VDD 2.7-3.6 V
inline constexpr std::uint32_t kStrt = 1U << 16;
inline constexpr std::uint32_t kLock = 1U << 31;
}  // namespace flash_cr

// ---------------------------------------------------------------------------
// Power controller: RM0090 §5.4.1 PWR_CR (F405/407: VOS is the single bit 14).
struct Pwr {
  Reg CR, CSR;
};
namespace pwr_cr {
inline constexpr std::uint32_t kVosScale1 = 1U << 14;  ///< needed for 168 MHz
inline constexpr std::uint32_t kPvde = 1U << 4;        ///< programmable voltage detector on
inline constexpr unsigned kPlsShift = 5;               ///< PLS[2:0]: the PVD threshold (datasheet: 000 2.0 V .. 111 2.9 V)
inline constexpr std::uint32_t kPlsMask = 0x7U << kPlsShift;
}  // namespace pwr_cr
namespace pwr_csr {
inline constexpr std::uint32_t kPvdo = 1U << 2;  ///< VDD is below the PVD threshold
}

// ---------------------------------------------------------------------------
// Reset and clock control for STM32F405/407: RM0090 §7.3.
struct Rcc {
  Reg CR;          // 0x00 §7.3.1
  Reg PLLCFGR;     // 0x04 §7.3.2
  Reg CFGR;        // 0x08 §7.3.3
  Reg CIR;         // 0x0C
  Reg AHB1RSTR;    // 0x10
  Reg AHB2RSTR;    // 0x14
  Reg AHB3RSTR;    // 0x18
  Reg reserved0;   // 0x1C
  Reg APB1RSTR;    // 0x20
  Reg APB2RSTR;    // 0x24
  Reg reserved1[2];
  Reg AHB1ENR;     // 0x30 §7.3.10
  Reg AHB2ENR;     // 0x34
  Reg AHB3ENR;     // 0x38
  Reg reserved2;
  Reg APB1ENR;     // 0x40 §7.3.13
  Reg APB2ENR;     // 0x44 §7.3.14
  Reg reserved3[2];
  Reg AHB1LPENR, AHB2LPENR, AHB3LPENR, reserved4, APB1LPENR, APB2LPENR, reserved5[2];
  Reg BDCR;        // 0x70
  Reg CSR;         // 0x74 §7.3.21
};
static_assert(offsetof(Rcc, AHB1ENR) == 0x30);
static_assert(offsetof(Rcc, APB1ENR) == 0x40);
static_assert(offsetof(Rcc, APB2ENR) == 0x44);
static_assert(offsetof(Rcc, CSR) == 0x74);

namespace rcc_cr {
inline constexpr std::uint32_t kHsion = 1U << 0;
inline constexpr std::uint32_t kHsirdy = 1U << 1;
inline constexpr std::uint32_t kHseon = 1U << 16;
inline constexpr std::uint32_t kHserdy = 1U << 17;
inline constexpr std::uint32_t kHsebyp = 1U << 18;
inline constexpr std::uint32_t kCsson = 1U << 19;  ///< clock security system: NMI on HSE loss
inline constexpr std::uint32_t kPllon = 1U << 24;
inline constexpr std::uint32_t kPllrdy = 1U << 25;
}  // namespace rcc_cr

namespace rcc_pllcfgr {
inline constexpr unsigned kPllmShift = 0;   ///< PLLM[5:0]: VCO input = source / M (1..2 MHz)
inline constexpr unsigned kPllnShift = 6;   ///< PLLN[8:0]: VCO = input * N (100..432 MHz)
inline constexpr unsigned kPllpShift = 16;  ///< PLLP[1:0]: 00 -> /2, 01 -> /4, 10 -> /6, 11 -> /8
inline constexpr std::uint32_t kPllsrcHse = 1U << 22;
inline constexpr unsigned kPllqShift = 24;  ///< PLLQ[3:0]: 48 MHz domain = VCO / Q
/// The fields above; every other bit is reserved and keeps its reset value
/// (bit 29 resets to 1).
inline constexpr std::uint32_t kFieldsMask = 0x3FU | (0x1FFU << 6) | (0x3U << 16) | (1U << 22) |
                                             (0xFU << 24);
}  // namespace rcc_pllcfgr

namespace rcc_cfgr {
inline constexpr std::uint32_t kSwMask = 0x3U;      ///< SW[1:0]
inline constexpr std::uint32_t kSwHsi = 0x0U;
inline constexpr std::uint32_t kSwHse = 0x1U;
inline constexpr std::uint32_t kSwPll = 0x2U;
inline constexpr unsigned kSwsShift = 2;            ///< SWS[1:0], same coding as SW
inline constexpr unsigned kHpreShift = 4;           ///< HPRE[3:0]: 0xxx -> /1
inline constexpr unsigned kPpre1Shift = 10;         ///< PPRE1[2:0]: 0xx /1, 100 /2, 101 /4
inline constexpr unsigned kPpre2Shift = 13;         ///< PPRE2[2:0]: same coding
inline constexpr std::uint32_t kPpreMask = 0x7U;
}  // namespace rcc_cfgr

namespace rcc_ahb1enr {
inline constexpr std::uint32_t kGpioaen = 1U << 0;  ///< port n: bit n (A..I)
}
namespace rcc_cfgr_sw {
inline constexpr std::uint32_t kMask = 0x3U;  ///< SW[1:0] of RCC_CFGR; 00 = HSI
}
namespace rcc_apb1enr {
inline constexpr std::uint32_t kTim2en = 1U << 0;
inline constexpr std::uint32_t kTim3en = 1U << 1;
inline constexpr std::uint32_t kTim5en = 1U << 3;
inline constexpr std::uint32_t kPwren = 1U << 28;
inline constexpr std::uint32_t kDacen = 1U << 29;
}  // namespace rcc_apb1enr
namespace rcc_apb2enr {
inline constexpr std::uint32_t kUsart1en = 1U << 4;
inline constexpr std::uint32_t kAdc1en = 1U << 8;
}  // namespace rcc_apb2enr
namespace rcc_csr {
inline constexpr std::uint32_t kLsion = 1U << 0;
inline constexpr std::uint32_t kRmvf = 1U << 24;     ///< write 1: clear the reset flags
inline constexpr std::uint32_t kBorrstf = 1U << 25;
inline constexpr std::uint32_t kPinrstf = 1U << 26;
inline constexpr std::uint32_t kPorrstf = 1U << 27;
inline constexpr std::uint32_t kSftrstf = 1U << 28;
inline constexpr std::uint32_t kIwdgrstf = 1U << 29;
inline constexpr std::uint32_t kWwdgrstf = 1U << 30;
inline constexpr std::uint32_t kLpwrrstf = 1U << 31;
}  // namespace rcc_csr

// ---------------------------------------------------------------------------
// GPIO: RM0090 §8.4.
struct Gpio {
  Reg MODER;    // 0x00 §8.4.1: 2 bits per pin, 00 in, 01 out, 10 alternate, 11 analog
  Reg OTYPER;   // 0x04 §8.4.2: 0 push-pull
  Reg OSPEEDR;  // 0x08 §8.4.3
  Reg PUPDR;    // 0x0C §8.4.4: 00 none, 01 pull-up, 10 pull-down
  Reg IDR;      // 0x10
  Reg ODR;      // 0x14
  Reg BSRR;     // 0x18 §8.4.7: bit n sets pin n, bit n+16 resets it (atomic)
  Reg LCKR;     // 0x1C
  Reg AFR[2];   // 0x20 AFRL (pins 0-7), 0x24 AFRH (pins 8-15): 4 bits per pin
};
static_assert(offsetof(Gpio, BSRR) == 0x18);
static_assert(offsetof(Gpio, AFR) == 0x20);
namespace gpio_mode {
inline constexpr std::uint32_t kInput = 0U;
inline constexpr std::uint32_t kOutput = 1U;
inline constexpr std::uint32_t kAlternate = 2U;
inline constexpr std::uint32_t kAnalog = 3U;
}  // namespace gpio_mode
namespace gpio_pull {
inline constexpr std::uint32_t kNone = 0U;
inline constexpr std::uint32_t kUp = 1U;
inline constexpr std::uint32_t kDown = 2U;
}  // namespace gpio_pull

// ---------------------------------------------------------------------------
// General-purpose timers TIM2 to TIM5: RM0090 §18.4 (TIM2, TIM5: 32-bit counter;
// TIM3, TIM4: 16-bit).
struct Tim {
  Reg CR1;    // 0x00 §18.4.1
  Reg CR2;    // 0x04
  Reg SMCR;   // 0x08 §18.4.3
  Reg DIER;   // 0x0C §18.4.4
  Reg SR;     // 0x10 §18.4.5 (rc_w0: write 0 to clear a flag, 1 leaves it)
  Reg EGR;    // 0x14 §18.4.6
  Reg CCMR1;  // 0x18 §18.4.7
  Reg CCMR2;  // 0x1C
  Reg CCER;   // 0x20 §18.4.9
  Reg CNT;    // 0x24
  Reg PSC;    // 0x28: counter clock = timer clock / (PSC + 1)
  Reg ARR;    // 0x2C: period = ARR + 1 counts
  Reg reserved0;  // 0x30 (RCR on the advanced timers)
  Reg CCR1;   // 0x34 §18.4.13: compare value / captured count of channel 1
  Reg CCR2;   // 0x38
  Reg CCR3;   // 0x3C
  Reg CCR4;   // 0x40
};
static_assert(offsetof(Tim, CNT) == 0x24);
static_assert(offsetof(Tim, ARR) == 0x2C);
static_assert(offsetof(Tim, CCR2) == 0x38);
static_assert(offsetof(Tim, CCR3) == 0x3C);
namespace tim_cr1 {
inline constexpr std::uint32_t kCen = 1U << 0;
inline constexpr std::uint32_t kUrs = 1U << 2;  ///< only over/underflow raises UIF (not EGR.UG)
}  // namespace tim_cr1
namespace tim_smcr {
inline constexpr std::uint32_t kSmsEncoderMode3 = 0x3U;  ///< §18.3.12: count on TI1 and TI2 edges
inline constexpr std::uint32_t kSmsExternalClock1 = 0x7U;  ///< §18.3.14: count rising edges of TRGI
inline constexpr unsigned kTsShift = 4;  ///< TS[2:0]: trigger input; 000 = ITR0 (for TIM5: TIM2's TRGO; RM0090 §18.4.3, the TIMx internal trigger connection table)
}
namespace tim_cr2 {
inline constexpr std::uint32_t kMmsUpdate = 0x2U << 4;  ///< §18.4.2 MMS = 010: the update event is TRGO
}
namespace tim_dier {
inline constexpr std::uint32_t kUie = 1U << 0;
}
namespace tim_sr {
inline constexpr std::uint32_t kUif = 1U << 0;
inline constexpr std::uint32_t kCc3if = 1U << 3;   ///< channel 3 captured (cleared by reading CCR3)
inline constexpr std::uint32_t kCc3of = 1U << 11;  ///< channel 3 captured again before CCR3 was read
}
namespace tim_egr {
inline constexpr std::uint32_t kUg = 1U << 0;  ///< reload PSC and ARR now
}
namespace tim_ccmr1 {
inline constexpr std::uint32_t kCc1sTi1 = 0x1U << 0;  ///< IC1 on TI1
inline constexpr unsigned kIc1fShift = 4;
inline constexpr std::uint32_t kCc2sTi2 = 0x1U << 8;  ///< IC2 on TI2
inline constexpr unsigned kIc2fShift = 12;
/// OC2M = 111, PWM mode 2 (§18.4.7): in upcounting OC2REF is low while
/// CNT < CCR2 and high from CCR2 on: one rising edge per period at CNT = CCR2.
inline constexpr std::uint32_t kOc2mPwm2 = 0x7U << 12;
}  // namespace tim_ccmr1
namespace tim_ccmr2 {
inline constexpr std::uint32_t kCc3sTi3 = 0x1U << 0;  ///< IC3 on TI3 (§18.4.8)
inline constexpr unsigned kIc3fShift = 4;
}  // namespace tim_ccmr2
namespace tim_ccer {
inline constexpr std::uint32_t kCc1e = 1U << 0;
inline constexpr std::uint32_t kCc1p = 1U << 1;  ///< inverts TI1 (reverses the count direction)
inline constexpr std::uint32_t kCc2e = 1U << 4;
inline constexpr std::uint32_t kCc3e = 1U << 8;  ///< capture enabled on channel 3 (CC3P = CC3NP = 0: rising edge)
}  // namespace tim_ccer

// ---------------------------------------------------------------------------
// Independent watchdog: RM0090 §21.4.
struct Iwdg {
  Reg KR, PR, RLR, SR;
};
namespace iwdg_bits {
inline constexpr std::uint32_t kKeyReload = 0xAAAAU;
inline constexpr std::uint32_t kKeyUnlock = 0x5555U;  ///< write access to PR and RLR
inline constexpr std::uint32_t kKeyStart = 0xCCCCU;
inline constexpr std::uint32_t kSrBusy = 0x3U;        ///< PVU | RVU: an update in progress
}  // namespace iwdg_bits

// ---------------------------------------------------------------------------
// DAC: RM0090 §14.5.
struct Dac {
  Reg CR;       // 0x00 §14.5.1
  Reg SWTRIGR;  // 0x04
  Reg DHR12R1;  // 0x08 §14.5.3: channel 1, 12 bits right aligned
  Reg DHR12L1, DHR8R1, DHR12R2, DHR12L2, DHR8R2, DHR12RD, DHR12LD, DHR8RD;
  Reg DOR1;     // 0x2C: what channel 1 outputs
};
static_assert(offsetof(Dac, DHR12R1) == 0x08);
static_assert(offsetof(Dac, DOR1) == 0x2C);
namespace dac_cr {
inline constexpr std::uint32_t kEn1 = 1U << 0;
inline constexpr std::uint32_t kBoff1 = 1U << 1;  ///< 1: output buffer off (left 0: buffered)
}  // namespace dac_cr

// ---------------------------------------------------------------------------
// USART: RM0090 §30.6.
struct Usart {
  Reg SR;    // 0x00 §30.6.1
  Reg DR;    // 0x04
  Reg BRR;   // 0x08 §30.6.3: with OVER8 = 0, BRR = f_pclk / baud
  Reg CR1;   // 0x0C §30.6.4
  Reg CR2;   // 0x10
  Reg CR3;   // 0x14
  Reg GTPR;  // 0x18
};
static_assert(offsetof(Usart, CR1) == 0x0C);
namespace usart_sr {
inline constexpr std::uint32_t kOre = 1U << 3;
inline constexpr std::uint32_t kRxne = 1U << 5;
inline constexpr std::uint32_t kTxe = 1U << 7;
}  // namespace usart_sr
namespace usart_cr1 {
inline constexpr std::uint32_t kRe = 1U << 2;
inline constexpr std::uint32_t kTe = 1U << 3;
inline constexpr std::uint32_t kRxneie = 1U << 5;  ///< interrupt on RXNE or ORE
inline constexpr std::uint32_t kTxeie = 1U << 7;   ///< interrupt on TXE
inline constexpr std::uint32_t kUe = 1U << 13;
inline constexpr std::uint32_t kOver8 = 1U << 15;  ///< 8x oversampling (left 0: 16x)
}  // namespace usart_cr1

// ---------------------------------------------------------------------------
// ADC: RM0090 §13.13.
struct Adc {
  Reg SR;     // 0x00 §13.13.1
  Reg CR1;    // 0x04 §13.13.2
  Reg CR2;    // 0x08 §13.13.3
  Reg SMPR1;  // 0x0C channels 10-18
  Reg SMPR2;  // 0x10 §13.13.5 channels 0-9, 3 bits each
  Reg JOFR[4];
  Reg HTR, LTR;
  Reg SQR1;   // 0x2C: L[3:0] at bit 20 = number of conversions - 1
  Reg SQR2;   // 0x30
  Reg SQR3;   // 0x34: SQ1[4:0] = first channel
  Reg JSQR;
  Reg JDR[4];
  Reg DR;     // 0x4C §13.13.14
};
static_assert(offsetof(Adc, SQR1) == 0x2C);
static_assert(offsetof(Adc, DR) == 0x4C);
struct AdcCommon {
  Reg CSR, CCR, CDR;  // §13.13.16 ADC_CCR: ADCPRE[1:0] at bit 16
};
namespace adc {
inline constexpr std::uint32_t kSrEoc = 1U << 1;
inline constexpr std::uint32_t kCr2Adon = 1U << 0;
inline constexpr std::uint32_t kCr2Swstart = 1U << 30;
inline constexpr std::uint32_t kCr2ExtenRising = 0x1U << 28;   ///< EXTEN = 01: regular conversion on the trigger's rising edge
inline constexpr std::uint32_t kCr2ExtselTim2Cc2 = 0x3U << 24;  ///< EXTSEL = 0011: TIM2's CC2 event (§13.13.3)
inline constexpr unsigned kCcrAdcpreShift = 16;  ///< 00 /2, 01 /4, 10 /6, 11 /8 of PCLK2
inline constexpr std::uint32_t kSmp15Cycles = 0x1U;
}  // namespace adc

// ---------------------------------------------------------------------------
// External interrupt controller: RM0090 §12.3 (line 16 = the PVD output).
struct Exti {
  Reg IMR, EMR, RTSR, FTSR, SWIER, PR;  // PR: rc_w1
};
static_assert(offsetof(Exti, PR) == 0x14);
inline constexpr unsigned kExtiLinePvd = 16;

// ---------------------------------------------------------------------------
// Debug MCU freeze: RM0090 §38.16.4 DBGMCU_APB1_FZ.
struct Dbgmcu {
  Reg IDCODE, CR, APB1_FZ, APB2_FZ;
};
namespace dbgmcu_bits {
inline constexpr std::uint32_t kApb1Tim2Stop = 1U << 0;
inline constexpr std::uint32_t kApb1IwdgStop = 1U << 12;  ///< the watchdog stops while halted
}  // namespace dbgmcu_bits

// ---------------------------------------------------------------------------
// Cortex-M4 core peripherals (ARM DUI 0553).
struct SysTick {
  Reg CTRL, LOAD, VAL, CALIB;  // §4.4: a 24-bit down counter
};
namespace systick {
inline constexpr std::uint32_t kEnable = 1U << 0;
inline constexpr std::uint32_t kClkSourceCpu = 1U << 2;  ///< counts processor clock cycles
inline constexpr std::uint32_t kMax = 0x00FF'FFFFU;
}  // namespace systick

struct Nvic {
  Reg ISER[8];  // 0xE000E100 §4.2.2
  Reg reserved0[24];
  Reg ICER[8];  // 0xE000E180
  Reg reserved1[24];
  Reg ISPR[8];  // 0xE000E200
  Reg reserved2[24];
  Reg ICPR[8];  // 0xE000E280
  Reg reserved3[24];
  Reg IABR[8];  // 0xE000E300
  Reg reserved4[56];
  volatile std::uint8_t IPR[240];  // 0xE000E400 §4.2.7: one byte per IRQ, top 4 bits used
};
static_assert(offsetof(Nvic, ICER) == 0x80);
static_assert(offsetof(Nvic, IPR) == 0x300);

struct Scb {
  Reg CPUID, ICSR, VTOR, AIRCR, SCR, CCR;
  volatile std::uint8_t SHPR[12];
  Reg SHCSR;  // 0x24
  Reg CFSR;   // 0x28 configurable fault status (MMFSR | BFSR | UFSR)
  Reg HFSR;   // 0x2C
  Reg DFSR, MMFAR, BFAR, AFSR;
};
static_assert(offsetof(Scb, CFSR) == 0x28);
static_assert(offsetof(Scb, BFAR) == 0x38);
namespace scb_bits {
inline constexpr std::uint32_t kAircrVectkey = 0x05FAU << 16;
inline constexpr std::uint32_t kAircrSysresetreq = 1U << 2;
inline constexpr std::uint32_t kCcrDiv0Trp = 1U << 4;          ///< §4.3.8: integer divide by 0 is a UsageFault
inline constexpr std::uint32_t kShcsrMemfaultena = 1U << 16;   ///< §4.3.9
inline constexpr std::uint32_t kShcsrBusfaultena = 1U << 17;
inline constexpr std::uint32_t kShcsrUsgfaultena = 1U << 18;
// CFSR (§4.3.10): MMFSR bits 0-7, BFSR 8-15, UFSR 16-31.
inline constexpr std::uint32_t kCfsrMstkerr = 1U << 4;    ///< MemManage on exception entry stacking
inline constexpr std::uint32_t kCfsrMlsperr = 1U << 5;    ///< ... on lazy FP state preservation
inline constexpr std::uint32_t kCfsrMmarvalid = 1U << 7;
inline constexpr std::uint32_t kCfsrStkerr = 1U << 12;    ///< BusFault on exception entry stacking
inline constexpr std::uint32_t kCfsrLsperr = 1U << 13;
inline constexpr std::uint32_t kCfsrBfarvalid = 1U << 15;
}  // namespace scb_bits

// Memory protection unit (ARMv7-M PMSA): DUI 0553 §4.5.
struct Mpu {
  Reg TYPE, CTRL, RNR, RBAR, RASR;
};
static_assert(offsetof(Mpu, RASR) == 0x10);
namespace mpu_bits {
inline constexpr std::uint32_t kCtrlEnable = 1U << 0;
inline constexpr std::uint32_t kCtrlPrivdefena = 1U << 2;  ///< the default map where no region applies
inline constexpr std::uint32_t kRasrEnable = 1U << 0;
inline constexpr unsigned kRasrSizeShift = 1;              ///< region size 2^(SIZE + 1) bytes
inline constexpr std::uint32_t kRasrXn = 1U << 28;
// AP[2:0] (bits 26:24) = 000: no access, privileged or not.
}  // namespace mpu_bits
inline constexpr std::uintptr_t kCpacrAddress = 0xE000'ED88U;  ///< DUI 0553 §4.6.1

// ---------------------------------------------------------------------------
// Accessors. reinterpret_cast of a fixed address: the one place it happens.
// NOLINTBEGIN(performance-no-int-to-ptr)
inline Flash& flash() { return *reinterpret_cast<Flash*>(kFlashBase); }
inline Pwr& pwr() { return *reinterpret_cast<Pwr*>(kPwrBase); }
inline Rcc& rcc() { return *reinterpret_cast<Rcc*>(kRccBase); }
inline Gpio& gpio(std::uint32_t port) {
  return *reinterpret_cast<Gpio*>(kGpioBase + port * kGpioStride);
}
inline Tim& tim2() { return *reinterpret_cast<Tim*>(kTim2Base); }
inline Tim& tim3() { return *reinterpret_cast<Tim*>(kTim3Base); }
inline Tim& tim5() { return *reinterpret_cast<Tim*>(kTim5Base); }
inline Iwdg& iwdg() { return *reinterpret_cast<Iwdg*>(kIwdgBase); }
inline Dac& dac() { return *reinterpret_cast<Dac*>(kDacBase); }
inline Usart& usart1() { return *reinterpret_cast<Usart*>(kUsart1Base); }
inline Adc& adc1() { return *reinterpret_cast<Adc*>(kAdc1Base); }
inline AdcCommon& adc_common() { return *reinterpret_cast<AdcCommon*>(kAdcCommonBase); }
inline Dbgmcu& dbgmcu() { return *reinterpret_cast<Dbgmcu*>(kDbgmcuBase); }
inline SysTick& systick_regs() { return *reinterpret_cast<SysTick*>(kSysTickBase); }
inline Nvic& nvic() { return *reinterpret_cast<Nvic*>(kNvicBase); }
inline Scb& scb() { return *reinterpret_cast<Scb*>(kScbBase); }
inline Mpu& mpu() { return *reinterpret_cast<Mpu*>(kMpuBase); }
inline Exti& exti() { return *reinterpret_cast<Exti*>(kExtiBase); }
// NOLINTEND(performance-no-int-to-ptr)

}  // namespace ballwheel::hal::stm32f4::reg
