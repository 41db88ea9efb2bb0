# tests/target/: the STM32F4 image, checked from the host build. These tests
# need the cross compiler and qemu-system-arm (cmake/setup-debian.sh installs
# both); where they are missing, one test fails and says so instead of the
# suite passing without them.
#
#   target.build                 the cross build in its own directory (fixture)
#   target.no_double             no double-precision helper in either image
#   target.no_double_check_bites the check rejects an image with a double
#   target.malloc_link_fails     an image calling malloc does not link
#   target.link.hello            the emulator image in QEMU over the link (docs/link.md): Hello's
#                                fields, the set hash, replayed and corrupted frames
#   target.link.params           params list (= docs/link.md's table), get, set (out of range:
#                                nack with the bound), arm refused on QEMU's sensors with its
#                                reason, granted once the window is opened through the link, save
#   target.link.telemetry        2000 telemetry frames: consecutive, none dropped, each field checked
#   target.link.commands         a burst of 50 commands: all acknowledged, in order
#   target.link_tool             the same image driven by ballwheel-link over QEMU's TCP serial (link_tool_e2e.py):
#                                hello, params list/set/get, arm refused with its reason, a 2000-tick record in
#                                sequence with nothing dropped, a burst of 50 commands acknowledged
#   target.pil.cli               ballwheel-sim run --loop qemu from the command line: the default image,
#                                --image checks, $TMPDIR's length, signals (pil_cli_test.cpp)
#   target.tick_cost             instructions per tick with telemetry on, under -icount: the default law,
#                                then each controller.law and sinusoid tracking set through the link
#   target.board_image_boots     the board image in QEMU: idle until commanded, commands work,
#                                the flash driver meets QEMU's missing flash interface
#   target.fault.<kind>          the fault-test image with one fault: motor-off stores before any
#                                stack use, no lockup, the record in the next boot's Hello
#   target.main_loop_stall       ... with main() stalled: main_loop_stalled at the 101st tick
#   target.adc_trigger_ignored   ... with the board's ADC trigger: every sample stale, sensor_timeout
#   target.supply_low_at_boot    ... with the PVD's output set from boot: Hello says so, every arm refused
#   target.interrupt_timing      a burst of 200 requests while the emulator image balances, tracking: all
#                                answered in order, no late tick; the interrupts' worst case (docs/performance.md)
#   target.flash_wait            the flash driver's wait against a simulated flash (host)
#   target.boot_clock            the images' decision about their clock at boot: Hello's fields, arming (host)
#   target.pil.*                 processor in the loop against SIL, over semihosting and USART1
find_package(Python3 REQUIRED COMPONENTS Interpreter)
find_program(BALLWHEEL_ARM_GXX arm-none-eabi-g++)
find_program(BALLWHEEL_ARM_OBJDUMP arm-none-eabi-objdump)
find_program(BALLWHEEL_QEMU_ARM qemu-system-arm)

if(NOT BALLWHEEL_ARM_GXX OR NOT BALLWHEEL_ARM_OBJDUMP OR NOT BALLWHEEL_QEMU_ARM)
  add_test(NAME target.tools_present
    COMMAND ${CMAKE_COMMAND} -E echo
      "arm-none-eabi-g++, arm-none-eabi-objdump or qemu-system-arm not found: run cmake/setup-debian.sh")
  set_tests_properties(target.tools_present PROPERTIES WILL_FAIL ON)
  return()
endif()

set(driver ${CMAKE_CURRENT_SOURCE_DIR}/target_test.py)
set(image_dir ${CMAKE_CURRENT_BINARY_DIR}/stm32f4-image)
set(elf_dir ${image_dir}/firmware/target)
set(common --source ${PROJECT_SOURCE_DIR} --image-dir ${image_dir} --cmake ${CMAKE_COMMAND}
           --report ${PROJECT_SOURCE_DIR}/cmake/stm32f4_report.py --objdump ${BALLWHEEL_ARM_OBJDUMP}
           --qemu ${BALLWHEEL_QEMU_ARM})

function(ballwheel_target_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "ARGS" ${ARGN})
  add_test(NAME target.${name} COMMAND ${Python3_EXECUTABLE} ${driver} ${ARG_ARGS} ${common})
  set_tests_properties(target.${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS target)
  if(NOT name STREQUAL "build")
    set_tests_properties(target.${name} PROPERTIES FIXTURES_REQUIRED stm32f4_image)
  endif()
endfunction()

# A clean cross build takes about a minute on 2 cores.
ballwheel_target_test(build TIMEOUT 900 ARGS build)
set_tests_properties(target.build PROPERTIES FIXTURES_SETUP stm32f4_image RUN_SERIAL ON)
ballwheel_target_test(no_double TIMEOUT 120 ARGS no-double)
ballwheel_target_test(no_double_check_bites TIMEOUT 300 ARGS double-canary)
ballwheel_target_test(malloc_link_fails TIMEOUT 300 ARGS malloc-canary)
# The canaries build into the fixture's tree: not at the same time.
set_tests_properties(target.no_double_check_bites target.malloc_link_fails PROPERTIES RESOURCE_LOCK stm32f4_image_dir)
# QEMU runs: a few seconds each; the time-outs bound a hung emulator.
foreach(check hello params telemetry commands)
  ballwheel_target_test(link.${check} TIMEOUT 120 ARGS link --check ${check}
    --elf ${elf_dir}/ballwheel_stm32f4_emulator.elf --shift 3 --timeout 60)
endforeach()
# End to end: the emulator image with ballwheel-link over QEMU's TCP serial
# (hello, params, arm refused, 2000 telemetry frames in sequence, a burst of 50).
add_test(NAME target.link_tool
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/link_tool_e2e.py --qemu ${BALLWHEEL_QEMU_ARM}
          --elf ${elf_dir}/ballwheel_stm32f4_emulator.elf --tool $<TARGET_FILE:ballwheel-link> --frames 2000 --timeout 100)
set_tests_properties(target.link_tool PROPERTIES TIMEOUT 150 LABELS target FIXTURES_REQUIRED stm32f4_image)
# Processor in the loop (docs/pil.md): the PIL image under QEMU against SIL,
# tick by tick; each case starts and kills its own QEMU.
add_executable(pil_qemu_test pil_qemu_test.cpp)
target_link_libraries(pil_qemu_test PRIVATE ballwheel::sim GTest::gtest GTest::gtest_main)
ballwheel_warnings(pil_qemu_test)
target_compile_definitions(pil_qemu_test PRIVATE BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios")
# Every case over both transports: target.pil.CASE over semihosting
# (ballwheel_stm32f4_pil_semihost.elf, --loop qemu's default; about 8 s in
# all) and target.pil.usart.CASE over USART1 (the flashable image's path;
# about 25 s). Every wait on the board has a time-out; requests are served at
# once when no tick is due, so none waits for QEMU's slow timer period.
foreach(case PaperExperimentDacCodeEqualsSilAtEveryTickOf2s Fig10NormalForceTripsAtTheSameTickAsSil
             InjectedEncoderJumpTripsAtTheSameTickAsSil ASilentHostGetsLinkTimeoutWithinTheStatedTicks
             ACorruptFrameGivesLinkCorruptAtTheNextTick ThreeRunsInARowAgainstOneRunningImageEachAgreeWithSil)
  add_test(NAME target.pil.${case} COMMAND pil_qemu_test --gtest_filter=PilQemu.${case})
  set_tests_properties(target.pil.${case} PROPERTIES TIMEOUT 120 LABELS target FIXTURES_REQUIRED stm32f4_image
    ENVIRONMENT "BALLWHEEL_PIL_TRANSPORT=semihost;BALLWHEEL_PIL_IMAGE=${elf_dir}/ballwheel_stm32f4_pil_semihost.elf;BALLWHEEL_QEMU=${BALLWHEEL_QEMU_ARM}")
  add_test(NAME target.pil.usart.${case} COMMAND pil_qemu_test --gtest_filter=PilQemu.${case})
  set_tests_properties(target.pil.usart.${case} PROPERTIES TIMEOUT 120 LABELS target FIXTURES_REQUIRED stm32f4_image
    ENVIRONMENT "BALLWHEEL_PIL_TRANSPORT=usart;BALLWHEEL_PIL_IMAGE=${elf_dir}/ballwheel_stm32f4_pil.elf;BALLWHEEL_QEMU=${BALLWHEEL_QEMU_ARM}")
endforeach()
# `ballwheel-sim run --loop qemu` from the command line (pil_cli_test.cpp): the
# default image found in the test tree, --image checked before QEMU starts,
# $TMPDIR's length, the files removed on SIGINT, SIGTERM, SIGHUP (about 10 s).
add_executable(pil_cli_test pil_cli_test.cpp)
target_link_libraries(pil_cli_test PRIVATE ballwheel::sim GTest::gtest GTest::gtest_main)
target_include_directories(pil_cli_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
ballwheel_warnings(pil_cli_test)
target_compile_definitions(pil_cli_test PRIVATE BALLWHEEL_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/host_sim/scenarios"
  BALLWHEEL_SIM_EXE="$<TARGET_FILE:ballwheel-sim>")
add_dependencies(pil_cli_test ballwheel-sim)
add_test(NAME target.pil.cli COMMAND pil_cli_test)
set_tests_properties(target.pil.cli PROPERTIES TIMEOUT 180 LABELS target FIXTURES_REQUIRED stm32f4_image
  ENVIRONMENT "BALLWHEEL_IMAGE_DIR=${elf_dir}")
# The semihosting transport's files: their own directory, removed after the run.
add_test(NAME target.pil.semihosting_files COMMAND pil_qemu_test
  --gtest_filter=PilQemu.SemihostingFilesLiveInADirectoryOfTheirOwnAndAreRemoved)
set_tests_properties(target.pil.semihosting_files PROPERTIES TIMEOUT 120 LABELS target FIXTURES_REQUIRED stm32f4_image
  ENVIRONMENT "BALLWHEEL_PIL_TRANSPORT=semihost;BALLWHEEL_PIL_IMAGE=${elf_dir}/ballwheel_stm32f4_pil_semihost.elf;BALLWHEEL_QEMU=${BALLWHEEL_QEMU_ARM}")
# The board's instructions per PIL tick under -icount, against stated limits
# (semihosting only: over USART a frame arrives a byte per main-loop pass and
# only the last pass is counted).
add_test(NAME target.pil.tick_cost COMMAND pil_qemu_test --gtest_filter=PilQemu.TickAndFrameCostInInstructionsUnderIcount)
set_tests_properties(target.pil.tick_cost PROPERTIES TIMEOUT 120 LABELS target FIXTURES_REQUIRED stm32f4_image
  ENVIRONMENT "BALLWHEEL_PIL_TRANSPORT=semihost;BALLWHEEL_PIL_IMAGE=${elf_dir}/ballwheel_stm32f4_pil_semihost.elf;BALLWHEEL_QEMU=${BALLWHEEL_QEMU_ARM}")
# One emulator session: the default law, then each law and tracking variant
# set through the link (about 10 s each), then the fault-test image.
ballwheel_target_test(tick_cost TIMEOUT 180 ARGS cost --elf ${elf_dir}/ballwheel_stm32f4_emulator.elf
  --fault-elf ${elf_dir}/ballwheel_stm32f4_fault_test.elf --shift 3 --timeout 100)
ballwheel_target_test(board_image_boots TIMEOUT 120 ARGS board --elf ${elf_dir}/ballwheel_stm32f4.elf --shift 3 --timeout 60)
# The fault-test image (firmware/target/fault_test.hpp): one QEMU run per
# fault, each booting twice (the fault, then the record).
foreach(kind stack_overflow null_pointer bad_address undefined_instruction divide_by_zero pvd)
  ballwheel_target_test(fault.${kind} TIMEOUT 120 ARGS fault --kind ${kind}
    --elf ${elf_dir}/ballwheel_stm32f4_fault_test.elf --work-dir ${CMAKE_CURRENT_BINARY_DIR} --shift 3 --timeout 60)
endforeach()
ballwheel_target_test(main_loop_stall TIMEOUT 120 ARGS stall --elf ${elf_dir}/ballwheel_stm32f4_fault_test.elf --shift 3 --timeout 60)
ballwheel_target_test(adc_trigger_ignored TIMEOUT 120 ARGS adc-trigger --elf ${elf_dir}/ballwheel_stm32f4_fault_test.elf --shift 3 --timeout 60)
ballwheel_target_test(supply_low_at_boot TIMEOUT 120 ARGS supply --elf ${elf_dir}/ballwheel_stm32f4_fault_test.elf --shift 3 --timeout 60)
# A burst of 200 requests while the emulator image balances, tracking; then the
# interrupts' worst case from its own maxima against docs/performance.md's table.
ballwheel_target_test(interrupt_timing TIMEOUT 180 ARGS timing --elf ${elf_dir}/ballwheel_stm32f4_emulator.elf --shift 3 --timeout 120)

# The flash driver's wait on a simulated flash interface (QEMU has none).
add_executable(flash_wait_test flash_wait_test.cpp)
target_include_directories(flash_wait_test PRIVATE ${PROJECT_SOURCE_DIR}/hal)
target_link_libraries(flash_wait_test PRIVATE GTest::gtest GTest::gtest_main)
ballwheel_warnings(flash_wait_test)
add_test(NAME target.flash_wait COMMAND flash_wait_test)
set_tests_properties(target.flash_wait PROPERTIES TIMEOUT 60 LABELS target)

# The images' decision about their clock at boot (firmware/target/board_state.hpp), on the host.
add_executable(boot_clock_test boot_clock_test.cpp)
target_include_directories(boot_clock_test PRIVATE ${PROJECT_SOURCE_DIR}/hal ${PROJECT_SOURCE_DIR}/firmware/target)
target_link_libraries(boot_clock_test PRIVATE ballwheel::app GTest::gtest GTest::gtest_main)
ballwheel_warnings(boot_clock_test)
add_test(NAME target.boot_clock COMMAND boot_clock_test)
set_tests_properties(target.boot_clock PROPERTIES TIMEOUT 60 LABELS target)
