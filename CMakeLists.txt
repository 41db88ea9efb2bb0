# Ball-and-wheel controller: full-state-feedback linearization (Ho, Tu, Lin).
# Targets mirror the folders; dependencies point one way:
#   model <- control <- firmware <- (hal backend) <- host_sim
cmake_minimum_required(VERSION 3.25)
project(ballwheel VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(ProjectWarnings)

# The cross build (cmake/toolchain-arm-none-eabi.cmake) builds only what runs on
# the board; the host build adds the simulator, the tests and the benchmarks.
if(CMAKE_CROSSCOMPILING)
  set(BALLWHEEL_HOST OFF)
else()
  set(BALLWHEEL_HOST ON)
endif()

option(BALLWHEEL_BUILD_TESTS "Build the GoogleTest suite" ${BALLWHEEL_HOST})

if(BALLWHEEL_HOST)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
endif()

add_subdirectory(model)
add_subdirectory(control)
add_subdirectory(hal)
add_subdirectory(firmware)

if(BALLWHEEL_HOST)
  find_package(SUNDIALS 6.4 REQUIRED)
  add_subdirectory(host_sim)
  if(BALLWHEEL_BUILD_TESTS)
    enable_testing()
    find_package(GTest REQUIRED)
    add_subdirectory(tests)
  endif()
endif()
