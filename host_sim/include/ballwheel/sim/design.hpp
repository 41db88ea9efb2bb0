#pragma once
// `ballwheel-sim design`: the coefficients a..r of (19) for a parameter set, the
// gains K of (42) for four poles, and the closed-loop poles computed back from K
// (eigenvalues of the closed chain of integrators, Eigen), so that the printed
// poles are a check of K rather than a copy of the input; and the linear
// laws' K_x (pole placement and LQR) with their closed-loop poles.
//
// Host only.

#include <string>

#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/model/parameters.hpp"

namespace ballwheel::sim {

[[nodiscard]] std::string design_report(const model::PlantParameters<double>& P,
                                        const control::Gains<double>& K);

struct Scenario;
/// The linear laws of the scenario (issue 13): K_x of pole_placement (the
/// Jacobian linearization of (37), (42) with K) and of lqr (controller.lqr.q,
/// .r), each with the eigenvalues of A - B K_x computed back (Eigen), and the
/// LQR's Riccati residual.
[[nodiscard]] std::string state_feedback_report(const Scenario& s);

}  // namespace ballwheel::sim
