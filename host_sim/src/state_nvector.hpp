#pragma once
// A SUNDIALS N_Vector of exactly the four plant states (18), its operations
// compiled here (with the project's optimization) instead of in Debian's
// libsundials, which is built at -O0.
//
// Why: per 1 ms tick ERKStep does about 60 vector operations on these four
// numbers; in NVECTOR_SERIAL at -O0 they were over half of all instructions
// of a firmware-mode run (callgrind, docs/performance.md "Host"). The
// arithmetic of every operation is that of NVECTOR_SERIAL 6.4 in the same
// order (the fused N_VLinearCombination and N_VScaleAddMulti reproduce the
// generic fallbacks the serial vector uses with its fused operations off), so
// trajectories are bit-identical to those with N_VNew_Serial.
//
// Host only; private to host_sim (plant_integrator.cpp). Each vector belongs
// to one SUNContext; nothing is shared between vectors.

#include <sundials/sundials_context.h>
#include <sundials/sundials_nvector.h>

#include <array>

namespace ballwheel::sim::detail {

/// The content of one vector: four doubles, in the order of (18).
struct StateContent {
  std::array<double, 4> data{};
};

/// A new vector (zeros) in the context; nullptr if memory ran out. Free it with N_VDestroy.
[[nodiscard]] N_Vector new_state_nvector(SUNContext context);

/// The four values of a vector made by new_state_nvector (or one of its clones).
[[nodiscard]] inline std::array<double, 4>& state_data(N_Vector v) {
  return static_cast<StateContent*>(v->content)->data;
}

}  // namespace ballwheel::sim::detail
