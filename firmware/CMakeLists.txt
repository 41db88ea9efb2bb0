# firmware/: the 1 kHz loop, its parameters and the board's application layer.
# These sources are compiled, unchanged, into the simulator and the host tools
# (host build) and into the board image (cross build).
#
#   ballwheel::link      the wire format (include/ballwheel/link/): header-only,
#                        freestanding, shared by the image and the host tools
#   ballwheel::firmware  the loop (ControlLoop), the parameter table and the
#                        parameter store over a flash device; knows nothing of
#                        the link's frames
#   ballwheel::app       the application layer on the link: commands, the
#                        parameter protocol, telemetry, counters, Hello
# Dependencies point one way: app -> (link, firmware), firmware -> control -> model.
add_library(ballwheel_link INTERFACE)
add_library(ballwheel::link ALIAS ballwheel_link)
target_include_directories(ballwheel_link INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_compile_features(ballwheel_link INTERFACE cxx_std_20)

add_library(ballwheel_firmware STATIC src/control_loop.cpp src/parameters.cpp src/parameter_store.cpp)
add_library(ballwheel::firmware ALIAS ballwheel_firmware)
target_include_directories(ballwheel_firmware PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(ballwheel_firmware PUBLIC ballwheel::control ballwheel::hal PRIVATE ballwheel::link)
ballwheel_target_code(ballwheel_firmware)

add_library(ballwheel_app STATIC src/app/application.cpp)
add_library(ballwheel::app ALIAS ballwheel_app)
target_link_libraries(ballwheel_app PUBLIC ballwheel::firmware ballwheel::link ballwheel::hal)
ballwheel_target_code(ballwheel_app)

# Processor in the loop (docs/pil.md): hal::Peripherals over the link and the
# session's server, on top of the application layer.
add_library(ballwheel_pil STATIC src/pil/pil_server.cpp)
add_library(ballwheel::pil ALIAS ballwheel_pil)
target_link_libraries(ballwheel_pil PUBLIC ballwheel::app ballwheel::firmware ballwheel::link ballwheel::hal)
ballwheel_target_code(ballwheel_pil)

if(CMAKE_CROSSCOMPILING AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/target/CMakeLists.txt)
  add_subdirectory(target)
endif()
