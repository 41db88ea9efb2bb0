# Cross toolchain for the STM32F405/407 (Cortex-M4F): Debian's gcc-arm-none-eabi
# with newlib-nano. Used by the `stm32f4` configure preset and by the host test
# in tests/target/, which configures an identical build in its own directory.
#
# Every compile: -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
# (single-precision FPU, hard-float ABI), sections per function and object so
# that the link (--gc-sections, cmake/BallwheelStm32f4.cmake) drops what is not
# reachable; C++ without exceptions, RTTI or thread-safe statics (no OS).
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(BALLWHEEL_CROSS_PREFIX arm-none-eabi- CACHE STRING "Prefix of the cross tools")
find_program(CMAKE_C_COMPILER ${BALLWHEEL_CROSS_PREFIX}gcc REQUIRED)
find_program(CMAKE_CXX_COMPILER ${BALLWHEEL_CROSS_PREFIX}g++ REQUIRED)
find_program(CMAKE_OBJCOPY ${BALLWHEEL_CROSS_PREFIX}objcopy REQUIRED)
find_program(CMAKE_OBJDUMP ${BALLWHEEL_CROSS_PREFIX}objdump REQUIRED)
find_program(CMAKE_NM ${BALLWHEEL_CROSS_PREFIX}nm REQUIRED)
find_program(CMAKE_SIZE ${BALLWHEEL_CROSS_PREFIX}size REQUIRED)

# No startup files exist until firmware/target is linked: probe with a library.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(BALLWHEEL_CPU_FLAGS "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard")
set(BALLWHEEL_COMMON_FLAGS
    "${BALLWHEEL_CPU_FLAGS} -ffunction-sections -fdata-sections -g -fstack-usage -fcallgraph-info=su")
set(CMAKE_C_FLAGS_INIT "${BALLWHEEL_COMMON_FLAGS}")
set(CMAKE_CXX_FLAGS_INIT "${BALLWHEEL_COMMON_FLAGS} -fno-exceptions -fno-rtti -fno-threadsafe-statics")
# -O2 rather than CMake's -O3 for Release: -O3 inlines the status-line
# formatting into main() several times over (19 KiB) for no gain. A cache
# entry, because CMake appends its own -O3 to the _INIT value.
set(CMAKE_C_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "Release flags of the cross build")
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "Release flags of the cross build")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${BALLWHEEL_CPU_FLAGS} --specs=nano.specs -nostartfiles -Wl,--gc-sections")

# Headers and libraries come from the cross sysroot only; programs from the host.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
