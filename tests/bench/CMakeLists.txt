# Benchmarks (Google Benchmark) and instruction counts (callgrind): not part of
# ctest's pass/fail. docs/performance.md has the figures and the machine.
#
#   cmake --build --preset release --target bench
#   build/release/tests/bench/ballwheel-bench        law, tick, simulator, sweep, link decode
#   cmake --build --preset release --target callgrind
#                                                    instructions per tick, by library
add_executable(ballwheel-bench EXCLUDE_FROM_ALL law_bench.cpp link_bench.cpp sim_bench.cpp)
target_link_libraries(ballwheel-bench PRIVATE ballwheel::sim ballwheel::firmware benchmark::benchmark_main)
target_compile_definitions(ballwheel-bench PRIVATE
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
ballwheel_warnings(ballwheel-bench)
add_custom_target(bench DEPENDS ballwheel-bench)

# N ticks of one workload, for callgrind_per_tick.py.
add_executable(ballwheel-callgrind-driver EXCLUDE_FROM_ALL callgrind_driver.cpp)
target_link_libraries(ballwheel-callgrind-driver PRIVATE ballwheel::sim)
target_compile_definitions(ballwheel-callgrind-driver PRIVATE
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
ballwheel_warnings(ballwheel-callgrind-driver)

find_program(BALLWHEEL_VALGRIND valgrind)
if(BALLWHEEL_VALGRIND)
  add_custom_target(callgrind
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/callgrind_per_tick.py
            --driver $<TARGET_FILE:ballwheel-callgrind-driver>
    DEPENDS ballwheel-callgrind-driver
    USES_TERMINAL
    VERBATIM
    COMMENT "Instructions per tick under valgrind --tool=callgrind (tick, firmware, sampled)")
endif()
