#include "vae/simd.hpp"

#include <cmath>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define ASSOCVAE_X86 1
#include "common/lanes.hpp"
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
// The vector kernels, one body (simd_lanes.inc) per instruction set.
#define ASSOCVAE_LANES_BODY "vae/simd_lanes.inc"
#define ASSOCVAE_LANES_512 lanes::F32x16
#define ASSOCVAE_LANES_256 lanes::F32x8
#include "common/lanes_each_isa.hpp"
#endif

}  // namespace

template <>
void adam_update<float>(Isa isa, std::size_t n, float* p, const float* g, float* m, float* v,
                        float step, float b1, float b2, float isb, float eps) {
#ifdef ASSOCVAE_X86
  if (isa == Isa::Avx512 && isa_supported(Isa::Avx512))
    return avx512::adam(n, p, g, m, v, step, b1, b2, isb, eps);
  if (isa == Isa::Avx2 && isa_supported(Isa::Avx2))
    return avx2::adam(n, p, g, m, v, step, b1, b2, isb, eps);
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
  if (isa == Isa::Avx512 && isa_supported(Isa::Avx512)) return avx512::bce(n, l, x, g, scale);
  if (isa == Isa::Avx2 && isa_supported(Isa::Avx2)) return avx2::bce(n, l, x, g, scale);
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
  if (isa == Isa::Avx512 && isa_supported(Isa::Avx512)) return avx512::bias_sigmoid(n, y, b, out);
  if (isa == Isa::Avx2 && isa_supported(Isa::Avx2)) return avx2::bias_sigmoid(n, y, b, out);
#endif
  (void)isa;
  for (int j = 0; j < n; ++j) {
    const float v = b ? y[j] + b[j] : y[j];
    const float e = std::exp(-std::abs(v));
    out[j] = v >= 0.0f ? 1.0f / (1.0f + e) : e / (1.0f + e);
  }
}

}  // namespace assocvae::vae::simd
