# control/: the law only (linearizing coordinates, (37), (42), saturation,
# the domain guard, pole placement, velocity estimation). Knows no hardware.
add_library(ballwheel_control INTERFACE)
add_library(ballwheel::control ALIAS ballwheel_control)
target_include_directories(ballwheel_control INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(ballwheel_control INTERFACE ballwheel::model)

# Host-only linear design tools (Jacobian linearization, Ackermann) use Eigen.
if(BALLWHEEL_HOST)
  add_library(ballwheel_control_design INTERFACE)
  add_library(ballwheel::control_design ALIAS ballwheel_control_design)
  target_link_libraries(ballwheel_control_design INTERFACE ballwheel::control Eigen3::Eigen)
endif()

# Compile the templates for float and double with the target's flags.
add_library(ballwheel_control_check STATIC src/instantiate.cpp)
target_link_libraries(ballwheel_control_check PRIVATE ballwheel_control)
ballwheel_target_code(ballwheel_control_check)
