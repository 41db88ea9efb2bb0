# host_sim/: SUNDIALS and the command line.
#   ballwheel_sim   the library: scenario parsing, the simulator (plant between
#                   ticks, the real loop at the ticks), summary and output; the
#                   batch runs (worker pool, sweep, Monte Carlo)
#   ballwheel-sim   the thin command-line tool over it
#   ballwheel-link  the host's end of the board's link (serial or TCP):
#                   hello, params, commands, record (docs/link.md)
#   paper-experiment  runs ballwheel-sim on scenarios/paper_experiment.toml
find_package(CLI11 REQUIRED)
find_package(tomlplusplus 3 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)  # header-only Boost.Math: Student's t for the confidence intervals

add_library(ballwheel_sim STATIC
  src/batch.cpp
  src/compare.cpp
  src/csv_table.cpp
  src/design.cpp
  src/identify.cpp
  src/identify_log.cpp
  src/in_process_board.cpp
  src/input_checks.cpp
  src/link_client.cpp
  src/link_record.cpp
  src/link_transport.cpp
  src/montecarlo.cpp
  src/output.cpp
  src/pil.cpp
  src/pil_run.cpp
  src/plant_integrator.cpp
  src/plant_model.cpp
  src/progress.cpp
  src/result_dir.cpp
  src/animate/animate.cpp
  src/rig/rig.cpp
  src/scenario.cpp
  src/simulator.cpp
  src/state_nvector.cpp
  src/summary.cpp
  src/sweep.cpp
  src/tick_endpoints.cpp)
add_library(ballwheel::sim ALIAS ballwheel_sim)
# The board's PIL classes are compiled without RTTI (target code): UBSan's
# vptr check would need their typeinfo here.
set_source_files_properties(src/in_process_board.cpp PROPERTIES COMPILE_OPTIONS -fno-sanitize=vptr)
# --loop qemu's default image: the one the stm32f4 preset builds in this
# source tree, else the one the test suite (tests/target) builds in this tree.
set_source_files_properties(src/pil_run.cpp PROPERTIES COMPILE_DEFINITIONS
  "BALLWHEEL_STM32F4_PRESET_IMAGE_DIR=\"${PROJECT_SOURCE_DIR}/build/stm32f4/firmware/target\";BALLWHEEL_TEST_TREE_IMAGE_DIR=\"${PROJECT_BINARY_DIR}/tests/target/stm32f4-image/firmware/target\"")
target_include_directories(ballwheel_sim PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(ballwheel_sim
  PUBLIC ballwheel::firmware ballwheel::link ballwheel::hal_host ballwheel::control
         ballwheel::control_design nlohmann_json::nlohmann_json
  PRIVATE ballwheel::pil tomlplusplus::tomlplusplus Threads::Threads Boost::headers
          SUNDIALS::arkode_shared SUNDIALS::nvecserial_shared)
ballwheel_warnings(ballwheel_sim)
# GCC 12 at -O3 reports a false -Wrestrict inside std::string's operator+ for
# "literal" + std::string (GCC bug 105329); the batch commands build their
# messages and CSV rows so.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  set_source_files_properties(src/batch.cpp src/input_checks.cpp src/montecarlo.cpp src/progress.cpp src/result_dir.cpp
                              src/scenario.cpp src/output.cpp
                              src/sweep.cpp src/main.cpp src/compare.cpp src/csv_table.cpp src/identify.cpp
                              src/identify_log.cpp src/link_client.cpp src/link_record.cpp src/link_transport.cpp
                              src/link_main.cpp src/animate/animate.cpp src/rig/rig.cpp src/rig/rig_command.cpp src/rig/rig_link_command.cpp
                              src/dashboard/bridge.cpp src/dashboard/http_guard.cpp src/dashboard/server.cpp
                              src/dashboard/dashboard_command.cpp
                              PROPERTIES COMPILE_OPTIONS -Wno-restrict)
endif()

# The rig runs the board's ControlLoop on pil::LinkPeripherals (no RTTI either).
set_property(SOURCE src/rig/rig.cpp APPEND PROPERTY COMPILE_OPTIONS -fno-sanitize=vptr)

add_executable(ballwheel-sim src/main.cpp src/rig/rig_command.cpp)
target_link_libraries(ballwheel-sim PRIVATE ballwheel::sim CLI11::CLI11)
ballwheel_warnings(ballwheel-sim)

# The dashboard's server (Boost.Beast: HTTP and WebSocket, header-only in
# libboost-dev) and link thread; its page is web/page, uPlot comes from npm
# (web/package.json, installed by cmake/setup-debian.sh into web/node_modules).
add_library(ballwheel_dashboard STATIC
  src/dashboard/bridge.cpp
  src/dashboard/http_guard.cpp
  src/dashboard/server.cpp)
target_include_directories(ballwheel_dashboard PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src/dashboard)
target_link_libraries(ballwheel_dashboard PUBLIC ballwheel::sim Boost::headers Threads::Threads)
ballwheel_warnings(ballwheel_dashboard)

add_executable(ballwheel-link src/link_main.cpp src/rig/rig_link_command.cpp src/dashboard/dashboard_command.cpp)
target_link_libraries(ballwheel-link PRIVATE ballwheel::sim ballwheel_dashboard CLI11::CLI11)
target_compile_definitions(ballwheel-link PRIVATE
  BALLWHEEL_DASHBOARD_WEB_DIR="${CMAKE_CURRENT_SOURCE_DIR}/web/page"
  BALLWHEEL_DASHBOARD_UPLOT_DIR="${CMAKE_CURRENT_SOURCE_DIR}/web/node_modules/uplot/dist")
ballwheel_warnings(ballwheel-link)

add_custom_target(paper-experiment
  COMMAND $<TARGET_FILE:ballwheel-sim> run ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/paper_experiment.toml
          --out ${CMAKE_BINARY_DIR}/paper-experiment
  COMMAND ${CMAKE_COMMAND} -E echo
          "paper-experiment: plots and CSV in ${CMAKE_BINARY_DIR}/paper-experiment (summary.json, trajectory.csv, *.png)"
  DEPENDS ballwheel-sim
  USES_TERMINAL
  VERBATIM
  COMMENT "The paper's experiment (Figs. 6-9) in simulation")

# The measured choice of integrator (docs/simulator.md): not part of ctest.
find_package(benchmark QUIET)
if(benchmark_FOUND AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/integrator_bench.cpp)
  add_executable(ballwheel_sim_integrator_bench bench/integrator_bench.cpp)
  target_link_libraries(ballwheel_sim_integrator_bench PRIVATE
    ballwheel::sim ballwheel::control SUNDIALS::arkode_shared SUNDIALS::cvode_shared
    SUNDIALS::nvecserial_shared SUNDIALS::sunlinsoldense_shared SUNDIALS::sunmatrixdense_shared
    SUNDIALS::sunnonlinsolfixedpoint_shared benchmark::benchmark)
  ballwheel_warnings(ballwheel_sim_integrator_bench)
endif()
