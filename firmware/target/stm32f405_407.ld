/* Linker script for the STM32F405xx / STM32F407xx (RM0090 §2.3, §2.4):
 *   1 MiB flash at 0x08000000 (the boot alias at 0 maps it with BOOT0 low),
 *   128 KiB SRAM at 0x20000000 (SRAM1 112 KiB + SRAM2 16 KiB, contiguous).
 * The 64 KiB CCM at 0x10000000 is left unused.
 *
 * RAM layout, bottom up: the stack guard, the main stack, .data, .bss,
 * .noinit, the fault stack. The guard (1 KiB at the start of SRAM) is an MPU
 * region no code may touch (hal/stm32f4/fault.cpp), so an overflow of the
 * stack faults at its first push below the stack, and the fault handler (which
 * stops the motor before it touches any stack, then moves to the fault stack)
 * stays in control; below the guard SRAM ends. The guard is larger than any
 * single frame, so no function can step over it. The stack's and the fault
 * stack's sizes and the guard are checked against the computed worst cases by
 * the size report (cmake/stm32f4_report.py) after every link.
 */
ENTRY(Reset_Handler)

MEMORY
{
  /* Sectors 0-9 (16, 16, 16, 16, 64, 5 x 128 KiB): the image. */
  FLASH  (rx)  : ORIGIN = 0x08000000, LENGTH = 768K
  /* Sectors 10 and 11: the parameter store's two slots (hal/stm32f4/flash.hpp,
   * board_stm32f4.hpp param_*). Nothing is linked here: an image that
   * outgrows FLASH fails to link instead of landing in a sector a save erases. */
  PARAMS (r)   : ORIGIN = 0x080C0000, LENGTH = 256K
  RAM    (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}
_sparams = ORIGIN(PARAMS);
_eparams = ORIGIN(PARAMS) + LENGTH(PARAMS);

_stack_size = 8K;
_guard_size = 1024;
_fault_stack_size = 256;

SECTIONS
{
  .isr_vector ORIGIN(FLASH) :
  {
    KEEP(*(.isr_vector))
  } > FLASH

  .text :
  {
    . = ALIGN(4);
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
  } > FLASH

  /* Unwind index of library objects (the project's own code has none). */
  .ARM.exidx :
  {
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
  } > FLASH

  .preinit_array :
  {
    . = ALIGN(4);
    __preinit_array_start = .;
    KEEP(*(.preinit_array*))
    __preinit_array_end = .;
  } > FLASH

  .init_array :
  {
    . = ALIGN(4);
    __init_array_start = .;
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array*))
    __init_array_end = .;
  } > FLASH

  .stack_guard (NOLOAD) :
  {
    . = ALIGN(1024);
    _sguard = .;
    . = . + _guard_size;
    _eguard = .;
  } > RAM

  .stack (NOLOAD) :
  {
    . = ALIGN(8);
    _sstack = .;
    . = . + _stack_size;
    . = ALIGN(8);
    _estack = .;
  } > RAM

  .data :
  {
    . = ALIGN(4);
    _sdata = .;
    /* Code that must run while the flash is busy (hal/stm32f4/flash.cpp):
     * copied to RAM with .data by the start-up code. */
    *(.ramfunc .ramfunc.*)
    *(.data .data.*)
    . = ALIGN(4);
    _edata = .;
  } > RAM AT > FLASH
  _sidata = LOADADDR(.data);

  .bss (NOLOAD) :
  {
    . = ALIGN(4);
    _sbss = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(4);
    _ebss = .;
  } > RAM

  /* Survives a reset: the fault record (hal/stm32f4/fault.cpp). */
  .noinit (NOLOAD) :
  {
    . = ALIGN(4);
    *(.noinit .noinit.*)
    . = ALIGN(4);
  } > RAM

  /* The fault handler's own stack: its SP is set to _efault_stack. */
  .fault_stack (NOLOAD) : ALIGN(8)
  {
    _sfault_stack = .;
    . = . + _fault_stack_size;
    _efault_stack = .;
  } > RAM

  /* No heap: nothing may call malloc (the link wraps it to an undefined symbol). */

  /DISCARD/ :
  {
    *(.ARM.attributes.discard)
  }
}

ASSERT(_sguard == ORIGIN(RAM), "the stack guard must be at the bottom of SRAM")
ASSERT(_sstack == _eguard, "the stack must start right above its guard")
ASSERT(_guard_size == 1024, "fault.cpp's MPU region is 1 KiB")
ASSERT(ORIGIN(PARAMS) == 0x080C0000 && LENGTH(PARAMS) == 256K,
       "the parameter sectors are 10 and 11 (board_stm32f4.hpp param_*)")
ASSERT(ORIGIN(FLASH) + LENGTH(FLASH) == ORIGIN(PARAMS), "the image ends where the parameter sectors begin")
