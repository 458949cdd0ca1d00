// The Adam update of 16 floats with AVX-512 and of 8 with AVX2/FMA
// (simd::adam, overloaded by vector width), shared by the element-wise optimiser (simd.cpp) and the
// weight-gradient GEMM that applies Adam in its epilogue (gemm.cpp), so both give bit-identical
// parameters on each path. Include only from translation units that compile
// x86 vector code behind target attributes (no Eigen there).
#pragma once

#include <immintrin.h>

#include "vae/gemm.hpp"

// GCC 12 flags the intrinsics' own undefined placeholders (spurious).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

namespace assocvae::vae::simd {

/// m1 = b1 m0 + (1-b1) g; v1 = b2 v0 + (1-b2) g^2; returns
/// p0 - step * m1 / (sqrt(v1) * inv_sqrt_bc2 + eps). sqrt(v) is v rsqrt(v)
/// from rsqrt14 refined by one Newton step (0 for v = 0), 1 / den from rcp14
/// refined by one Newton step: about 1e-7 relative error, in 16 vector
/// operations, much cheaper than vsqrtps + vdivps.
__attribute__((target("avx512f"))) inline __m512 adam(const AdamStep& s, __m512 g, __m512 m0,
                                                      __m512 v0, __m512 p0, __m512& m1,
                                                      __m512& v1) {
  m1 = _mm512_fmadd_ps(g, _mm512_set1_ps(1.0f - s.b1), _mm512_mul_ps(_mm512_set1_ps(s.b1), m0));
  v1 = _mm512_fmadd_ps(_mm512_mul_ps(g, g), _mm512_set1_ps(1.0f - s.b2),
                       _mm512_mul_ps(_mm512_set1_ps(s.b2), v0));
  const __m512 y =
      _mm512_maskz_rsqrt14_ps(_mm512_cmp_ps_mask(v1, _mm512_setzero_ps(), _CMP_GT_OQ), v1);
  const __m512 vy = _mm512_mul_ps(v1, y);  // ~sqrt(v1); Newton: sqrt ~ vy (3 - vy y) / 2
  const __m512 sq2 = _mm512_mul_ps(vy, _mm512_fnmadd_ps(vy, y, _mm512_set1_ps(3.0f)));
  const __m512 den =
      _mm512_fmadd_ps(sq2, _mm512_set1_ps(0.5f * s.inv_sqrt_bc2), _mm512_set1_ps(s.eps));
  __m512 q = _mm512_rcp14_ps(den);
  q = _mm512_mul_ps(q, _mm512_fnmadd_ps(den, q, _mm512_set1_ps(2.0f)));
  return _mm512_fnmadd_ps(_mm512_mul_ps(_mm512_set1_ps(s.step), m1), q, p0);
}

/// As the 16-lane adam on 8 lanes, with an exact square root and division; every
/// multiply-add is an explicit FMA, so the result does not depend on what the
/// compiler contracts.
__attribute__((target("avx2,fma"))) inline __m256 adam(const AdamStep& s, __m256 g, __m256 m0,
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

#pragma GCC diagnostic pop
