#include "vae/simd.hpp"

#include <cmath>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define ASSOCVAE_X86 1
#include "vae/adam_simd.hpp"
#endif

namespace assocvae::vae::simd {

namespace {

// e^r for |r| <= ln2 / 2 by its degree-7 Taylor polynomial, and
// log(1 + e) = 2 atanh(u), u = e / (2 + e), by its odd series to u^15: the
// coefficients, highest degree first (Horner), shared by the vector kernels.
constexpr float kExpTaylor[] = {1.0f / 5040, 1.0f / 720, 1.0f / 120, 1.0f / 24,
                                1.0f / 6,    0.5f,       1.0f,       1.0f};
constexpr float kAtanhSeries[] = {2.0f / 15, 2.0f / 13, 2.0f / 11, 2.0f / 9,
                                  2.0f / 7,  2.0f / 5,  2.0f / 3,  2.0f};
constexpr int kTerms = 8;

template <typename T>
void adam_generic(std::size_t n, T* p, const T* g, T* m, T* v, T step, T b1, T b2, T isb, T eps) {
  const T a1 = T(1) - b1, a2 = T(1) - b2;
  for (std::size_t i = 0; i < n; ++i) {
    const T gi = g[i];
    const T mi = b1 * m[i] + a1 * gi;
    const T vi = b2 * v[i] + a2 * gi * gi;
    m[i] = mi;
    v[i] = vi;
    p[i] -= step * mi / (std::sqrt(vi) * isb + eps);
  }
}

template <typename T>
double bce_generic(int n, const T* l, const T* x, T* g, T scale) {
  double s = 0;
  for (int j = 0; j < n; ++j) {
    const T v = l[j];
    const T e = std::exp(-std::abs(v));
    const T sig = v >= T(0) ? T(1) / (T(1) + e) : e / (T(1) + e);
    s += static_cast<double>((v > T(0) ? v : T(0)) - v * x[j] + std::log1p(e));
    g[j] = scale * (sig - x[j]);
  }
  return s;
}

#ifdef ASSOCVAE_X86
// GCC 12 reports its own _mm512_undefined_ps() placeholders inside the
// AVX-512 intrinsics as "maybe uninitialized"; the warning is spurious.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
__attribute__((target("avx512f"))) void adam_avx512(std::size_t n, float* p, const float* g,
                                                    float* m, float* v, float step, float b1,
                                                    float b2, float isb, float eps) {
  const AdamStep s{step, b1, b2, isb, eps};
  std::size_t i = 0;
  for (; i + 16 <= n; i += 16) {
    __m512 mi, vi;
    const __m512 pi = adam16(s, _mm512_loadu_ps(g + i), _mm512_loadu_ps(m + i),
                             _mm512_loadu_ps(v + i), _mm512_loadu_ps(p + i), mi, vi);
    _mm512_storeu_ps(m + i, mi);
    _mm512_storeu_ps(v + i, vi);
    _mm512_storeu_ps(p + i, pi);
  }
  if (i < n) {  // masked tail: the same arithmetic as full vectors
    const __mmask16 mk = static_cast<__mmask16>((1u << (n - i)) - 1u);
    __m512 mi, vi;
    const __m512 pi =
        adam16(s, _mm512_maskz_loadu_ps(mk, g + i), _mm512_maskz_loadu_ps(mk, m + i),
               _mm512_maskz_loadu_ps(mk, v + i), _mm512_maskz_loadu_ps(mk, p + i), mi, vi);
    _mm512_mask_storeu_ps(m + i, mk, mi);
    _mm512_mask_storeu_ps(v + i, mk, vi);
    _mm512_mask_storeu_ps(p + i, mk, pi);
  }
}

// e^t for t in [-87.3, 0]: t = n ln2 + r, |r| <= ln2/2, e^r by its degree-7
// Taylor polynomial, scaled by 2^n.
__attribute__((target("avx512f"))) inline __m512 exp_neg_avx512(__m512 t) {
  t = _mm512_max_ps(t, _mm512_set1_ps(-87.3f));
  const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(t, _mm512_set1_ps(1.44269504088896341f)),
                                        _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693145751953125f), t);
  r = _mm512_fnmadd_ps(n, _mm512_set1_ps(1.428606765330187045e-06f), r);
  __m512 p = _mm512_set1_ps(kExpTaylor[0]);
#pragma GCC unroll 8
  for (int i = 1; i < kTerms; ++i) p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kExpTaylor[i]));
  return _mm512_scalef_ps(p, n);
}

// log(1 + e) for e in [0, 1]: 2 atanh(u), u = e / (2 + e) <= 1/3, odd series to u^15.
__attribute__((target("avx512f"))) inline __m512 log1p_unit_avx512(__m512 e) {
  const __m512 u = _mm512_div_ps(e, _mm512_add_ps(_mm512_set1_ps(2.0f), e));
  const __m512 u2 = _mm512_mul_ps(u, u);
  __m512 p = _mm512_set1_ps(kAtanhSeries[0]);
#pragma GCC unroll 8
  for (int i = 1; i < kTerms; ++i) p = _mm512_fmadd_ps(p, u2, _mm512_set1_ps(kAtanhSeries[i]));
  return _mm512_mul_ps(p, u);
}

__attribute__((target("avx512f"))) void bias_sigmoid_avx512(int n, const float* y, const float* b,
                                                            float* out) {
  const __m512 zero = _mm512_setzero_ps(), one = _mm512_set1_ps(1.0f);
  for (int j = 0; j < n; j += 16) {
    const __mmask16 msk =
        n - j >= 16 ? static_cast<__mmask16>(0xFFFF) : static_cast<__mmask16>((1u << (n - j)) - 1u);
    const __m512 yv = _mm512_maskz_loadu_ps(msk, y + j);
    const __m512 v = b ? _mm512_add_ps(yv, _mm512_maskz_loadu_ps(msk, b + j)) : yv;
    const __m512 e = exp_neg_avx512(_mm512_sub_ps(zero, _mm512_abs_ps(v)));  // e^{-|v|}
    const __m512 inv = _mm512_div_ps(one, _mm512_add_ps(one, e));
    const __mmask16 pos = _mm512_cmp_ps_mask(v, zero, _CMP_GE_OQ);
    _mm512_mask_storeu_ps(out + j, msk, _mm512_mask_blend_ps(pos, _mm512_mul_ps(e, inv), inv));
  }
}

__attribute__((target("avx512f"))) double bce_avx512(int n, const float* l, const float* x,
                                                     float* g, float scale) {
  const __m512 zero = _mm512_setzero_ps(), one = _mm512_set1_ps(1.0f), vs = _mm512_set1_ps(scale);
  __m512d acc0 = _mm512_setzero_pd(), acc1 = _mm512_setzero_pd();
  for (int j = 0; j < n; j += 16) {
    const __mmask16 msk =
        n - j >= 16 ? static_cast<__mmask16>(0xFFFF) : static_cast<__mmask16>((1u << (n - j)) - 1u);
    const __m512 lv = _mm512_maskz_loadu_ps(msk, l + j);
    const __m512 xv = _mm512_maskz_loadu_ps(msk, x + j);
    const __m512 e = exp_neg_avx512(_mm512_sub_ps(zero, _mm512_abs_ps(lv)));  // e^{-|l|}
    // max(0, l) keeps a NaN logit (the second operand is returned on NaN)
    __m512 loss = _mm512_add_ps(_mm512_sub_ps(_mm512_max_ps(zero, lv), _mm512_mul_ps(lv, xv)),
                                log1p_unit_avx512(e));
    loss = _mm512_maskz_mov_ps(msk, loss);
    const __m512 inv = _mm512_div_ps(one, _mm512_add_ps(one, e));
    const __mmask16 pos = _mm512_cmp_ps_mask(lv, zero, _CMP_GE_OQ);
    const __m512 sig = _mm512_mask_blend_ps(pos, _mm512_mul_ps(e, inv), inv);
    _mm512_mask_storeu_ps(g + j, msk, _mm512_mul_ps(vs, _mm512_sub_ps(sig, xv)));
    acc0 = _mm512_add_pd(acc0, _mm512_cvtps_pd(_mm512_castps512_ps256(loss)));
    acc1 = _mm512_add_pd(
        acc1, _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(loss), 1))));
  }
  return _mm512_reduce_add_pd(_mm512_add_pd(acc0, acc1));
}
#pragma GCC diagnostic pop

// The AVX2 variants (8 lanes; a partial last vector under lanes_below).

// Adam on 8 lanes (adam8, as in the GEMM's epilogue).
__attribute__((target("avx2,fma"))) void adam_avx2(std::size_t n, float* p, const float* g,
                                                   float* m, float* v, float step, float b1,
                                                   float b2, float isb, float eps) {
  const AdamStep s{step, b1, b2, isb, eps};
  for (std::size_t i = 0; i < n; i += 8) {
    __m256 mi, vi;
    if (n - i >= 8) {
      const __m256 pi = adam8(s, _mm256_loadu_ps(g + i), _mm256_loadu_ps(m + i),
                              _mm256_loadu_ps(v + i), _mm256_loadu_ps(p + i), mi, vi);
      _mm256_storeu_ps(m + i, mi);
      _mm256_storeu_ps(v + i, vi);
      _mm256_storeu_ps(p + i, pi);
    } else {  // masked tail: the same arithmetic as full vectors
      const __m256i mk = lanes_below(static_cast<int>(n - i));
      const __m256 pi = adam8(s, _mm256_maskload_ps(g + i, mk), _mm256_maskload_ps(m + i, mk),
                              _mm256_maskload_ps(v + i, mk), _mm256_maskload_ps(p + i, mk), mi, vi);
      _mm256_maskstore_ps(m + i, mk, mi);
      _mm256_maskstore_ps(v + i, mk, vi);
      _mm256_maskstore_ps(p + i, mk, pi);
    }
  }
}

// exp_neg_avx512 and log1p_unit_avx512 on 8 lanes (2^n by the exponent bits).
__attribute__((target("avx2,fma"))) inline __m256 exp_neg_avx2(__m256 t) {
  t = _mm256_max_ps(t, _mm256_set1_ps(-87.3f));
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(t, _mm256_set1_ps(1.44269504088896341f)),
                                   _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693145751953125f), t);
  r = _mm256_fnmadd_ps(n, _mm256_set1_ps(1.428606765330187045e-06f), r);
  __m256 p = _mm256_set1_ps(kExpTaylor[0]);
#pragma GCC unroll 8
  for (int i = 1; i < kTerms; ++i) p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(kExpTaylor[i]));
  const __m256i e =
      _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
  return _mm256_mul_ps(p, _mm256_castsi256_ps(e));
}

__attribute__((target("avx2,fma"))) inline __m256 log1p_unit_avx2(__m256 e) {
  const __m256 u = _mm256_div_ps(e, _mm256_add_ps(_mm256_set1_ps(2.0f), e));
  const __m256 u2 = _mm256_mul_ps(u, u);
  __m256 p = _mm256_set1_ps(kAtanhSeries[0]);
#pragma GCC unroll 8
  for (int i = 1; i < kTerms; ++i) p = _mm256_fmadd_ps(p, u2, _mm256_set1_ps(kAtanhSeries[i]));
  return _mm256_mul_ps(p, u);
}

// sigmoid(v) from e = e^{-|v|}: 1 / (1 + e) for v >= 0, e / (1 + e) below.
__attribute__((target("avx2,fma"))) inline __m256 sigmoid_avx2(__m256 v, __m256 e) {
  const __m256 inv = _mm256_div_ps(_mm256_set1_ps(1.0f), _mm256_add_ps(_mm256_set1_ps(1.0f), e));
  const __m256 pos = _mm256_cmp_ps(v, _mm256_setzero_ps(), _CMP_GE_OQ);
  return _mm256_blendv_ps(_mm256_mul_ps(e, inv), inv, pos);
}

__attribute__((target("avx2,fma"))) inline __m256 neg_abs_avx2(__m256 v) {
  return _mm256_or_ps(v, _mm256_set1_ps(-0.0f));  // -|v|: the sign bit set
}

__attribute__((target("avx2,fma"))) void bias_sigmoid_avx2(int n, const float* y, const float* b,
                                                           float* out) {
  for (int j = 0; j < n; j += 8) {
    const __m256i mk = lanes_below(n - j);
    const __m256 yv = _mm256_maskload_ps(y + j, mk);
    const __m256 v = b ? _mm256_add_ps(yv, _mm256_maskload_ps(b + j, mk)) : yv;
    _mm256_maskstore_ps(out + j, mk, sigmoid_avx2(v, exp_neg_avx2(neg_abs_avx2(v))));
  }
}

__attribute__((target("avx2,fma"))) double bce_avx2(int n, const float* l, const float* x, float* g,
                                                    float scale) {
  const __m256 zero = _mm256_setzero_ps(), vs = _mm256_set1_ps(scale);
  __m256d acc0 = _mm256_setzero_pd(), acc1 = _mm256_setzero_pd();
  for (int j = 0; j < n; j += 8) {
    const __m256i mk = lanes_below(n - j);
    const __m256 lv = _mm256_maskload_ps(l + j, mk);
    const __m256 xv = _mm256_maskload_ps(x + j, mk);
    const __m256 e = exp_neg_avx2(neg_abs_avx2(lv));
    // max(0, l) keeps a NaN logit (the second operand is returned on NaN)
    __m256 loss = _mm256_add_ps(_mm256_sub_ps(_mm256_max_ps(zero, lv), _mm256_mul_ps(lv, xv)),
                                log1p_unit_avx2(e));
    loss = _mm256_and_ps(loss, _mm256_castsi256_ps(mk));
    _mm256_maskstore_ps(g + j, mk, _mm256_mul_ps(vs, _mm256_sub_ps(sigmoid_avx2(lv, e), xv)));
    acc0 = _mm256_add_pd(acc0, _mm256_cvtps_pd(_mm256_castps256_ps128(loss)));
    acc1 = _mm256_add_pd(acc1, _mm256_cvtps_pd(_mm256_extractf128_ps(loss, 1)));
  }
  alignas(32) double t[4];
  _mm256_store_pd(t, _mm256_add_pd(acc0, acc1));
  return (t[0] + t[1]) + (t[2] + t[3]);
}
#endif

}  // namespace

template <>
void adam_update<float>(Isa isa, std::size_t n, float* p, const float* g, float* m, float* v,
                        float step, float b1, float b2, float isb, float eps) {
#ifdef ASSOCVAE_X86
  if (isa == Isa::Avx512 && isa_supported(Isa::Avx512))
    return adam_avx512(n, p, g, m, v, step, b1, b2, isb, eps);
  if (isa == Isa::Avx2 && isa_supported(Isa::Avx2))
    return adam_avx2(n, p, g, m, v, step, b1, b2, isb, eps);
#endif
  (void)isa;
  adam_generic<float>(n, p, g, m, v, step, b1, b2, isb, eps);
}

template <>
void adam_update<double>(Isa, std::size_t n, double* p, const double* g, double* m, double* v,
                         double step, double b1, double b2, double isb, double eps) {
  adam_generic<double>(n, p, g, m, v, step, b1, b2, isb, eps);
}

template <>
double bce_logits_grad<float>(Isa isa, int n, const float* l, const float* x, float* g,
                              float scale) {
#ifdef ASSOCVAE_X86
  if (isa == Isa::Avx512 && isa_supported(Isa::Avx512)) return bce_avx512(n, l, x, g, scale);
  if (isa == Isa::Avx2 && isa_supported(Isa::Avx2)) return bce_avx2(n, l, x, g, scale);
#endif
  (void)isa;
  return bce_generic<float>(n, l, x, g, scale);
}

template <>
double bce_logits_grad<double>(Isa, int n, const double* l, const double* x, double* g,
                               double scale) {
  return bce_generic<double>(n, l, x, g, scale);
}

void bias_sigmoid(Isa isa, int n, const float* y, const float* b, float* out) {
#ifdef ASSOCVAE_X86
  if (isa == Isa::Avx512 && isa_supported(Isa::Avx512)) return bias_sigmoid_avx512(n, y, b, out);
  if (isa == Isa::Avx2 && isa_supported(Isa::Avx2)) return bias_sigmoid_avx2(n, y, b, out);
#endif
  (void)isa;
  for (int j = 0; j < n; ++j) {
    const float v = b ? y[j] + b[j] : y[j];
    const float e = std::exp(-std::abs(v));
    out[j] = v >= 0.0f ? 1.0f / (1.0f + e) : e / (1.0f + e);
  }
}

}  // namespace assocvae::vae::simd
