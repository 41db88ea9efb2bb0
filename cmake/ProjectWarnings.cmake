# Warnings are errors in the project's own code (third-party headers come in
# as SYSTEM includes through their imported targets and are not judged).
#
# ballwheel_warnings(<target>)      every compiled target of the project
# ballwheel_target_code(<target>)   code that also runs on the Cortex-M4F:
#                                   single precision only (-Wdouble-promotion),
#                                   no exceptions, no RTTI, and no contraction
#                                   of a*b+c into a fused multiply-add
#                                   (-ffp-contract=off): the M4F's VFMA rounds
#                                   once where x86-64 without FMA rounds twice,
#                                   so the image and the simulator computed
#                                   different floats (docs/pil.md)
function(ballwheel_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow
    -Wnon-virtual-dtor -Woverloaded-virtual -Wcast-align -Werror)
endfunction()

function(ballwheel_target_code target)
  ballwheel_warnings(${target})
  target_compile_options(${target} PRIVATE -Wdouble-promotion -ffp-contract=off
    $<$<COMPILE_LANGUAGE:CXX>:-fno-exceptions -fno-rtti>)
endfunction()
