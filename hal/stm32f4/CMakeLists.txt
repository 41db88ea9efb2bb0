# hal/stm32f4/: register-level drivers for the STM32F405/407 (cross build only).
# Everything a board port changes is in board_stm32f4.hpp (docs/porting.md).
add_library(ballwheel_hal_stm32f4 STATIC
  board_peripherals.cpp
  clock.cpp
  fault.cpp
  flash.cpp
  power.cpp
  tick_timer.cpp
  uart.cpp
  watchdog.cpp)
add_library(ballwheel::hal_stm32f4 ALIAS ballwheel_hal_stm32f4)
# Included as "stm32f4/<file>.hpp".
target_include_directories(ballwheel_hal_stm32f4 PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/..>)
target_link_libraries(ballwheel_hal_stm32f4 PUBLIC ballwheel::hal)
target_compile_features(ballwheel_hal_stm32f4 PUBLIC cxx_std_20)
ballwheel_target_code(ballwheel_hal_stm32f4)

