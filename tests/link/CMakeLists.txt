# tests/link/: ballwheel-link (host_sim/) against a board on the host.
#   link_test_board  the real Application + ControlLoop + ParameterStore on
#                    hal/host's SimulatedPeripherals and the paper's plant,
#                    in real time behind a loopback TCP socket
#   link_tool_test   ballwheel-link run as a user runs it, against it
#   hostile_board    a fake board that speaks the protocol and misbehaves on
#                    request (values outside the table, bad texts, non-finite
#                    samples, answers that break the protocol)
#   hostile_board_test  ballwheel-link against it (about 10 s)
# About 20 s in all (the boards run in real time; each record is 1-1.5 s).
add_executable(link_test_board link_test_board.cpp)
target_link_libraries(link_test_board PRIVATE ballwheel::app ballwheel::hal_host ballwheel::model)
target_include_directories(link_test_board PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
ballwheel_warnings(link_test_board)

ballwheel_add_test(link_tool_test
  SOURCES link_tool_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(link_tool_test PRIVATE
  BALLWHEEL_LINK_EXE="$<TARGET_FILE:ballwheel-link>"
  BALLWHEEL_SIM_EXE="$<TARGET_FILE:ballwheel-sim>"
  BALLWHEEL_TEST_BOARD_EXE="$<TARGET_FILE:link_test_board>")
add_dependencies(link_tool_test ballwheel-link ballwheel-sim link_test_board)

add_executable(hostile_board hostile_board.cpp)
target_link_libraries(hostile_board PRIVATE ballwheel::firmware ballwheel::link)
ballwheel_warnings(hostile_board)

ballwheel_add_test(hostile_board_test
  SOURCES hostile_board_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(hostile_board_test PRIVATE
  BALLWHEEL_LINK_EXE="$<TARGET_FILE:ballwheel-link>"
  BALLWHEEL_SIM_EXE="$<TARGET_FILE:ballwheel-sim>"
  BALLWHEEL_HOSTILE_BOARD_EXE="$<TARGET_FILE:hostile_board>")
add_dependencies(hostile_board_test ballwheel-link ballwheel-sim hostile_board)
