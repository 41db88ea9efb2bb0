# hal/host/: the peripherals of hal::Peripherals as the simulated plant drives
# them (host build only). Host code: double precision is allowed here, but no
# heap and no exceptions in the per-tick path, like the board's backend.
add_library(ballwheel_hal_host STATIC src/simulated_peripherals.cpp src/simulated_flash.cpp)
add_library(ballwheel::hal_host ALIAS ballwheel_hal_host)
target_include_directories(ballwheel_hal_host PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(ballwheel_hal_host PUBLIC ballwheel::hal)
target_compile_features(ballwheel_hal_host PUBLIC cxx_std_20)
ballwheel_warnings(ballwheel_hal_host)
