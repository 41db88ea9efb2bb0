# tests/dashboard/: ballwheel-link dashboard.
#   http_guard_test        the token, Host and Origin checks (every branch)
#   animate_test           ballwheel-sim animate: frames, a moving ball, no overwrite
#   dashboard.browser      the page in Debian's chromium (headless, playwright-core) against
#                          the virtual rig (browser_test.mjs rig; about 40 s); its screenshot and
#                          figures (docs/dashboard.md) land in ${CMAKE_CURRENT_BINARY_DIR}/artifacts
#   dashboard.browser_qemu the same page against the emulator image under QEMU (-icount; label target)
# The browser tests are left out of the ASan pass (the asan test preset excludes
# the label browser): they
# drive the release tools through a browser in real time, the code they run
# is the same C++ that the gtest suites cover under ASan, and a sanitized
# rig at 1 kHz on a loaded 2-core machine would only measure ASan's slowness.
ballwheel_add_test(http_guard_test
  SOURCES http_guard_test.cpp
  LIBS ballwheel_dashboard)

# ballwheel-sim animate (ffmpeg): a 1 s run into a 10 fps video.
find_program(BALLWHEEL_FFMPEG ffmpeg)
find_program(BALLWHEEL_FFPROBE ffprobe)
ballwheel_add_test(animate_test SOURCES animate_test.cpp)
target_compile_definitions(animate_test PRIVATE
  BALLWHEEL_FFMPEG="${BALLWHEEL_FFMPEG}" BALLWHEEL_FFPROBE="${BALLWHEEL_FFPROBE}"
  BALLWHEEL_SIM_EXE="$<TARGET_FILE:ballwheel-sim>"
  BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
add_dependencies(animate_test ballwheel-sim)

set(web ${PROJECT_SOURCE_DIR}/host_sim/web)
find_program(BALLWHEEL_NODE node)
find_program(BALLWHEEL_CHROMIUM chromium)
if(NOT BALLWHEEL_NODE OR NOT BALLWHEEL_CHROMIUM OR NOT EXISTS ${web}/node_modules/playwright-core)
  add_test(NAME dashboard.browser_tools_present
    COMMAND ${CMAKE_COMMAND} -E echo "node, chromium or host_sim/web/node_modules missing: run cmake/setup-debian.sh")
  set_tests_properties(dashboard.browser_tools_present PROPERTIES WILL_FAIL ON LABELS browser)
  return()
endif()
add_test(NAME dashboard.browser
  COMMAND ${BALLWHEEL_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.mjs rig
          --sim $<TARGET_FILE:ballwheel-sim> --link $<TARGET_FILE:ballwheel-link>
          --scenario ${PROJECT_SOURCE_DIR}/host_sim/scenarios/paper_experiment.toml
          --web ${web} --out ${CMAKE_CURRENT_BINARY_DIR}/artifacts --chromium ${BALLWHEEL_CHROMIUM})
set_tests_properties(dashboard.browser PROPERTIES TIMEOUT 300 LABELS browser)

find_program(BALLWHEEL_QEMU_ARM qemu-system-arm)
if(BALLWHEEL_QEMU_ARM)
  add_test(NAME dashboard.browser_qemu
    COMMAND ${BALLWHEEL_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.mjs qemu
            --link $<TARGET_FILE:ballwheel-link> --qemu ${BALLWHEEL_QEMU_ARM}
            --elf ${CMAKE_BINARY_DIR}/tests/target/stm32f4-image/firmware/target/ballwheel_stm32f4_emulator.elf
            --web ${web} --out ${CMAKE_CURRENT_BINARY_DIR}/artifacts --chromium ${BALLWHEEL_CHROMIUM})
  set_tests_properties(dashboard.browser_qemu PROPERTIES TIMEOUT 300 LABELS "browser;target" FIXTURES_REQUIRED stm32f4_image)
endif()
