# Dependencies point one way (firmware/CMakeLists.txt): cmake -DSOURCE=<repo> -P dependencies.cmake
#  - the link's headers (the wire format) include only the standard library and each other:
#    the image and the host tools compile them unchanged;
#  - the loop (control_loop.*) knows nothing of the link or the application layer;
#  - nothing outside firmware/app includes the application layer, and control/ and
#    model/ include neither firmware/ nor the link.
set(failed FALSE)
function(check_includes files allowed what)
  foreach(f IN LISTS files)
    file(STRINGS "${f}" lines REGEX "^#include \"")
    foreach(l IN LISTS lines)
      string(REGEX REPLACE "^#include \"([^\"]+)\".*" "\\1" inc "${l}")
      if(NOT inc MATCHES "${allowed}")
        message(SEND_ERROR "${f}: includes ${inc} (${what})")
        set(failed TRUE PARENT_SCOPE)
      endif()
    endforeach()
  endforeach()
endfunction()

file(GLOB link_headers "${SOURCE}/firmware/include/ballwheel/link/*.hpp")
list(LENGTH link_headers n)
if(n LESS 5)
  message(FATAL_ERROR "the link's headers are not where this check looks (${SOURCE})")
endif()
check_includes("${link_headers}" "^ballwheel/link/" "the wire format is freestanding")
check_includes("${SOURCE}/firmware/include/ballwheel/firmware/control_loop.hpp;${SOURCE}/firmware/src/control_loop.cpp"
               "^ballwheel/(control|model|hal|firmware/control_loop)" "the loop knows nothing of the link")
file(GLOB firmware_files "${SOURCE}/firmware/include/ballwheel/firmware/*.hpp" "${SOURCE}/firmware/src/*.cpp")
check_includes("${firmware_files}" "^ballwheel/(control|model|hal|firmware|link/crc)" "firmware/ does not use the application layer")
file(GLOB_RECURSE lower "${SOURCE}/control/*.hpp" "${SOURCE}/control/*.cpp" "${SOURCE}/model/*.hpp" "${SOURCE}/model/*.cpp")
check_includes("${lower}" "^ballwheel/(control|model)/" "control/ and model/ know nothing above them")
if(failed)
  message(FATAL_ERROR "a dependency points the wrong way")
endif()
message(STATUS "dependencies point one way")
