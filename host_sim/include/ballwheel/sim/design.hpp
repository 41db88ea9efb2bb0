#pragma once
// `ballwheel-sim design`: the coefficients a..r of (19) for a parameter set, the
// gains K of (42) for four poles, and the closed-loop poles computed back from K
// (eigenvalues of the closed chain of integrators, Eigen), so that the printed
// poles are a check of K rather than a copy of the input.
//
// Host only.

#include <string>

#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/model/parameters.hpp"

namespace ballwheel::sim {

[[nodiscard]] std::string design_report(const model::PlantParameters<double>& P,
                                        const control::Gains<double>& K);

}  // namespace ballwheel::sim
