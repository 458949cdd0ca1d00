// Element-wise kernels of a training step, with AVX-512 variants chosen at
// run time like the GEMM micro-kernels (no Eigen in their translation unit).
#pragma once

#include <cstddef>

#include "vae/gemm.hpp"

namespace assocvae::vae::simd {

/// Adam on n parameters: m = b1 m + (1-b1) g; v = b2 v + (1-b2) g^2;
/// p -= step * m / (sqrt(v) * inv_sqrt_bc2 + eps), step = lr / (1 - b1^t),
/// inv_sqrt_bc2 = 1 / sqrt(1 - b2^t).
template <typename T>
void adam_update(Isa isa, std::size_t n, T* p, const T* g, T* m, T* v, T step, T b1, T b2,
                 T inv_sqrt_bc2, T eps);

/// Bernoulli cross-entropy of one row from logits l against targets x,
/// sum_j max(l,0) - l x + log(1 + e^{-|l|}); writes g_j = scale (sigmoid(l_j) - x_j).
template <typename T>
double bce_logits_grad(Isa isa, int n, const T* l, const T* x, T* g, T scale);

/// out_j = sigmoid(y_j + b_j), j < n (b may be null: no bias; in place
/// allowed: out == y).
void bias_sigmoid(Isa isa, int n, const float* y, const float* b, float* out);

}  // namespace assocvae::vae::simd
