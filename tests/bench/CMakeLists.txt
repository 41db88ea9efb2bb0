# `cmake --build --preset release --target bench` builds the benchmarks;
# run them with build/release/tests/bench/ballwheel-bench. docs/performance.md has the figures.
add_executable(ballwheel-bench EXCLUDE_FROM_ALL law_bench.cpp)
target_link_libraries(ballwheel-bench PRIVATE ballwheel::firmware benchmark::benchmark_main)
ballwheel_warnings(ballwheel-bench)
add_custom_target(bench DEPENDS ballwheel-bench)
