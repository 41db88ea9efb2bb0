#include "stm32f4/watchdog.hpp"

#include "stm32f4/cycle_counter.hpp"
#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4::watchdog {

void start(const Stm32f4Board& board) {
  using namespace reg;
  dbgmcu().APB1_FZ = dbgmcu().APB1_FZ | dbgmcu_bits::kApb1IwdgStop | dbgmcu_bits::kApb1Tim2Stop;
  Iwdg& w = iwdg();
  w.KR = iwdg_bits::kKeyStart;  // starts the LSI and the counter (RM0090 §21.3.2)
  // A volatile register: each key write is a separate bus access the IWDG acts on.
  // cppcheck-suppress redundantAssignment
  w.KR = iwdg_bits::kKeyUnlock;
  w.PR = board.iwdg_prescaler_code;
  w.RLR = board.iwdg_reload;
  // PR/RLR reach the LSI domain after up to 5 LSI periods (~0.3 ms): bounded wait.
  (void)cycles::wait_until([&] { return (w.SR & iwdg_bits::kSrBusy) == 0U; }, cycles::kMaxWait);
  w.KR = iwdg_bits::kKeyReload;
}

const char* take_reset_cause() {
  using namespace reg;
  Rcc& rcc = reg::rcc();
  const std::uint32_t csr = rcc.CSR;
  rcc.CSR = rcc.CSR | rcc_csr::kRmvf;
  // Most specific first: a watchdog or software reset also sets PINRSTF.
  if ((csr & rcc_csr::kIwdgrstf) != 0U) return "iwdg";
  if ((csr & rcc_csr::kWwdgrstf) != 0U) return "wwdg";
  if ((csr & rcc_csr::kLpwrrstf) != 0U) return "lowpower";
  if ((csr & rcc_csr::kSftrstf) != 0U) return "software";
  if ((csr & rcc_csr::kPorrstf) != 0U) return "power-on";
  if ((csr & rcc_csr::kBorrstf) != 0U) return "brown-out";
  if ((csr & rcc_csr::kPinrstf) != 0U) return "pin";
  return "none";
}

}  // namespace ballwheel::hal::stm32f4::watchdog
