#pragma once
// The PIL image's fast byte transport under QEMU (docs/pil.md "Transports"):
// a hal::SerialPort over ARM semihosting file I/O (ARM IHI 0071 §6: SYS_OPEN,
// SYS_READ, SYS_WRITE) on two host files that `ballwheel-sim run --loop qemu`
// creates in a directory of its own and names on QEMU's command line
// (-semihosting-config enable=on,target=native,arg=IN,arg=OUT):
//   IN   a regular file the host appends its frames to; the image reads it
//        from the start, so that a read at its end returns 0 bytes at once;
//   OUT  a FIFO the host reads; each write() is one SYS_WRITE.
// A tick costs two or three emulator exits instead of QEMU 7.2's USART
// model's main-loop round trip per byte.
//
// EMULATOR IMAGES ONLY: every call is BKPT 0xAB, which a debugger or an
// emulator serves; on a board without a debugger it escalates to HardFault
// (the motor-off fault path). Never flash ballwheel_stm32f4_pil_semihost.elf.
//
// Contract (hal::SerialPort):
//  - read() never blocks: IN is a regular file (QEMU's host_read() is a plain
//    read(2) in the vCPU thread, 0 bytes at its end). On a FIFO or a terminal
//    it would stop the whole emulator, interrupts included, until data came:
//    the host must not pass one.
//  - write() hands the bytes to the host at once (write_space() is kMaxWrite:
//    nothing is queued here). SYS_WRITE blocks only while the FIFO is full
//    (64 KiB unread: a host that stopped reading); bytes the host did not take
//    (an error, no reader) are counted in tx_lost().
//  - rx_overruns(): 0 (nothing is dropped on the way in; SYS_READ reports an
//    error as "0 bytes", so none are counted).
// The port cannot wake a WFI: the image's main loop polls it.
//
// Calling context: open() once from main() before the interrupts start;
// read(), write(), write_space(), rx_overruns() from thread mode only, never an
// interrupt. Each call is one emulator exit: about a microsecond of host time
// and ~20 guest instructions. No heap, no exceptions.

#include <cstddef>
#include <cstdint>
#include <span>

#include "ballwheel/hal/serial_port.hpp"

namespace ballwheel::hal::stm32f4 {

namespace semihosting_detail {
/// One semihosting call: operation in r0, parameter block in r1, answer in r0.
inline std::uintptr_t call(std::uintptr_t op, const void* block) {
  register std::uintptr_t r0 __asm("r0") = op;
  register const void* r1 __asm("r1") = block;
  __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}
}  // namespace semihosting_detail

class SemihostPort final : public hal::SerialPort {  // NOLINT(cppcoreguidelines-virtual-class-destructor): final, static, never deleted
 public:
  /// What one write() takes at most (a frame is far smaller: docs/link.md).
  static constexpr std::size_t kMaxWrite = 512;

  SemihostPort() = default;

  /// SYS_OPEN of the host's file `in` for reading ("rb") and `out` for
  /// writing ("wb"), both NUL-terminated. Returns false if the host refused
  /// either (then read() and write() move nothing).
  bool open(const char* in, const char* out) {
    const std::uintptr_t in_handle = open_file(in, 1U /* "rb" */);
    const std::uintptr_t out_handle = open_file(out, 5U /* "wb" */);
    if (in_handle == kNoHandle || out_handle == kNoHandle) return false;
    in_ = in_handle;
    out_ = out_handle;
    open_ = true;
    return true;
  }
  [[nodiscard]] bool is_open() const { return open_; }

  // hal::SerialPort (thread mode).
  std::size_t read(std::span<std::uint8_t> out) override {
    if (!open_ || out.empty()) return 0;
    const std::uintptr_t block[3] = {in_, reinterpret_cast<std::uintptr_t>(out.data()), out.size()};
    const std::uintptr_t not_read = semihosting_detail::call(0x06U /* SYS_READ */, block);
    return not_read >= out.size() ? 0U : out.size() - not_read;
  }
  std::size_t write(std::span<const std::uint8_t> bytes) override {
    if (bytes.size() > kMaxWrite) bytes = bytes.first(kMaxWrite);
    if (!open_ || bytes.empty()) {
      tx_lost_ += static_cast<std::uint32_t>(bytes.size());
      return bytes.size();
    }
    const std::uintptr_t block[3] = {out_, reinterpret_cast<std::uintptr_t>(bytes.data()), bytes.size()};
    const std::uintptr_t not_written = semihosting_detail::call(0x05U /* SYS_WRITE */, block);
    tx_lost_ += static_cast<std::uint32_t>(not_written > bytes.size() ? bytes.size() : not_written);
    return bytes.size();
  }
  [[nodiscard]] std::size_t write_space() const override { return kMaxWrite; }
  [[nodiscard]] std::uint32_t rx_overruns() const override { return 0; }

  /// Bytes the host did not take (SYS_WRITE's remainder, or no terminal open).
  [[nodiscard]] std::uint32_t tx_lost() const { return tx_lost_; }

 private:
  static constexpr std::uintptr_t kNoHandle = static_cast<std::uintptr_t>(-1);
  static std::uintptr_t open_file(const char* path, std::uintptr_t mode) {
    std::size_t length = 0;
    while (path[length] != '\0') ++length;
    const std::uintptr_t block[3] = {reinterpret_cast<std::uintptr_t>(path), mode, length};
    return semihosting_detail::call(0x01U /* SYS_OPEN */, block);
  }

  std::uintptr_t in_ = 0;
  std::uintptr_t out_ = 0;
  bool open_ = false;
  std::uint32_t tx_lost_ = 0;
};

}  // namespace ballwheel::hal::stm32f4
