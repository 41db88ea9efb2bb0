ballwheel_add_test(firmware_loop_test
  SOURCES control_loop_test.cpp
  LIBS ballwheel::firmware)

# Each law through the loop, the law changed only while not balancing, the
# supervisor for each law, the reference's clock (issue 13).
ballwheel_add_test(firmware_law_selection_test
  SOURCES law_selection_test.cpp
  LIBS ballwheel::firmware)

ballwheel_add_test(firmware_link_test
  SOURCES link_test.cpp
  LIBS ballwheel::link)

ballwheel_add_test(firmware_parameters_test
  SOURCES parameters_test.cpp
  LIBS ballwheel::firmware)

ballwheel_add_test(firmware_parameter_store_test
  SOURCES parameter_store_test.cpp
  LIBS ballwheel::firmware ballwheel::hal_host)

# law_over_link_test.cpp: the law and the reference over the link (issue 13).
ballwheel_add_test(firmware_application_test
  SOURCES application_test.cpp law_over_link_test.cpp
  LIBS ballwheel::app ballwheel::hal_host)

ballwheel_add_test(firmware_reconfigure_test
  SOURCES reconfigure_test.cpp
  LIBS ballwheel::firmware)

# The dependency arrows of firmware/CMakeLists.txt, checked on the sources.
add_test(NAME firmware.dependencies_point_one_way
  COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/dependencies.cmake)

# The link's fuzz test (fixed seed): also run by the asan preset.
ballwheel_add_test(firmware_link_fuzz_test
  SOURCES link_fuzz_test.cpp
  LIBS ballwheel::app ballwheel::hal_host)

# A libFuzzer target for the link (opt-in; clang with its libFuzzer runtime,
# Debian's clang-14 and libclang-rt-14-dev; docs/link.md has the commands).
option(BALLWHEEL_LIBFUZZER "Build the link's libFuzzer target ballwheel_link_fuzzer (clang only)" OFF)
if(BALLWHEEL_LIBFUZZER)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "BALLWHEEL_LIBFUZZER needs clang: -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
  endif()
  add_executable(ballwheel_link_fuzzer link_fuzzer.cpp)
  target_link_libraries(ballwheel_link_fuzzer PRIVATE ballwheel::app ballwheel::hal_host)
  target_include_directories(ballwheel_link_fuzzer PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
  target_compile_options(ballwheel_link_fuzzer PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(ballwheel_link_fuzzer PRIVATE -fsanitize=fuzzer,address,undefined)
  ballwheel_warnings(ballwheel_link_fuzzer)
endif()

# docs/link.md's generated tables against the code; Telemetry's bytes against
# docs/link.md's description and the Python decoder of tests/target.
ballwheel_add_test(firmware_link_docs_test
  SOURCES link_docs_test.cpp
  LIBS ballwheel::firmware ballwheel::link)
target_compile_definitions(firmware_link_docs_test PRIVATE BALLWHEEL_LINK_DOC="${PROJECT_SOURCE_DIR}/docs/link.md"
  BALLWHEEL_LINK_CODEC="${PROJECT_SOURCE_DIR}/tests/target/link_codec.py")
