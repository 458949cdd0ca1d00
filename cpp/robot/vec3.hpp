// Fixed-size 3-vectors and 3x3 matrices over a generic scalar (double or
// Dual<N>), with mixed-scalar products (a double constant times a dual
// variable stays cheap). Kept separate from Eigen so that dual scalars need no
// NumTraits and the kinematics templates stay allocation-free.
#pragma once

#include <Eigen/Core>
#include <utility>

#include "robot/dual.hpp"

namespace assocvae::robot {

template <class A, class B>
using Prod = decltype(std::declval<A>() * std::declval<B>());

template <class S>
struct V3 {
  S x{}, y{}, z{};
  V3() = default;
  V3(S a, S b, S c) : x(a), y(b), z(c) {}
  template <class T>
  explicit V3(const V3<T>& o) : x(o.x), y(o.y), z(o.z) {}
  static V3 from(const Eigen::Vector3d& v) { return V3(v(0), v(1), v(2)); }
  S& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
  const S& operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  template <class T>
  V3& operator+=(const V3<T>& o) {
    x = x + o.x;
    y = y + o.y;
    z = z + o.z;
    return *this;
  }
};

template <class A, class B>
inline V3<Prod<A, B>> operator+(const V3<A>& a, const V3<B>& b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
template <class A, class B>
inline V3<Prod<A, B>> operator-(const V3<A>& a, const V3<B>& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
template <class A>
inline V3<A> operator-(const V3<A>& a) {
  return {-a.x, -a.y, -a.z};
}
template <class A, class B>
inline V3<Prod<A, B>> operator*(const A& s, const V3<B>& v) {
  return {s * v.x, s * v.y, s * v.z};
}
template <class A, class B>
inline V3<Prod<A, B>> cross(const V3<A>& a, const V3<B>& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
template <class A, class B>
inline Prod<A, B> dot(const V3<A>& a, const V3<B>& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}

/// Row-major 3x3 matrix.
template <class S>
struct M3 {
  S m[3][3];
  M3() {
    for (auto& r : m)
      for (auto& e : r) e = S(0.0);
  }
  static M3 identity() {
    M3 r;
    r.m[0][0] = r.m[1][1] = r.m[2][2] = S(1.0);
    return r;
  }
  static M3 from(const Eigen::Matrix3d& a) {
    M3 r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r.m[i][j] = a(i, j);
    return r;
  }
  S& operator()(int i, int j) { return m[i][j]; }
  const S& operator()(int i, int j) const { return m[i][j]; }
};

template <class A, class B>
inline V3<Prod<A, B>> operator*(const M3<A>& a, const V3<B>& v) {
  return {a.m[0][0] * v.x + a.m[0][1] * v.y + a.m[0][2] * v.z,
          a.m[1][0] * v.x + a.m[1][1] * v.y + a.m[1][2] * v.z,
          a.m[2][0] * v.x + a.m[2][1] * v.y + a.m[2][2] * v.z};
}
/// a^T v
template <class A, class B>
inline V3<Prod<A, B>> tmul(const M3<A>& a, const V3<B>& v) {
  return {a.m[0][0] * v.x + a.m[1][0] * v.y + a.m[2][0] * v.z,
          a.m[0][1] * v.x + a.m[1][1] * v.y + a.m[2][1] * v.z,
          a.m[0][2] * v.x + a.m[1][2] * v.y + a.m[2][2] * v.z};
}
template <class A, class B>
inline M3<Prod<A, B>> operator*(const M3<A>& a, const M3<B>& b) {
  M3<Prod<A, B>> r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      r.m[i][j] = a.m[i][0] * b.m[0][j] + a.m[i][1] * b.m[1][j] + a.m[i][2] * b.m[2][j];
  return r;
}

}  // namespace assocvae::robot
