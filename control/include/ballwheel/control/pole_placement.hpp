#pragma once
// Pole placement for the chain of integrators (38)-(41):
//   xi' = A_c xi + B_c v,  v = -K xi,
// whose closed-loop characteristic polynomial is
//   s^4 + K4 s^3 + K3 s^2 + K2 s + K1 = prod_i (s - p_i).
// The paper's poles {-1 +- 14j, -2 +- 2.5j} give K = [2019.25 808.5 215.25 6].
//
// No Eigen, no heap, no exceptions: errors come back as a code with a message,
// so the board can run it at start-up as well as the host.

#include <array>
#include <cmath>
#include <complex>
#include <cstddef>
#include <limits>

#include "ballwheel/control/linearizing_law.hpp"

namespace ballwheel::control {

template <typename T>
using Poles = std::array<std::complex<T>, 4>;

enum class PoleError {
  kNone,
  kNotInOpenLeftHalfPlane,  ///< some Re(p) >= 0: the loop would not be asymptotically stable
  kNotConjugateClosed,      ///< a complex pole without its conjugate: K would be complex
  kNonFinite,               ///< a pole is NaN or infinite
};

[[nodiscard]] constexpr const char* to_string(PoleError e) {
  switch (e) {
    case PoleError::kNone: return "ok";
    case PoleError::kNotInOpenLeftHalfPlane:
      return "every pole must have a negative real part (open left half plane)";
    case PoleError::kNotConjugateClosed:
      return "complex poles must come in conjugate pairs";
    case PoleError::kNonFinite: return "poles must be finite numbers";
  }
  return "unknown error";
}

template <typename T>
struct GainDesign {
  Gains<T> gains{};
  PoleError error{PoleError::kNone};
  [[nodiscard]] constexpr bool ok() const { return error == PoleError::kNone; }
};

/// Checks that a pole set is admissible: finite, Re < 0, closed under conjugation.
/// Conjugates are matched with a relative tolerance tol (default 1e-9 for
/// double input, ~1e-5 for float).
template <typename T>
[[nodiscard]] PoleError validate_poles(const Poles<T>& poles,
                                       T tol = std::sqrt(std::numeric_limits<T>::epsilon())) {
  for (const auto& p : poles) {
    if (!std::isfinite(p.real()) || !std::isfinite(p.imag())) return PoleError::kNonFinite;
  }
  for (const auto& p : poles) {
    if (!(p.real() < T(0))) return PoleError::kNotInOpenLeftHalfPlane;
  }
  // Greedy matching: every pole needs a distinct partner equal to its conjugate
  // (a real pole is its own partner).
  std::array<bool, 4> used{};
  for (std::size_t i = 0; i < poles.size(); ++i) {
    if (used[i]) continue;
    const T scale = std::abs(poles[i]);
    if (std::abs(poles[i].imag()) <= tol * scale) {
      used[i] = true;
      continue;
    }
    bool matched = false;
    for (std::size_t j = i + 1; j < poles.size() && !matched; ++j) {
      if (!used[j] && std::abs(poles[j] - std::conj(poles[i])) <= tol * scale) {
        used[i] = used[j] = true;
        matched = true;
      }
    }
    if (!matched) return PoleError::kNotConjugateClosed;
  }
  return PoleError::kNone;
}

/// K for the chain of integrators from four closed-loop poles.
template <typename T>
[[nodiscard]] GainDesign<T> place_chain_of_integrators(const Poles<T>& poles) {
  GainDesign<T> d{};
  d.error = validate_poles(poles);
  if (!d.ok()) return d;
  // Expand prod (s - p_i) one factor at a time; c[k] is the coefficient of s^k
  // (starting from the polynomial 1, ending with the monic quartic, c[4] = 1).
  std::array<std::complex<T>, 5> c{std::complex<T>(1), {}, {}, {}, {}};
  for (std::size_t i = 0; i < poles.size(); ++i) {
    for (std::size_t k = i + 1; k > 0; --k) c[k] = c[k - 1] - poles[i] * c[k];
    c[0] = -poles[i] * c[0];
  }
  // The imaginary parts vanish for a
  // conjugate-closed set (up to rounding) and are dropped.
  for (std::size_t k = 0; k < 4; ++k) d.gains[k] = c[k].real();
  return d;
}

}  // namespace ballwheel::control
