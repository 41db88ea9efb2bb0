# hal/: the only place that touches registers or simulated peripherals.
#   include/ballwheel/hal/  the interface the loop uses and the board description
#   host/                   peripherals driven by the simulated plant (host build)
#   stm32f4/                register-level drivers for the STM32F405/407 (cross build)
add_library(ballwheel_hal INTERFACE)
add_library(ballwheel::hal ALIAS ballwheel_hal)
target_include_directories(ballwheel_hal INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_compile_features(ballwheel_hal INTERFACE cxx_std_20)

if(BALLWHEEL_HOST AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/host/CMakeLists.txt)
  add_subdirectory(host)
endif()
if(CMAKE_CROSSCOMPILING AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/stm32f4/CMakeLists.txt)
  add_subdirectory(stm32f4)
endif()
