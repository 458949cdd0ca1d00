// Vector lanes for kernels written once and compiled for each x86 vector
// instruction set. A kernel body (a .inc file) is written against a lane type
// L and included once per instruction set, inside a namespace and between
// `#pragma GCC push_options` / `#pragma GCC target(...)` / `pop_options`, with
// `using L = F32x16;` (AVX-512) or `using L = F32x8;` (AVX2 + FMA) before it;
// vae/simd.cpp, vae/gemm.cpp and gmm/kernel.cpp do this (through
// lanes_each_isa.hpp). Each lane operation is the intrinsic the hand-written
// kernels used, so each path computes the bits its hand-written form did
// (scripts/simd_equivalence.sh checks it; the register allocation may differ).
//
//   F32x16, F64x8   AVX-512F: 16 floats / 8 doubles, masks are k-registers;
//   F32x8,  F64x4   AVX2 + FMA: 8 floats / 4 doubles, masks are vectors.
//
// A mask M from first(w) selects the first w lanes (all for w >= kLanes):
// load(p, M) reads those lanes (the others are 0 and are not read, so a
// partial vector at the end of an array does not fault) and store(p, M, v)
// writes only those. Include only where x86 vector code is compiled behind
// target attributes.
#pragma once

#include <immintrin.h>

#include <algorithm>
#include <cstddef>

// GCC 12 flags the intrinsics' own undefined placeholders (spurious).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

namespace assocvae::lanes {

#define ASSOCVAE_LANE static inline __attribute__((always_inline))

// The operations whose intrinsics differ only by the width prefix P (_mm256,
// _mm512) and the element suffix S (ps, pd).
#define ASSOCVAE_LANES_ARITHMETIC(P, S)                                   \
  ASSOCVAE_LANE V set1(E x) { return P##_set1_##S(x); }                   \
  ASSOCVAE_LANE V zero() { return P##_setzero_##S(); }                    \
  ASSOCVAE_LANE V loadu(const E* p) { return P##_loadu_##S(p); }          \
  ASSOCVAE_LANE void storeu(E* p, V x) { P##_storeu_##S(p, x); }          \
  ASSOCVAE_LANE V add(V a, V b) { return P##_add_##S(a, b); }             \
  ASSOCVAE_LANE V sub(V a, V b) { return P##_sub_##S(a, b); }             \
  ASSOCVAE_LANE V mul(V a, V b) { return P##_mul_##S(a, b); }             \
  ASSOCVAE_LANE V div(V a, V b) { return P##_div_##S(a, b); }             \
  ASSOCVAE_LANE V max(V a, V b) { return P##_max_##S(a, b); }             \
  ASSOCVAE_LANE V min(V a, V b) { return P##_min_##S(a, b); }             \
  ASSOCVAE_LANE V fmadd(V a, V b, V c) { return P##_fmadd_##S(a, b, c); } \
  ASSOCVAE_LANE V fnmadd(V a, V b, V c) { return P##_fnmadd_##S(a, b, c); }

// The load and store of lane group j of an n-element array, whole = (n - j >= kLanes): the
// plain forms for a whole vector unless masked ones cost the same (AVX-512); AVX2's masked
// forms (vmaskmov) cost about ten times a plain load and store on AMD's Zen 3. Both give the
// same lanes, so a kernel computes the same bits either way.
#define ASSOCVAE_LANES_PART                                   \
  ASSOCVAE_LANE V load_part(const E* p, M m, bool whole) {    \
    return kMaskedIsCheap || !whole ? load(p, m) : loadu(p);  \
  }                                                           \
  ASSOCVAE_LANE void store_part(E* p, M m, V x, bool whole) { \
    if (kMaskedIsCheap || !whole)                             \
      store(p, m, x);                                         \
    else                                                      \
      storeu(p, x);                                           \
  }

// to the nearest integer, ties to even, no exception
constexpr int kNearest = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;

#pragma GCC push_options
#pragma GCC target("avx512f")

struct F32x16 {
  using V = __m512;
  using E = float;
  using M = __mmask16;
  static constexpr int kLanes = 16;
  static constexpr bool kMaskedIsCheap = true;  // a masked load or store costs a plain one
  ASSOCVAE_LANES_ARITHMETIC(_mm512, ps)
  ASSOCVAE_LANE V round(V x) { return _mm512_roundscale_ps(x, kNearest); }  // ties to even
  template <typename I>
  ASSOCVAE_LANE M first(I w) {
    return w >= 16 ? static_cast<M>(0xFFFF) : static_cast<M>((1u << w) - 1u);
  }
  ASSOCVAE_LANE V load(const float* p, M m) { return _mm512_maskz_loadu_ps(m, p); }
  ASSOCVAE_LANE void store(float* p, M m, V x) { _mm512_mask_storeu_ps(p, m, x); }
  ASSOCVAE_LANES_PART
  ASSOCVAE_LANE V zero_outside(M m, V x) { return _mm512_maskz_mov_ps(m, x); }
  ASSOCVAE_LANE V neg_abs(V x) { return _mm512_sub_ps(_mm512_setzero_ps(), _mm512_abs_ps(x)); }
  // per lane: x >= 0 ? pos : neg
  ASSOCVAE_LANE V if_nonneg(V x, V neg, V pos) {
    return _mm512_mask_blend_ps(_mm512_cmp_ps_mask(x, _mm512_setzero_ps(), _CMP_GE_OQ), neg, pos);
  }
  ASSOCVAE_LANE V times_pow2(V p, V n) { return _mm512_scalef_ps(p, n); }  // p 2^n, n integral
  // double accumulators of the lower and upper halves
  using D = __m512d;
  ASSOCVAE_LANE D dzero() { return _mm512_setzero_pd(); }
  ASSOCVAE_LANE D dadd(D a, D b) { return _mm512_add_pd(a, b); }
  ASSOCVAE_LANE D low_half(V x) { return _mm512_cvtps_pd(_mm512_castps512_ps256(x)); }
  ASSOCVAE_LANE D high_half(V x) {
    return _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(x), 1)));
  }
  ASSOCVAE_LANE double dsum(D x) { return _mm512_reduce_add_pd(x); }
};

struct F64x8 {
  using V = __m512d;
  using E = double;
  using M = __mmask8;
  using C = __mmask8;  // a comparison's result
  static constexpr int kLanes = 8;
  static constexpr bool kMaskedIsCheap = true;
  ASSOCVAE_LANES_ARITHMETIC(_mm512, pd)
  ASSOCVAE_LANE V round(V x) { return _mm512_roundscale_pd(x, kNearest); }  // ties to even
  template <typename I>
  ASSOCVAE_LANE M first(I w) {
    return static_cast<M>(w >= 8 ? 0xFF : (1u << w) - 1u);
  }
  ASSOCVAE_LANE V load(const double* p, M m) { return _mm512_maskz_loadu_pd(m, p); }
  ASSOCVAE_LANE void store(double* p, M m, V x) { _mm512_mask_storeu_pd(p, m, x); }
  ASSOCVAE_LANES_PART
  ASSOCVAE_LANE V max_where(V acc, M m, V x) { return _mm512_mask_max_pd(acc, m, acc, x); }
  ASSOCVAE_LANE V add_where(V acc, M m, V x) { return _mm512_mask_add_pd(acc, m, acc, x); }
  ASSOCVAE_LANE C not_less(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_NLT_UQ); }
  // per lane: keep ? p 2^n : 0 (n integral)
  ASSOCVAE_LANE V times_pow2_where(C keep, V p, V n) { return _mm512_maskz_scalef_pd(keep, p, n); }
  // the lanes of m where x >= t (or unordered), 0 elsewhere
  ASSOCVAE_LANE V keep_not_less(V x, V t, M m) {
    return _mm512_maskz_mov_pd(_mm512_mask_cmp_pd_mask(m, x, t, _CMP_NLT_UQ), x);
  }
  ASSOCVAE_LANE double reduce_max(V x) { return _mm512_reduce_max_pd(x); }
  ASSOCVAE_LANE double reduce_add(V x) { return _mm512_reduce_add_pd(x); }
};

#pragma GCC pop_options

#pragma GCC push_options
#pragma GCC target("avx2,fma")

struct F32x8 {
  using V = __m256;
  using E = float;
  using M = __m256i;
  static constexpr int kLanes = 8;
  static constexpr bool kMaskedIsCheap = false;  // vmaskmovps stores are slow on some CPUs
  ASSOCVAE_LANES_ARITHMETIC(_mm256, ps)
  ASSOCVAE_LANE V round(V x) { return _mm256_round_ps(x, kNearest); }  // ties to even
  template <typename I>
  ASSOCVAE_LANE M first(I w) {
    return _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(w)),
                              _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  }
  ASSOCVAE_LANE V load(const float* p, M m) { return _mm256_maskload_ps(p, m); }
  ASSOCVAE_LANE void store(float* p, M m, V x) { _mm256_maskstore_ps(p, m, x); }
  ASSOCVAE_LANES_PART
  ASSOCVAE_LANE V zero_outside(M m, V x) { return _mm256_and_ps(x, _mm256_castsi256_ps(m)); }
  ASSOCVAE_LANE V neg_abs(V x) { return _mm256_or_ps(x, _mm256_set1_ps(-0.0f)); }  // sign bit set
  ASSOCVAE_LANE V if_nonneg(V x, V neg, V pos) {
    return _mm256_blendv_ps(neg, pos, _mm256_cmp_ps(x, _mm256_setzero_ps(), _CMP_GE_OQ));
  }
  ASSOCVAE_LANE V times_pow2(V p, V n) {  // 2^n by the exponent bits
    const __m256i e =
        _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
    return _mm256_mul_ps(p, _mm256_castsi256_ps(e));
  }
  using D = __m256d;
  ASSOCVAE_LANE D dzero() { return _mm256_setzero_pd(); }
  ASSOCVAE_LANE D dadd(D a, D b) { return _mm256_add_pd(a, b); }
  ASSOCVAE_LANE D low_half(V x) { return _mm256_cvtps_pd(_mm256_castps256_ps128(x)); }
  ASSOCVAE_LANE D high_half(V x) { return _mm256_cvtps_pd(_mm256_extractf128_ps(x, 1)); }
  ASSOCVAE_LANE double dsum(D x) {
    alignas(32) double t[4];
    _mm256_store_pd(t, x);
    return (t[0] + t[1]) + (t[2] + t[3]);
  }
};

struct F64x4 {
  using V = __m256d;
  using E = double;
  using M = __m256i;
  using C = __m256d;
  static constexpr int kLanes = 4;
  static constexpr bool kMaskedIsCheap = false;
  ASSOCVAE_LANES_ARITHMETIC(_mm256, pd)
  ASSOCVAE_LANE V round(V x) { return _mm256_round_pd(x, kNearest); }  // ties to even
  template <typename I>
  ASSOCVAE_LANE M first(I w) {
    return _mm256_cmpgt_epi64(_mm256_set1_epi64x(w), _mm256_setr_epi64x(0, 1, 2, 3));
  }
  ASSOCVAE_LANE V load(const double* p, M m) { return _mm256_maskload_pd(p, m); }
  ASSOCVAE_LANE void store(double* p, M m, V x) { _mm256_maskstore_pd(p, m, x); }
  ASSOCVAE_LANES_PART
  ASSOCVAE_LANE V max_where(V acc, M m, V x) {
    return _mm256_blendv_pd(acc, _mm256_max_pd(acc, x), _mm256_castsi256_pd(m));
  }
  ASSOCVAE_LANE V add_where(V acc, M m, V x) {
    return _mm256_add_pd(acc, _mm256_and_pd(_mm256_castsi256_pd(m), x));
  }
  ASSOCVAE_LANE C not_less(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_NLT_UQ); }
  ASSOCVAE_LANE V times_pow2_where(C keep, V p, V n) {  // 2^n by the exponent bits
    const __m256i e = _mm256_slli_epi64(
        _mm256_add_epi64(_mm256_cvtepi32_epi64(_mm256_cvtpd_epi32(n)), _mm256_set1_epi64x(1023)),
        52);
    return _mm256_and_pd(keep, _mm256_mul_pd(p, _mm256_castsi256_pd(e)));
  }
  ASSOCVAE_LANE V keep_not_less(V x, V t, M) {
    return _mm256_and_pd(_mm256_cmp_pd(x, t, _CMP_NLT_UQ), x);
  }
  ASSOCVAE_LANE double reduce_max(V x) {
    alignas(32) double t[4];
    _mm256_store_pd(t, x);
    return std::max(std::max(t[0], t[1]), std::max(t[2], t[3]));
  }
  ASSOCVAE_LANE double reduce_add(V x) {
    alignas(32) double t[4];
    _mm256_store_pd(t, x);
    return (t[0] + t[1]) + (t[2] + t[3]);
  }
};

#pragma GCC pop_options

#undef ASSOCVAE_LANES_ARITHMETIC
#undef ASSOCVAE_LANES_PART
#undef ASSOCVAE_LANE

}  // namespace assocvae::lanes

#pragma GCC diagnostic pop
