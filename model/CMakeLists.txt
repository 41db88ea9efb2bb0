# model/: the physics of the ball and wheel, nothing else (Ho, Tu, Lin (14)-(19)).
# Header-only templates on the scalar type (float on the board, double in the
# simulator). ballwheel_model_check compiles them for float and double with the
# target's flags, so that a double promotion or a heap call fails the build.
add_library(ballwheel_model INTERFACE)
add_library(ballwheel::model ALIAS ballwheel_model)
target_include_directories(ballwheel_model INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_compile_features(ballwheel_model INTERFACE cxx_std_20)

add_library(ballwheel_model_check STATIC src/instantiate.cpp)
target_link_libraries(ballwheel_model_check PRIVATE ballwheel_model)
ballwheel_target_code(ballwheel_model_check)
