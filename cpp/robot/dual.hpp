// Forward-mode dual numbers with N tangent lanes.
//
// A Dual<N> x = v + sum_l d_l eps_l with eps_l eps_m = 0 carries a value and
// N directional derivatives. Evaluating a function f written for a generic
// scalar type on x_i = q_i + sum_l [l == dir_i] eps_l gives f(q) in .v and the
// exact derivatives df/dq_{dir} in .d (to rounding; no truncation error), so
// the kinematics and dynamics templates of arm.hpp differentiate themselves.
// N lanes are evaluated in one pass; the lane loops have a fixed trip count
// so the compiler unrolls and vectorises them.
#pragma once

#include <array>
#include <cmath>

namespace assocvae::robot {

template <int N>
struct Dual {
  double v = 0.0;
  std::array<double, N> d{};

  Dual() = default;
  Dual(double value) : v(value) {}  // NOLINT: implicit on purpose (constants)

  /// Value with derivative lane `lane` set to one (a seeded input).
  static Dual variable(double value, int lane) {
    Dual x(value);
    if (lane >= 0 && lane < N) x.d[lane] = 1.0;
    return x;
  }

  Dual& operator+=(const Dual& o) {
    v += o.v;
    for (int l = 0; l < N; ++l) d[l] += o.d[l];
    return *this;
  }
  Dual& operator-=(const Dual& o) {
    v -= o.v;
    for (int l = 0; l < N; ++l) d[l] -= o.d[l];
    return *this;
  }
};

template <int N>
inline Dual<N> operator-(const Dual<N>& a) {
  Dual<N> r;
  r.v = -a.v;
  for (int l = 0; l < N; ++l) r.d[l] = -a.d[l];
  return r;
}
template <int N>
inline Dual<N> operator+(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r;
  r.v = a.v + b.v;
  for (int l = 0; l < N; ++l) r.d[l] = a.d[l] + b.d[l];
  return r;
}
template <int N>
inline Dual<N> operator+(const Dual<N>& a, double b) {
  Dual<N> r = a;
  r.v += b;
  return r;
}
template <int N>
inline Dual<N> operator+(double a, const Dual<N>& b) {
  return b + a;
}
template <int N>
inline Dual<N> operator-(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r;
  r.v = a.v - b.v;
  for (int l = 0; l < N; ++l) r.d[l] = a.d[l] - b.d[l];
  return r;
}
template <int N>
inline Dual<N> operator-(const Dual<N>& a, double b) {
  Dual<N> r = a;
  r.v -= b;
  return r;
}
template <int N>
inline Dual<N> operator-(double a, const Dual<N>& b) {
  Dual<N> r = -b;
  r.v += a;
  return r;
}
template <int N>
inline Dual<N> operator*(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r;
  r.v = a.v * b.v;
  for (int l = 0; l < N; ++l) r.d[l] = a.v * b.d[l] + b.v * a.d[l];
  return r;
}
template <int N>
inline Dual<N> operator*(const Dual<N>& a, double b) {
  Dual<N> r;
  r.v = a.v * b;
  for (int l = 0; l < N; ++l) r.d[l] = a.d[l] * b;
  return r;
}
template <int N>
inline Dual<N> operator*(double a, const Dual<N>& b) {
  return b * a;
}
template <int N>
inline Dual<N> operator/(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r;
  r.v = a.v / b.v;
  const double inv = 1.0 / b.v;
  for (int l = 0; l < N; ++l) r.d[l] = (a.d[l] - r.v * b.d[l]) * inv;
  return r;
}
template <int N>
inline Dual<N> operator/(const Dual<N>& a, double b) {
  return a * (1.0 / b);
}
template <int N>
inline Dual<N> sin(const Dual<N>& a) {
  Dual<N> r;
  r.v = std::sin(a.v);
  const double c = std::cos(a.v);
  for (int l = 0; l < N; ++l) r.d[l] = c * a.d[l];
  return r;
}
template <int N>
inline Dual<N> cos(const Dual<N>& a) {
  Dual<N> r;
  r.v = std::cos(a.v);
  const double s = -std::sin(a.v);
  for (int l = 0; l < N; ++l) r.d[l] = s * a.d[l];
  return r;
}
template <int N>
inline Dual<N> sqrt(const Dual<N>& a) {
  Dual<N> r;
  r.v = std::sqrt(a.v);
  const double k = 0.5 / r.v;
  for (int l = 0; l < N; ++l) r.d[l] = k * a.d[l];
  return r;
}

/// Value part of a scalar (identity for double).
inline double value_of(double x) { return x; }
template <int N>
inline double value_of(const Dual<N>& x) {
  return x.v;
}

}  // namespace assocvae::robot
