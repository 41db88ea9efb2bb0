# tests/peer: ballwheel-sim against an independent SciPy model of the same work
# (the paper's experiment, the law sampled at 1 kHz on the exact state, held).
#
#   cmake --build --preset release --target peer-comparison    the 10 s experiment, timed
#   ctest -R peer.                                             2 s, agreement only
#
# SciPy comes from Debian (python3-scipy) for /usr/bin/python3; the `python3` on
# a developer's PATH may be another one without it. Without SciPy the test is
# skipped (exit code 77).
set(BALLWHEEL_PEER_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with SciPy for the peer comparison")

add_test(NAME peer.scipy_sampled_loop_agrees
  COMMAND ${BALLWHEEL_PEER_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/compare_with_scipy.py
          --sim $<TARGET_FILE:ballwheel-sim> --duration 2 --tap-time 1.2 --check
          --work-dir ${CMAKE_CURRENT_BINARY_DIR}/short)
# The tap moves to 1.2 s so that the 2 s horizon exercises it (the paper's is at 7.6 s).
set_tests_properties(peer.scipy_sampled_loop_agrees PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)

add_custom_target(peer-comparison
  COMMAND ${BALLWHEEL_PEER_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/compare_with_scipy.py
          --sim $<TARGET_FILE:ballwheel-sim> --check --work-dir ${CMAKE_BINARY_DIR}/peer-comparison
  DEPENDS ballwheel-sim
  USES_TERMINAL
  VERBATIM
  COMMENT "The paper's experiment in ballwheel-sim (sampled mode) and in SciPy, timed and compared point by point")
