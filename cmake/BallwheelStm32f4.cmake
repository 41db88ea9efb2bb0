# ballwheel_stm32f4_image(<name> SOURCES <src>... [DEFINITIONS <def>...] [LIBS <lib>...])
#
# Links <name>.elf for the STM32F405/407 with firmware/target/stm32f405_407.ld,
# writes <name>.map and <name>.bin, and after every link runs the size report
# (cmake/stm32f4_report.py): flash, RAM, and the worst-case stack from the
# compiler's -fstack-usage/-fcallgraph-info data, failing the build when the
# stack reserve is too small or when anything allocating is linked.
#
# The link itself fails if anything calls malloc, calloc, realloc or their
# reentrant forms: --wrap sends those calls to __wrap_<name>, which nothing
# defines ("undefined reference to `__wrap_malloc'").
include_guard(GLOBAL)

find_package(Python3 REQUIRED COMPONENTS Interpreter)
find_program(BALLWHEEL_CXXFILT ${BALLWHEEL_CROSS_PREFIX}c++filt REQUIRED)

set(BALLWHEEL_STM32F4_LINKER_SCRIPT ${PROJECT_SOURCE_DIR}/firmware/target/stm32f405_407.ld)
set(BALLWHEEL_STM32F4_REPORT ${PROJECT_SOURCE_DIR}/cmake/stm32f4_report.py)
set(BALLWHEEL_NO_HEAP_WRAPS malloc calloc realloc _malloc_r _calloc_r _realloc_r)

# What the images' Hello reports (docs/link.md): the commit the tree was at when
# CMake configured it (34 hex digits, "+dirty" with uncommitted changes: Hello has
# 40 characters; "unknown" outside git).
find_package(Git QUIET)
set(BALLWHEEL_GIT_HASH "unknown")
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --exclude=* --abbrev=34 --dirty=+dirty
                  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE _bw_git RESULT_VARIABLE _bw_git_rc
                  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(_bw_git_rc EQUAL 0 AND _bw_git MATCHES "^[0-9a-f]+(\\+dirty)?$")
    set(BALLWHEEL_GIT_HASH "${_bw_git}")
  endif()
endif()

function(ballwheel_stm32f4_image name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEFINITIONS;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  set_target_properties(${name} PROPERTIES SUFFIX ".elf")
  target_compile_definitions(${name} PRIVATE ${ARG_DEFINITIONS} BALLWHEEL_IMAGE_NAME="${name}"
    BALLWHEEL_GIT_HASH="${BALLWHEEL_GIT_HASH}" BALLWHEEL_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  ballwheel_target_code(${name})
  set(wraps "")
  foreach(fn IN LISTS BALLWHEEL_NO_HEAP_WRAPS)
    list(APPEND wraps "-Wl,--wrap=${fn}")
  endforeach()
  target_link_options(${name} PRIVATE
    -T${BALLWHEEL_STM32F4_LINKER_SCRIPT}
    -Wl,-Map=$<TARGET_FILE_DIR:${name}>/${name}.map,--cref
    -Wl,--print-memory-usage
    ${wraps})
  set_property(TARGET ${name} APPEND PROPERTY LINK_DEPENDS ${BALLWHEEL_STM32F4_LINKER_SCRIPT})

  add_custom_command(TARGET ${name} POST_BUILD
    COMMAND ${CMAKE_OBJCOPY} -O binary $<TARGET_FILE:${name}> $<TARGET_FILE_DIR:${name}>/${name}.bin
    COMMAND ${Python3_EXECUTABLE} ${BALLWHEEL_STM32F4_REPORT} size
            --elf $<TARGET_FILE:${name}>
            --objdump ${CMAKE_OBJDUMP} --cxxfilt ${BALLWHEEL_CXXFILT}
            --ci-root ${CMAKE_BINARY_DIR}
    COMMENT "Size report of ${name}"
    VERBATIM)
endfunction()
