# firmware/: the 1 kHz loop. These sources are compiled, unchanged, into the
# simulator (host build) and into the board image (cross build).
add_library(ballwheel_firmware STATIC src/control_loop.cpp)
add_library(ballwheel::firmware ALIAS ballwheel_firmware)
target_include_directories(ballwheel_firmware PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(ballwheel_firmware PUBLIC ballwheel::control ballwheel::hal)
ballwheel_target_code(ballwheel_firmware)

if(CMAKE_CROSSCOMPILING AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/target/CMakeLists.txt)
  add_subdirectory(target)
endif()
