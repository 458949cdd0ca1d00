#include "vae/simd.hpp"

#include <cmath>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define ASSOCVAE_X86 1
#endif

namespace assocvae::vae::simd {

namespace {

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
__attribute__((target("avx512f"))) void adam_avx512(std::size_t n, float* p, const float* g,
                                                    float* m, float* v, float step, float b1,
                                                    float b2, float isb, float eps) {
  const __m512 vb1 = _mm512_set1_ps(b1), vb2 = _mm512_set1_ps(b2);
  const __m512 va1 = _mm512_set1_ps(1.0f - b1), va2 = _mm512_set1_ps(1.0f - b2);
  const __m512 vstep = _mm512_set1_ps(step), visb = _mm512_set1_ps(isb), veps = _mm512_set1_ps(eps);
  std::size_t i = 0;
  for (; i + 16 <= n; i += 16) {
    const __m512 gi = _mm512_loadu_ps(g + i);
    // same operation order as the generic loop (no fused multiply-add), so
    // both paths give the same numbers
    const __m512 mi = _mm512_add_ps(_mm512_mul_ps(vb1, _mm512_loadu_ps(m + i)), _mm512_mul_ps(va1, gi));
    const __m512 vi = _mm512_add_ps(_mm512_mul_ps(vb2, _mm512_loadu_ps(v + i)),
                                    _mm512_mul_ps(_mm512_mul_ps(va2, gi), gi));
    _mm512_storeu_ps(m + i, mi);
    _mm512_storeu_ps(v + i, vi);
    const __m512 den = _mm512_add_ps(_mm512_mul_ps(_mm512_sqrt_ps(vi), visb), veps);
    const __m512 upd = _mm512_div_ps(_mm512_mul_ps(vstep, mi), den);
    _mm512_storeu_ps(p + i, _mm512_sub_ps(_mm512_loadu_ps(p + i), upd));
  }
  if (i < n) adam_generic<float>(n - i, p + i, g + i, m + i, v + i, step, b1, b2, isb, eps);
}
#endif

}  // namespace

template <>
void adam_update<float>(Isa isa, std::size_t n, float* p, const float* g, float* m, float* v,
                        float step, float b1, float b2, float isb, float eps) {
#ifdef ASSOCVAE_X86
  if (isa == Isa::Avx512 && isa_supported(Isa::Avx512))
    return adam_avx512(n, p, g, m, v, step, b1, b2, isb, eps);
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
double bce_logits_grad<float>(Isa, int n, const float* l, const float* x, float* g, float scale) {
  return bce_generic<float>(n, l, x, g, scale);
}

template <>
double bce_logits_grad<double>(Isa, int n, const double* l, const double* x, double* g,
                               double scale) {
  return bce_generic<double>(n, l, x, g, scale);
}

}  // namespace assocvae::vae::simd
