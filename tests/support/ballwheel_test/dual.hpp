#pragma once
// Forward-mode automatic differentiation for the tests: a dual number
// v + d eps with eps^2 = 0. Nesting it (Dual<Dual<double>>, ...) gives higher
// derivatives, which is how the tests compute Lie derivatives and brackets of
// the model's own templates (model::drift, model::input_field, the law) without
// ever typing a derivative by hand.
//
// Only what the project's templates use is here: + - * /, sin, cos, sqrt, asin, floor,
// comparisons on the value, isfinite. Host-only (tests): doubles allowed.

#include <cmath>
#include <numbers>
#include <type_traits>

namespace ballwheel::test {

template <typename T>
struct Dual {
  T v{};  ///< value
  T d{};  ///< derivative along the seeded direction

  constexpr Dual() = default;
  constexpr Dual(T value, T derivative) : v(value), d(derivative) {}
  /// A constant: what the model's `T(0)` and `T(k.c)` mean at any nesting depth.
  template <typename S>
    requires std::is_arithmetic_v<S>
  constexpr Dual(S constant) : v(T(constant)), d(T(0)) {}  // NOLINT: implicit on purpose

  constexpr Dual& operator+=(const Dual& o) { v += o.v; d += o.d; return *this; }
  constexpr Dual& operator-=(const Dual& o) { v -= o.v; d -= o.d; return *this; }
  constexpr Dual& operator*=(const Dual& o) { *this = *this * o; return *this; }
  constexpr Dual& operator/=(const Dual& o) { *this = *this / o; return *this; }

  friend constexpr Dual operator-(const Dual& a) { return {-a.v, -a.d}; }
  friend constexpr Dual operator+(const Dual& a) { return a; }
  friend constexpr Dual operator+(const Dual& a, const Dual& b) { return {a.v + b.v, a.d + b.d}; }
  friend constexpr Dual operator-(const Dual& a, const Dual& b) { return {a.v - b.v, a.d - b.d}; }
  friend constexpr Dual operator*(const Dual& a, const Dual& b) {
    return {a.v * b.v, a.d * b.v + a.v * b.d};
  }
  friend constexpr Dual operator/(const Dual& a, const Dual& b) {
    const T q = a.v / b.v;
    return {q, (a.d - q * b.d) / b.v};
  }
  // Mixed with a plain number (the model's coefficients are double or float).
  template <typename S> requires std::is_arithmetic_v<S>
  friend constexpr Dual operator+(const Dual& a, S s) { return {a.v + s, a.d}; }
  template <typename S> requires std::is_arithmetic_v<S>
  friend constexpr Dual operator+(S s, const Dual& a) { return {s + a.v, a.d}; }
  template <typename S> requires std::is_arithmetic_v<S>
  friend constexpr Dual operator-(const Dual& a, S s) { return {a.v - s, a.d}; }
  template <typename S> requires std::is_arithmetic_v<S>
  friend constexpr Dual operator-(S s, const Dual& a) { return {s - a.v, -a.d}; }
  template <typename S> requires std::is_arithmetic_v<S>
  friend constexpr Dual operator*(const Dual& a, S s) { return {a.v * s, a.d * s}; }
  template <typename S> requires std::is_arithmetic_v<S>
  friend constexpr Dual operator*(S s, const Dual& a) { return {s * a.v, s * a.d}; }
  template <typename S> requires std::is_arithmetic_v<S>
  friend constexpr Dual operator/(const Dual& a, S s) { return {a.v / s, a.d / s}; }
  template <typename S> requires std::is_arithmetic_v<S>
  friend constexpr Dual operator/(S s, const Dual& a) { return Dual(s) / a; }

  // Comparisons look at the value only (branches in the code under test).
  friend constexpr bool operator<(const Dual& a, const Dual& b) { return a.v < b.v; }
  friend constexpr bool operator>(const Dual& a, const Dual& b) { return a.v > b.v; }
  friend constexpr bool operator<=(const Dual& a, const Dual& b) { return a.v <= b.v; }
  friend constexpr bool operator>=(const Dual& a, const Dual& b) { return a.v >= b.v; }
};

// Found by argument-dependent lookup from the model's `using std::sin; sin(x)`.
template <typename T>
Dual<T> sin(const Dual<T>& a) {
  using std::cos;
  using std::sin;
  return {sin(a.v), cos(a.v) * a.d};
}
template <typename T>
Dual<T> cos(const Dual<T>& a) {
  using std::cos;
  using std::sin;
  return {cos(a.v), -sin(a.v) * a.d};
}
template <typename T>
Dual<T> sqrt(const Dual<T>& a) {
  using std::sqrt;
  const T s = sqrt(a.v);
  return {s, a.d / (T(2) * s)};
}
template <typename T>
Dual<T> asin(const Dual<T>& a) {
  using std::asin;
  using std::sqrt;
  return {asin(a.v), a.d / sqrt(T(1) - a.v * a.v)};
}
/// floor is piecewise constant: its derivative is 0 (away from the integers).
template <typename T>
Dual<T> floor(const Dual<T>& a) {
  using std::floor;
  return {floor(a.v), T(0)};
}
template <typename T>
Dual<T> abs(const Dual<T>& a) {
  return a.v < T(0) ? -a : a;
}
template <typename T>
bool isfinite(const Dual<T>& a) {
  using std::isfinite;
  return isfinite(a.v) && isfinite(a.d);
}

}  // namespace ballwheel::test

// [math.constants] allows specializing the constants for a program-defined
// type: the law's guard uses pi_v<T>, and the tests evaluate the law on duals.
template <typename T>
inline constexpr ballwheel::test::Dual<T> std::numbers::pi_v<ballwheel::test::Dual<T>>{
    std::numbers::pi_v<T>, T(0)};

namespace ballwheel::test {

/// The innermost value of a (possibly nested) dual number.
template <typename T>
constexpr double value_of(const T& x) {
  if constexpr (std::is_arithmetic_v<T>) {
    return static_cast<double>(x);
  } else {
    return value_of(x.v);
  }
}

}  // namespace ballwheel::test
