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

/// A parameter of the plant (&model::PlantParameters<double>::wheel_inertia_kg_m2, ...).
using PlantMember = double model::PlantParameters<double>::*;

/// The largest |eigenvalue| of the scenario's loop, sampled and linearized at
/// the top (control/sampled_loop.hpp: its law's K_x on the controller's model,
/// its velocity filter, the 1 ms period), on the scenario's plant with one
/// parameter times (1 + fraction), as mismatch.*_fraction scales it: below 1, stable.
[[nodiscard]] double sampled_loop_spectral_radius(const Scenario& s, PlantMember p, double fraction);

/// Where that loop's stability ends on one side of 0 (direction -1 or +1):
/// the fraction at which the spectral radius reaches 1, to 1e-4, scanning
/// from 0 in 0.5 % steps to `limit` (the scenario's range, -0.99 or 10), or
/// NaN if it stays below 1 up to there.
[[nodiscard]] double linear_mismatch_bound(const Scenario& s, PlantMember p, int direction, double limit);

}  // namespace ballwheel::sim
