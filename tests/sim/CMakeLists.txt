# tests/sim: the simulator through the real loop (firmware/) and the real
# integrator (host_sim/), against the paper's numbers, an independent SciPy
# reference (reference/sampled_loop_reference.py), and physical invariants.
ballwheel_add_test(sim_host_peripherals_test
  SOURCES host_peripherals_test.cpp
  LIBS ballwheel::hal_host)

ballwheel_add_test(sim_scenario_test
  SOURCES scenario_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(sim_scenario_test PRIVATE
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(sim_scenario_test PRIVATE -Wno-restrict)  # GCC bug 105329, as below
endif()

ballwheel_add_test(sim_closed_loop_test
  SOURCES paper_experiment_test.cpp separation_test.cpp saturation_test.cpp accuracy_test.cpp
          coasting_test.cpp determinism_test.cpp wheel_origin_test.cpp rig_effects_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(sim_closed_loop_test PRIVATE
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")

# The selectable laws and tracking (issue 13) in every mode.
ballwheel_add_test(sim_laws_test
  SOURCES laws_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(sim_laws_test PRIVATE
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")

# The fault matrix and the model-mismatch table (docs/safety.md); also run by
# the asan preset, which is how "nothing read out of bounds" is checked.
ballwheel_add_test(sim_fault_matrix_test
  SOURCES fault_matrix_test.cpp mismatch_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(sim_fault_matrix_test PRIVATE
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")

ballwheel_add_test(sim_cli_test
  SOURCES cli_test.cpp robust_input_test.cpp keys_doc_test.cpp output_contract_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(sim_cli_test PRIVATE
  BALLWHEEL_SIM_EXE="$<TARGET_FILE:ballwheel-sim>"
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios"
  BALLWHEEL_SIMULATOR_DOC="${PROJECT_SOURCE_DIR}/docs/simulator.md")
add_dependencies(sim_cli_test ballwheel-sim)
# GCC 12 at -O3 reports a false -Wrestrict inside std::string's operator+ for
# "literal" + std::string (GCC bug 105329); this test builds many command lines so.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(sim_cli_test PRIVATE -Wno-restrict)
endif()

# The batch runs (sweep, merge, Monte Carlo): small grids and few runs, so that
# the whole executable stays within a few seconds.
ballwheel_add_test(sim_batch_test
  SOURCES sweep_test.cpp montecarlo_test.cpp batch_resources_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(sim_batch_test PRIVATE
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(sim_batch_test PRIVATE -Wno-restrict)  # GCC bug 105329, as above
endif()

# The model-mismatch bisection behind docs/safety.md's table (a tool, not a test).
add_executable(ballwheel_mismatch_tolerance tools/mismatch_tolerance.cpp)
target_link_libraries(ballwheel_mismatch_tolerance PRIVATE ballwheel::sim)
target_compile_definitions(ballwheel_mismatch_tolerance PRIVATE
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
ballwheel_warnings(ballwheel_mismatch_tolerance)

# identify and compare (the library): coverage of the reported intervals over many
# noise draws, logs of the simulator, the bad-input cases.
ballwheel_add_test(sim_identify_test
  SOURCES identify_test.cpp compare_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(sim_identify_test PRIVATE
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(sim_identify_test PRIVATE -Wno-restrict)  # GCC bug 105329, as above
endif()

ballwheel_add_test(sim_identify_cli_test
  SOURCES identify_cli_test.cpp
  LIBS ballwheel::sim)  # for nlohmann_json only
target_compile_definitions(sim_identify_cli_test PRIVATE
  BALLWHEEL_SIM_EXE="$<TARGET_FILE:ballwheel-sim>"
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
add_dependencies(sim_identify_cli_test ballwheel-sim)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(sim_identify_cli_test PRIVATE -Wno-restrict)  # GCC bug 105329, as above
endif()

ballwheel_add_test(sim_batch_cli_test
  SOURCES batch_cli_test.cpp untrusted_shard_test.cpp
  LIBS ballwheel::sim)  # for nlohmann_json only
target_compile_definitions(sim_batch_cli_test PRIVATE
  BALLWHEEL_SIM_EXE="$<TARGET_FILE:ballwheel-sim>"
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
add_dependencies(sim_batch_cli_test ballwheel-sim)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(sim_batch_cli_test PRIVATE -Wno-restrict)  # GCC bug 105329, as above
endif()
# The same false -Wrestrict of GCC 12 at -O3 (bug 105329) as sim_cli_test, in
# the string building of mismatch_criterion.hpp.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(ballwheel_mismatch_tolerance PRIVATE -Wno-restrict)
  target_compile_options(sim_fault_matrix_test PRIVATE -Wno-restrict)
endif()

# The fuzz test (issue 9): mutated scenarios and shard files through the
# library and the executable, the contract asserted for each. Seconds, also
# under the asan preset (ASan + UBSan with its float checks).
ballwheel_add_test(sim_fuzz_test
  SOURCES fuzz_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(sim_fuzz_test PRIVATE
  BALLWHEEL_SIM_EXE="$<TARGET_FILE:ballwheel-sim>"
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
add_dependencies(sim_fuzz_test ballwheel-sim)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(sim_fuzz_test PRIVATE -Wno-restrict)  # GCC bug 105329, as above
endif()

# Processor in the loop on the host: the board's PIL server over an in-process
# byte link against the local loop, tick by tick (docs/pil.md).
ballwheel_add_test(sim_pil_test
  SOURCES pil_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(sim_pil_test PRIVATE
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")

# docs/controllers.md's comparison of the laws (not a test: about an hour on 2 cores):
#   cmake --build --preset release --target controllers-comparison
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_custom_target(controllers-comparison
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tools/compare_laws.py
            --sim $<TARGET_FILE:ballwheel-sim> --mismatch $<TARGET_FILE:ballwheel_mismatch_tolerance>
            --scenarios ${PROJECT_SOURCE_DIR}/host_sim/scenarios --out ${CMAKE_BINARY_DIR}/controllers
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tools/compare_laws.py
            --sim $<TARGET_FILE:ballwheel-sim> --mismatch $<TARGET_FILE:ballwheel_mismatch_tolerance>
            --scenarios ${PROJECT_SOURCE_DIR}/host_sim/scenarios --out ${CMAKE_BINARY_DIR}/controllers-2.75A
            --current-limit 2.75
    DEPENDS ballwheel-sim ballwheel_mismatch_tolerance
    USES_TERMINAL
    VERBATIM
    COMMENT "The laws compared (docs/controllers.md): report.md, roa.png, from_rest.png in ${CMAKE_BINARY_DIR}/controllers and, with the paper's 2.75 A current limit, controllers-2.75A")
endif()
