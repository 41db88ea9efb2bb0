#pragma once
// ARM semihosting SYS_EXIT (ARM IHI 0071 "Semihosting for AArch32 and
// AArch64" §6.5): ends an emulator run with an exit status. Used only by the
// emulator image (BALLWHEEL_EMULATOR_RUN); QEMU honours it with
// -semihosting-config enable=on,target=native. On a board without a debugger
// attached, BKPT escalates to HardFault, i.e. the motor-off fault path.

namespace ballwheel::hal::stm32f4 {

[[noreturn]] inline void semihosting_exit(bool success) {
  // ADP_Stopped_ApplicationExit (0x20026) -> status 0; ADP_Stopped_RunTimeErrorUnknown
  // (0x20023) -> status 1.
  const unsigned reason = success ? 0x20026U : 0x20023U;
  register unsigned r0 __asm("r0") = 0x18U;  // SYS_EXIT
  register unsigned r1 __asm("r1") = reason;
  __asm volatile("bkpt 0xAB" : : "r"(r0), "r"(r1) : "memory");
  for (;;) {
  }
}

/// SYS_GET_CMDLINE (IHI 0071 §6.4): the emulator's command line for the image
/// (QEMU: -semihosting-config ...,arg=WORD) into buf, NUL-terminated. Returns
/// false if the host gave none. Emulator images only, like semihosting_exit().
inline bool semihosting_command_line(char* buf, unsigned size) {
  struct Block {
    char* buffer;
    unsigned length;
  };
  Block block{buf, size};
  register unsigned r0 __asm("r0") = 0x15U;  // SYS_GET_CMDLINE
  register Block* r1 __asm("r1") = &block;
  __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0 == 0U;
}

/// SYS_WRITE0 (IHI 0071 §6.25): a NUL-terminated text to the emulator's
/// console (QEMU without a semihosting chardev: its stderr), so that the
/// emulator images' test reports stay off USART1, which carries only link
/// frames. Emulator images only. Blocks for the host's write: thread mode only.
inline void semihosting_write(const char* text) {
  register unsigned r0 __asm("r0") = 0x04U;  // SYS_WRITE0
  register const char* r1 __asm("r1") = text;
  __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
}

}  // namespace ballwheel::hal::stm32f4
