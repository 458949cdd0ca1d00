// Element-wise pieces of the networks and losses (internal to the VAE engine).
//
// Losses per row (sums over the row's elements):
//   bce_logits(l, x)      = sum_j max(l_j, 0) - l_j x_j + log(1 + e^{-|l_j|})
//                         = -sum_j [x_j log s(l_j) + (1 - x_j) log(1 - s(l_j))], s = sigmoid
//   half_sq_error(m, x)   = 1/2 sum_j (m_j - x_j)^2      (Gaussian, unit variance, no constant)
//   kl_std_normal(mu, lv) = 1/2 sum_k (e^{lv_k} + mu_k^2 - 1 - lv_k)   = KL(N(mu, e^lv) || N(0, I))
//   kl_diag(mu1, lv1, mu2, lv2) = 1/2 sum_k (lv2 - lv1 + (e^{lv1} + (mu1 - mu2)^2) e^{-lv2} - 1)
//                         = KL(N(mu1, e^lv1) || N(mu2, e^lv2))
#pragma once

#include <cmath>

namespace assocvae::vae::ops {

template <typename T>
inline T sigmoid(T l) {
  if (l >= T(0)) return T(1) / (T(1) + std::exp(-l));
  const T e = std::exp(l);
  return e / (T(1) + e);
}

/// Rows [0, n) of columns [c0, c1) of y (leading dimension ld): y += b, then
/// ReLU when relu.
template <typename T>
inline void bias_act(T* y, int n, int /*cols*/, int ld, int c0, int c1, const T* b, bool relu) {
  for (int i = 0; i < n; ++i) {
    T* yi = y + static_cast<std::ptrdiff_t>(i) * ld;
    if (relu) {
      for (int j = c0; j < c1; ++j) {
        const T v = yi[j] + b[j];
        yi[j] = v > T(0) ? v : T(0);
      }
    } else {
      for (int j = c0; j < c1; ++j) yi[j] += b[j];
    }
  }
}

template <typename T>
inline double bce_logits(const T* l, const T* x, int n) {
  double s = 0;
  for (int j = 0; j < n; ++j) {
    const T v = l[j];
    s += static_cast<double>((v > T(0) ? v : T(0)) - v * x[j] + std::log1p(std::exp(-std::abs(v))));
  }
  return s;
}

template <typename T>
inline double half_sq_error(const T* m, const T* x, int n) {
  double s = 0;
  for (int j = 0; j < n; ++j) {
    const double d = static_cast<double>(m[j]) - static_cast<double>(x[j]);
    s += d * d;
  }
  return 0.5 * s;
}

template <typename T>
inline double kl_std_normal(const T* mu, const T* lv, int d) {
  double s = 0;
  for (int k = 0; k < d; ++k) {
    const double l = lv[k], u = mu[k];
    s += std::exp(l) + u * u - 1.0 - l;
  }
  return 0.5 * s;
}

template <typename T>
inline double kl_diag(const T* mu1, const T* lv1, const T* mu2, const T* lv2, int d) {
  double s = 0;
  for (int k = 0; k < d; ++k) {
    const double dm = static_cast<double>(mu1[k]) - mu2[k];
    s +=
        lv2[k] - lv1[k] +
        (std::exp(static_cast<double>(lv1[k])) + dm * dm) * std::exp(-static_cast<double>(lv2[k])) -
        1.0;
  }
  return 0.5 * s;
}

}  // namespace assocvae::vae::ops
