// The Adam update of 8 floats with AVX2 and FMA, shared by the element-wise
// optimiser (simd.cpp) and the weight-gradient GEMM that applies Adam in its
// epilogue (gemm.cpp), so both give bit-identical parameters. Include only
// from translation units that compile x86 code behind target attributes (no
// Eigen there).
#pragma once

#include <immintrin.h>

#include "vae/gemm.hpp"

namespace assocvae::vae::simd {

/// m1 = b1 m0 + (1-b1) g; v1 = b2 v0 + (1-b2) g^2; returns
/// p0 - step * m1 / (sqrt(v1) * inv_sqrt_bc2 + eps), with an exact square
/// root and division; every multiply-add is an explicit FMA, so the result
/// does not depend on what the compiler contracts.
__attribute__((target("avx2,fma"))) inline __m256 adam8(const AdamStep& s, __m256 g, __m256 m0,
                                                        __m256 v0, __m256 p0, __m256& m1,
                                                        __m256& v1) {
  m1 = _mm256_fmadd_ps(g, _mm256_set1_ps(1.0f - s.b1), _mm256_mul_ps(_mm256_set1_ps(s.b1), m0));
  v1 = _mm256_fmadd_ps(_mm256_mul_ps(g, g), _mm256_set1_ps(1.0f - s.b2),
                       _mm256_mul_ps(_mm256_set1_ps(s.b2), v0));
  const __m256 den =
      _mm256_fmadd_ps(_mm256_sqrt_ps(v1), _mm256_set1_ps(s.inv_sqrt_bc2), _mm256_set1_ps(s.eps));
  return _mm256_sub_ps(p0, _mm256_div_ps(_mm256_mul_ps(_mm256_set1_ps(s.step), m1), den));
}

}  // namespace assocvae::vae::simd
