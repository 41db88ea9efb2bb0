# firmware/target/: the STM32F405/407 image (cross build only): start-up code,
# linker script, main(). The control loop itself is firmware/src, unchanged.
include(BallwheelStm32f4)

set(image_sources startup.cpp main.cpp)
set(image_libs ballwheel::app ballwheel::firmware ballwheel::hal_stm32f4)

# The board image: flash this one.
ballwheel_stm32f4_image(ballwheel_stm32f4 SOURCES ${image_sources} LIBS ${image_libs})

# The emulator image (docs/emulator.md): the same code, with the ball's
# conversion started by software, the two checks QEMU's timers trip turned off,
# and its parameters in RAM (QEMU has no flash interface). It runs until QEMU
# is stopped and never arms by itself.
ballwheel_stm32f4_image(ballwheel_stm32f4_emulator SOURCES ${image_sources} LIBS ${image_libs}
  DEFINITIONS BALLWHEEL_EMULATOR_RUN=1)

# The fault-test image (fault_test.hpp, docs/emulator.md): the emulator image
# plus arming at every tick and one fault or stall chosen by QEMU's command
# line; it exits QEMU at tick 800 of a boot. tests/target runs it.
ballwheel_stm32f4_image(ballwheel_stm32f4_fault_test SOURCES ${image_sources} fault_test.cpp LIBS ${image_libs}
  DEFINITIONS BALLWHEEL_EMULATOR_RUN=1 BALLWHEEL_FAULT_TEST=1)

# The processor-in-the-loop image (docs/pil.md): the board image's loop and
# link with pil::LinkPeripherals for its peripherals and pil::PilServer for
# its tick; `ballwheel-sim run --loop qemu|pil` drives it.
ballwheel_stm32f4_image(ballwheel_stm32f4_pil SOURCES startup.cpp main_pil.cpp
  LIBS ballwheel::pil ballwheel::app ballwheel::firmware ballwheel::hal_stm32f4)
# The same PIL image with semihosting file I/O instead of USART1 for its byte
# transport (hal/stm32f4/semihost_port.hpp): QEMU only, `--loop qemu`'s
# default (one emulator exit per frame instead of a round trip per byte).
# Never flash it: its semihosting calls fault on a board without a debugger.
ballwheel_stm32f4_image(ballwheel_stm32f4_pil_semihost SOURCES startup.cpp main_pil.cpp
  LIBS ballwheel::pil ballwheel::app ballwheel::firmware ballwheel::hal_stm32f4
  DEFINITIONS BALLWHEEL_PIL_SEMIHOST=1)

# `cmake --build --preset stm32f4 --target flash`: writes the board image over
# ST-LINK with OpenOCD's STM32F4-Discovery configuration, verifies, resets.
# (docs/hardware.md also gives the st-flash command of stlink-tools.)
find_program(BALLWHEEL_OPENOCD openocd)
set(BALLWHEEL_OPENOCD_BOARD board/stm32f4discovery.cfg CACHE STRING "OpenOCD board script for `flash`")
if(BALLWHEEL_OPENOCD)
  add_custom_target(flash
    COMMAND ${BALLWHEEL_OPENOCD} -f ${BALLWHEEL_OPENOCD_BOARD}
            -c "program $<TARGET_FILE:ballwheel_stm32f4> verify reset exit"
    DEPENDS ballwheel_stm32f4
    USES_TERMINAL
    COMMENT "Flashing ballwheel_stm32f4.elf with OpenOCD (${BALLWHEEL_OPENOCD_BOARD})")
else()
  add_custom_target(flash
    COMMAND ${CMAKE_COMMAND} -E echo "flash: openocd not found (apt-get install openocd), or use st-flash: docs/hardware.md"
    COMMAND ${CMAKE_COMMAND} -E false
    DEPENDS ballwheel_stm32f4)
endif()

# Canaries for the tests in tests/target/ (built only on request): one image
# that calls malloc, whose link must fail, and one with a double operation,
# which the no-double check must reject.
option(BALLWHEEL_TARGET_CANARIES "Define the canary images used by tests/target" OFF)
if(BALLWHEEL_TARGET_CANARIES)
  foreach(canary malloc double)
    ballwheel_stm32f4_image(ballwheel_canary_${canary}
      SOURCES startup.cpp ${PROJECT_SOURCE_DIR}/tests/target/canary_${canary}.cpp
      LIBS ballwheel::hal_stm32f4)
    set_target_properties(ballwheel_canary_${canary} PROPERTIES EXCLUDE_FROM_ALL ON)
  endforeach()
endif()
