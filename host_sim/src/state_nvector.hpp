#pragma once
// A SUNDIALS N_Vector of the plant's states (the four of (18), and the rig's
// extra states when they are on: the armature current, the ball sensor's
// filter, the friction work), its operations compiled here (with the project's
// optimization) instead of in Debian's libsundials, which is built at -O0.
//
// Why: per 1 ms tick ERKStep does about 60 vector operations on these few
// numbers; in NVECTOR_SERIAL at -O0 they were over half of all instructions
// of a firmware-mode run (callgrind, docs/performance.md "Host"). The
// arithmetic of every operation is that of NVECTOR_SERIAL 6.4 in the same
// order (the fused N_VLinearCombination and N_VScaleAddMulti reproduce the
// generic fallbacks the serial vector uses with its fused operations off), so
// trajectories are bit-identical to those with N_VNew_Serial of the same length.
//
// The length n (4..kMaxStates) is fixed when the vector is made: each length
// has its own operations, compiled for that length (the four-state vector's
// are those of a vector of exactly four numbers). The storage is always
// kMaxStates doubles, so that state_data() has one type.
//
// Host only; private to host_sim (plant_integrator.cpp). Each vector belongs
// to one SUNContext; nothing is shared between vectors.

#include <sundials/sundials_context.h>
#include <sundials/sundials_nvector.h>

#include <array>
#include <cstddef>

namespace ballwheel::sim::detail {

/// The most states a plant has: (18), the current, the filter, two friction works.
inline constexpr std::size_t kMaxStates = 8;

/// The content of one vector: the states in the order of the plant's layout;
/// only the first n (the vector's length) are used.
struct StateContent {
  std::array<double, kMaxStates> data{};
};

/// A new vector of length n (4..kMaxStates, zeros) in the context; nullptr if n
/// is out of range or memory ran out. Free it with N_VDestroy.
[[nodiscard]] N_Vector new_state_nvector(SUNContext context, std::size_t n);

/// The values of a vector made by new_state_nvector (or one of its clones).
[[nodiscard]] inline std::array<double, kMaxStates>& state_data(N_Vector v) {
  return static_cast<StateContent*>(v->content)->data;
}

}  // namespace ballwheel::sim::detail
