# tests/mutation/: the mutation check of the suite (docs/mutation.md). Each
# mutant of mutants.toml is a small plausible bug in a safety rule or a data
# guard; mutate.py applies each in a scratch copy of the tree under
# ${CMAKE_BINARY_DIR}/mutation, rebuilds what its tests run and runs them.
#
#   cmake --build --preset release --target mutation    the whole list (not in CI: about an hour)
#   ctest -R mutation.                                   the list against the tree: parses, every
#                                                        pattern occurs once, every subset selects a test
find_package(Python3 REQUIRED COMPONENTS Interpreter)
set(mutation_common --list ${CMAKE_CURRENT_SOURCE_DIR}/mutants.toml --source ${PROJECT_SOURCE_DIR}
                    --cmake ${CMAKE_COMMAND} --ctest ${CMAKE_CTEST_COMMAND})

add_test(NAME mutation.mutants_apply
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/mutate.py check ${mutation_common}
          --build-dir ${CMAKE_BINARY_DIR})
set_tests_properties(mutation.mutants_apply PROPERTIES TIMEOUT 120)

add_custom_target(mutation
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/mutate.py run ${mutation_common}
          --build-dir ${CMAKE_BINARY_DIR} --cxx ${CMAKE_CXX_COMPILER} --cc ${CMAKE_C_COMPILER}
          --report ${PROJECT_SOURCE_DIR}/docs/mutation.md
  USES_TERMINAL
  VERBATIM
  COMMENT "Mutation check of the suite: each mutant of tests/mutation/mutants.toml in a scratch tree (docs/mutation.md)")
