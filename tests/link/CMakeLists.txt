# tests/link/: ballwheel-link (host_sim/) against the virtual rig
# (ballwheel-sim rig: the real Application + ControlLoop + ParameterStore on
# the simulator's plant and sensors, in real time behind a loopback TCP socket)
# and against a board that misbehaves.
#   link_tool_test      ballwheel-link run as a user runs it (about 20 s in all:
#                       the rig runs in real time; each record is 1-1.5 s)
#   rig_test            the rig's own actions (a board refuses them), and the rig
#                       against ballwheel-sim run on the same scenario (about 15 s)
#   hostile_board       a fake board that speaks the protocol and misbehaves on
#                       request (values outside the table, bad texts, non-finite
#                       samples, answers that break the protocol)
#   hostile_board_test  ballwheel-link against it (about 10 s)
ballwheel_add_test(link_tool_test
  SOURCES link_tool_test.cpp
  LIBS ballwheel::sim)
target_compile_definitions(link_tool_test PRIVATE
  BALLWHEEL_LINK_EXE="$<TARGET_FILE:ballwheel-link>"
  BALLWHEEL_SIM_EXE="$<TARGET_FILE:ballwheel-sim>")
add_dependencies(link_tool_test ballwheel-link ballwheel-sim)

ballwheel_add_test(rig_test
  SOURCES rig_test.cpp
  LIBS ballwheel::sim ballwheel::app ballwheel::hal_host)
target_compile_definitions(rig_test PRIVATE
  BALLWHEEL_LINK_EXE="$<TARGET_FILE:ballwheel-link>"
  BALLWHEEL_SIM_EXE="$<TARGET_FILE:ballwheel-sim>"
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
add_dependencies(rig_test ballwheel-link ballwheel-sim)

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
