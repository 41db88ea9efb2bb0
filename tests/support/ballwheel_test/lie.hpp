#pragma once
// Lie derivatives, Lie brackets and Jacobians by forward-mode AD (dual.hpp).
//
// A scalar function is any callable h(x) and a vector field any callable f(x)
// returning std::array<S, 4>, both generic in the scalar S of x (the model's
// templates are). Each operator returns a new generic callable, so they nest:
//   lie_derivative(f, lie_derivative(f, h))      is L_f^2 h
//   lie_bracket(f, lie_bracket(f, g))            is ad_f^2 g
// Conventions are the paper's:
//   L_f h(x)  = (dh/dx) f(x)
//   [f, g](x) = (dg/dx) f(x) - (df/dx) g(x),  ad_f g = [f, g].
// Every derivative is a directional derivative: seed x + eps w, read eps's
// coefficient. No finite differences, so the results are exact to rounding.

#include <array>
#include <cstddef>
#include <type_traits>

#include "ballwheel_test/dual.hpp"

namespace ballwheel::test {

template <typename S>
using Vec4 = std::array<S, 4>;

/// x + eps w as a vector of dual numbers.
template <typename S>
constexpr Vec4<Dual<S>> seed(const Vec4<S>& x, const Vec4<S>& w) {
  Vec4<Dual<S>> out{};
  for (std::size_t i = 0; i < 4; ++i) out[i] = Dual<S>(x[i], w[i]);
  return out;
}

/// (dh/dx)(x) w for a scalar function h.
template <typename H, typename S>
S directional_derivative(const H& h, const Vec4<S>& x, const Vec4<S>& w) {
  return h(seed(x, w)).d;
}

/// (dF/dx)(x) w for a vector field F.
template <typename F, typename S>
Vec4<S> directional_derivative_field(const F& field, const Vec4<S>& x, const Vec4<S>& w) {
  const auto y = field(seed(x, w));
  Vec4<S> out{};
  for (std::size_t i = 0; i < 4; ++i) out[i] = y[i].d;
  return out;
}

/// L_f h as a callable.
template <typename F, typename H>
auto lie_derivative(F f, H h) {
  return [f, h](const auto& x) {
    using S = typename std::decay_t<decltype(x)>::value_type;
    const Vec4<S> w = f(x);
    return directional_derivative(h, x, w);
  };
}

/// L_f^k h as a callable (k = 0 gives h).
template <int K, typename F, typename H>
auto lie_derivative_n(F f, H h) {
  if constexpr (K == 0) {
    return h;
  } else {
    return lie_derivative(f, lie_derivative_n<K - 1>(f, h));
  }
}

/// [X, Y] = (dY/dx) X - (dX/dx) Y as a callable.
template <typename X, typename Y>
auto lie_bracket(X fx, Y fy) {
  return [fx, fy](const auto& x) {
    using S = typename std::decay_t<decltype(x)>::value_type;
    const Vec4<S> xv = fx(x);
    const Vec4<S> yv = fy(x);
    const Vec4<S> dy_x = directional_derivative_field(fy, x, xv);
    const Vec4<S> dx_y = directional_derivative_field(fx, x, yv);
    Vec4<S> out{};
    for (std::size_t i = 0; i < 4; ++i) out[i] = dy_x[i] - dx_y[i];
    return out;
  };
}

/// ad_f^k g as a callable (k = 0 gives g).
template <int K, typename F, typename G>
auto ad_n(F f, G g) {
  if constexpr (K == 0) {
    return g;
  } else {
    return lie_bracket(f, ad_n<K - 1>(f, g));
  }
}

/// Column j of the Jacobian of a vector field at x: (dF/dx) e_j.
template <typename F>
Vec4<double> jacobian_column(const F& field, const Vec4<double>& x, std::size_t j) {
  Vec4<double> e{};
  e[j] = 1.0;
  return directional_derivative_field(field, x, e);
}

}  // namespace ballwheel::test
