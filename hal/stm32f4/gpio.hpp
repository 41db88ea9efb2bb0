#pragma once
// Pin configuration and output helpers (RM0090 §8.4). Configuration runs at
// start-up; set()/clear() are single BSRR stores (atomic, callable from any
// context, ~2 cycles).

#include <cstdint>

#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4::gpio {

[[nodiscard]] constexpr std::uint32_t port_index(const Pin& p) {
  return static_cast<std::uint32_t>(p.port);
}

/// Enables the port's clock (RM0090 §7.3.10 RCC_AHB1ENR: port n is bit n).
inline void enable_port(const Pin& p) {
  auto& rcc = reg::rcc();
  rcc.AHB1ENR = rcc.AHB1ENR | (reg::rcc_ahb1enr::kGpioaen << port_index(p));
  (void)rcc.AHB1ENR;
}

/// mode: reg::gpio_mode; pull: reg::gpio_pull. Alternate pins take p.alternate.
inline void configure(const Pin& p, std::uint32_t mode, std::uint32_t pull) {
  enable_port(p);
  reg::Gpio& g = reg::gpio(port_index(p));
  const unsigned n = p.number;
  const unsigned two = 2U * n;
  if (mode == reg::gpio_mode::kAlternate) {
    const unsigned idx = n / 8U;
    const unsigned four = 4U * (n % 8U);
    g.AFR[idx] = (g.AFR[idx] & ~(0xFU << four)) | (static_cast<std::uint32_t>(p.alternate) << four);
  }
  g.PUPDR = (g.PUPDR & ~(0x3U << two)) | (pull << two);
  g.OTYPER = g.OTYPER & ~(1U << n);                        // push-pull
  g.OSPEEDR = (g.OSPEEDR & ~(0x3U << two)) | (0x1U << two);  // medium speed: 25 MHz edges suffice
  g.MODER = (g.MODER & ~(0x3U << two)) | (mode << two);
}

inline void set(const Pin& p) { reg::gpio(port_index(p)).BSRR = 1U << p.number; }
inline void clear(const Pin& p) { reg::gpio(port_index(p)).BSRR = 1U << (p.number + 16U); }
inline void write(const Pin& p, bool high) { high ? set(p) : clear(p); }
inline void toggle(const Pin& p) {
  reg::Gpio& g = reg::gpio(port_index(p));
  write(p, (g.ODR & (1U << p.number)) == 0U);
}

/// Output that starts low: the level is written before the pin becomes an output.
inline void configure_output_low(const Pin& p) {
  enable_port(p);
  clear(p);
  configure(p, reg::gpio_mode::kOutput, reg::gpio_pull::kNone);
}

}  // namespace ballwheel::hal::stm32f4::gpio
