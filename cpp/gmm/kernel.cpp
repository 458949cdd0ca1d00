// A B^T kernel with run-time AVX2/FMA dispatch (see kernel.hpp).
#include "gmm/kernel.hpp"

#include <algorithm>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(__AVX2__)
#define ASSOCVAE_GMM_AVX2_DISPATCH 1
#include <immintrin.h>
#endif

namespace assocvae::gmm {

namespace {

#ifdef ASSOCVAE_GMM_AVX2_DISPATCH
bool cpu_has_avx2() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}

// 6 packed rows of A (p-major, 6 per depth step) times one packed 8-wide
// panel of B over depth kc: 12 accumulators; acc is 6 x 8.
__attribute__((target("avx2,fma"))) void micro6(const double* Ap, const double* Bp,
                                                std::ptrdiff_t kc, double* acc) {
  __m256d c0[6], c1[6];
  for (int r = 0; r < 6; ++r) {
    c0[r] = _mm256_setzero_pd();
    c1[r] = _mm256_setzero_pd();
  }
  for (std::ptrdiff_t p = 0; p < kc; ++p) {
    const __m256d b0 = _mm256_loadu_pd(Bp + p * 8);
    const __m256d b1 = _mm256_loadu_pd(Bp + p * 8 + 4);
    for (int r = 0; r < 6; ++r) {
      const __m256d a = _mm256_broadcast_sd(Ap + p * 6 + r);
      c0[r] = _mm256_fmadd_pd(a, b0, c0[r]);
      c1[r] = _mm256_fmadd_pd(a, b1, c1[r]);
    }
  }
  for (int r = 0; r < 6; ++r) {
    _mm256_storeu_pd(acc + r * 8, c0[r]);
    _mm256_storeu_pd(acc + r * 8 + 4, c1[r]);
  }
}

// Loop order (GotoBLAS style): depth block; pack A's m x kc block into 6-row
// micro-panels (L2); then each 8-wide panel of B (kc x 8, L1) against every
// row micro-panel.
__attribute__((target("avx2,fma"))) void abt_avx2(const double* A, std::ptrdiff_t lda,
                                                  std::ptrdiff_t m, const PackedBt& B, double* C,
                                                  std::ptrdiff_t ldc) {
  const std::ptrdiff_t n = B.rows(), k = B.depth(), kKc = PackedBt::kKc;
  const std::ptrdiff_t panels = (n + 7) / 8;
  const std::ptrdiff_t tiles = (m + 5) / 6;
  thread_local std::vector<double> ap;
  if (static_cast<std::ptrdiff_t>(ap.size()) < tiles * 6 * kKc)
    ap.resize(static_cast<std::size_t>(tiles * 6 * kKc));
  alignas(32) double acc[48];
  for (std::ptrdiff_t pc = 0; pc < k; pc += kKc) {
    const std::ptrdiff_t kc = std::min(kKc, k - pc);
    for (std::ptrdiff_t t = 0; t < tiles; ++t) {
      double* dst = ap.data() + t * 6 * kc;
      for (int r = 0; r < 6; ++r) {
        const std::ptrdiff_t i = t * 6 + r;
        if (i < m) {
          const double* src = A + i * lda + pc;
          for (std::ptrdiff_t p = 0; p < kc; ++p) dst[p * 6 + r] = src[p];
        } else {
          for (std::ptrdiff_t p = 0; p < kc; ++p) dst[p * 6 + r] = 0.0;
        }
      }
    }
    const double* base = B.data() + pc * panels * 8;
    for (std::ptrdiff_t jp = 0; jp < panels; ++jp) {
      const double* Bp = base + jp * kc * 8;
      const std::ptrdiff_t j0 = jp * 8, w = std::min<std::ptrdiff_t>(8, n - j0);
      for (std::ptrdiff_t t = 0; t < tiles; ++t) {
        micro6(ap.data() + t * 6 * kc, Bp, kc, acc);
        const int rows = static_cast<int>(std::min<std::ptrdiff_t>(6, m - t * 6));
        for (int r = 0; r < rows; ++r) {
          double* c = C + (t * 6 + r) * ldc + j0;
          if (pc == 0)
            for (std::ptrdiff_t j = 0; j < w; ++j) c[j] = acc[r * 8 + j];
          else
            for (std::ptrdiff_t j = 0; j < w; ++j) c[j] += acc[r * 8 + j];
        }
      }
    }
  }
}
#endif

}  // namespace

bool abt_uses_avx2() {
#ifdef ASSOCVAE_GMM_AVX2_DISPATCH
  return cpu_has_avx2();
#else
  return false;
#endif
}

void PackedBt::pack(CRef<RowMatrixXd> B) {
  n_ = B.rows();
  k_ = B.cols();
  enabled_ = abt_uses_avx2();
  copy_ = B;
  src_ = &copy_;
  if (!enabled_) return;
  // Layout: depth block pc, panel jp, depth p, lane 0..7 (rows of B).
  const std::ptrdiff_t panels = (n_ + 7) / 8;
  buf_.assign(static_cast<std::size_t>(panels * 8 * k_), 0.0);
  for (std::ptrdiff_t pc = 0; pc < k_; pc += kKc) {
    const std::ptrdiff_t kc = std::min(kKc, k_ - pc);
    double* base = buf_.data() + pc * panels * 8;
    for (std::ptrdiff_t jp = 0; jp < panels; ++jp)
      for (std::ptrdiff_t p = 0; p < kc; ++p)
        for (std::ptrdiff_t l = 0; l < 8; ++l) {
          const std::ptrdiff_t j = jp * 8 + l;
          base[(jp * kc + p) * 8 + l] = j < n_ ? B(j, pc + p) : 0.0;
        }
  }
}

void abt(const double* A, std::ptrdiff_t lda, std::ptrdiff_t m, const PackedBt& B, double* C,
         std::ptrdiff_t ldc) {
#ifdef ASSOCVAE_GMM_AVX2_DISPATCH
  if (B.enabled()) {
    abt_avx2(A, lda, m, B, C, ldc);
    return;
  }
#endif
  using Stride = Eigen::OuterStride<>;
  Eigen::Map<const RowMatrixXd, 0, Stride> a(A, m, B.depth(), Stride(lda));
  Eigen::Map<RowMatrixXd, 0, Stride> c(C, m, B.rows(), Stride(ldc));
  c.noalias() = a * B.source().transpose();
}

}  // namespace assocvae::gmm
