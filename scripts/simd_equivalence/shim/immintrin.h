// scripts/simd_equivalence only: every x86 intrinsic from SIMDe's portable
// implementations (Debian's libsimde-dev), so that AVX-512 kernels run on a
// CPU without AVX-512. Where SIMDe 0.7.4 lacks an intrinsic the kernels use,
// a lane loop below stands in; rcp14 / rsqrt14 are modelled as the exact
// reciprocal (square root): a deterministic stand-in, not the hardware's
// approximation, which is enough to compare two versions of a kernel.
#pragma once
#define SIMDE_ENABLE_NATIVE_ALIASES
#include <simde/x86/avx512.h>
#include <simde/x86/fma.h>

#include <cmath>

typedef simde__mmask8 __mmask8;
typedef simde__mmask16 __mmask16;
#ifndef _MM_FROUND_NO_EXC
#define _MM_FROUND_NO_EXC SIMDE_MM_FROUND_NO_EXC
#endif
#ifndef _MM_FROUND_TO_NEAREST_INT
#define _MM_FROUND_TO_NEAREST_INT SIMDE_MM_FROUND_TO_NEAREST_INT
#endif

inline __m512 _mm512_maskz_loadu_ps(__mmask16 k, const void* p) {
  float r[16];
  for (int i = 0; i < 16; ++i) r[i] = (k >> i & 1) ? static_cast<const float*>(p)[i] : 0.0f;
  return simde_mm512_loadu_ps(r);
}
inline void _mm512_mask_storeu_ps(void* p, __mmask16 k, __m512 x) {
  float a[16];
  simde_mm512_storeu_ps(a, x);
  for (int i = 0; i < 16; ++i)
    if (k >> i & 1) static_cast<float*>(p)[i] = a[i];
}
inline __m512d _mm512_maskz_loadu_pd(__mmask8 k, const void* p) {
  double r[8];
  for (int i = 0; i < 8; ++i) r[i] = (k >> i & 1) ? static_cast<const double*>(p)[i] : 0.0;
  return simde_mm512_loadu_pd(r);
}
inline void _mm512_mask_storeu_pd(void* p, __mmask8 k, __m512d x) {
  double a[8];
  simde_mm512_storeu_pd(a, x);
  for (int i = 0; i < 8; ++i)
    if (k >> i & 1) static_cast<double*>(p)[i] = a[i];
}
inline __m512d _mm512_cvtps_pd(__m256 x) {
  float a[8];
  double r[8];
  simde_mm256_storeu_ps(a, x);
  for (int i = 0; i < 8; ++i) r[i] = a[i];
  return simde_mm512_loadu_pd(r);
}
inline double _mm512_reduce_add_pd(__m512d x) {  // the tree GCC's header uses
  double a[8];
  simde_mm512_storeu_pd(a, x);
  return ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7]));
}
inline double _mm512_reduce_max_pd(__m512d x) {
  double a[8];
  simde_mm512_storeu_pd(a, x);
  double m = a[0];
  for (int i = 1; i < 8; ++i) m = m > a[i] ? m : a[i];
  return m;
}
inline __m512 _mm512_rcp14_ps(__m512 x) {
  float a[16];
  simde_mm512_storeu_ps(a, x);
  for (float& v : a) v = 1.0f / v;
  return simde_mm512_loadu_ps(a);
}
inline __m512 _mm512_maskz_rsqrt14_ps(__mmask16 k, __m512 x) {
  float a[16];
  simde_mm512_storeu_ps(a, x);
  for (int i = 0; i < 16; ++i) a[i] = (k >> i & 1) ? 1.0f / std::sqrt(a[i]) : 0.0f;
  return simde_mm512_loadu_ps(a);
}
inline __mmask8 _mm512_mask_cmp_pd_mask(__mmask8 k, __m512d a, __m512d b, int imm) {
  return k & simde_mm512_cmp_pd_mask(a, b, imm);
}
