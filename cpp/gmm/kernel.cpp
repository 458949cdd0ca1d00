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

// MR (<= 6: 12 accumulators) rows of A times one packed 8-wide panel over
// depth kc; acc is MR x 8.
template <int MR>
__attribute__((target("avx2,fma"))) void micro(const double* A, std::ptrdiff_t lda,
                                               const double* Bp, std::ptrdiff_t kc, double* acc) {
  __m256d c0[MR], c1[MR];
  for (int r = 0; r < MR; ++r) {
    c0[r] = _mm256_setzero_pd();
    c1[r] = _mm256_setzero_pd();
  }
  for (std::ptrdiff_t p = 0; p < kc; ++p) {
    const __m256d b0 = _mm256_loadu_pd(Bp + p * 8);
    const __m256d b1 = _mm256_loadu_pd(Bp + p * 8 + 4);
    for (int r = 0; r < MR; ++r) {
      const __m256d a = _mm256_broadcast_sd(A + r * lda + p);
      c0[r] = _mm256_fmadd_pd(a, b0, c0[r]);
      c1[r] = _mm256_fmadd_pd(a, b1, c1[r]);
    }
  }
  for (int r = 0; r < MR; ++r) {
    _mm256_storeu_pd(acc + r * 8, c0[r]);
    _mm256_storeu_pd(acc + r * 8 + 4, c1[r]);
  }
}

template <int MR>
__attribute__((target("avx2,fma"))) void block_rows(const double* A, std::ptrdiff_t lda,
                                                    const PackedBt& B, double* C,
                                                    std::ptrdiff_t ldc) {
  const std::ptrdiff_t n = B.rows(), k = B.depth(), kKc = PackedBt::kKc;
  const std::ptrdiff_t panels = (n + 7) / 8;
  alignas(32) double acc[MR * 8];
  for (std::ptrdiff_t pc = 0; pc < k; pc += kKc) {
    const std::ptrdiff_t kc = std::min(kKc, k - pc);
    const double* base = B.data() + pc * panels * 8;
    for (std::ptrdiff_t jp = 0; jp < panels; ++jp) {
      micro<MR>(A + pc, lda, base + jp * kc * 8, kc, acc);
      const std::ptrdiff_t j0 = jp * 8, w = std::min<std::ptrdiff_t>(8, n - j0);
      for (int r = 0; r < MR; ++r) {
        double* c = C + r * ldc + j0;
        if (pc == 0)
          for (std::ptrdiff_t j = 0; j < w; ++j) c[j] = acc[r * 8 + j];
        else
          for (std::ptrdiff_t j = 0; j < w; ++j) c[j] += acc[r * 8 + j];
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
    std::ptrdiff_t i = 0;
    for (; i + 6 <= m; i += 6) block_rows<6>(A + i * lda, lda, B, C + i * ldc, ldc);
    switch (m - i) {
      case 5: block_rows<5>(A + i * lda, lda, B, C + i * ldc, ldc); break;
      case 4: block_rows<4>(A + i * lda, lda, B, C + i * ldc, ldc); break;
      case 3: block_rows<3>(A + i * lda, lda, B, C + i * ldc, ldc); break;
      case 2: block_rows<2>(A + i * lda, lda, B, C + i * ldc, ldc); break;
      case 1: block_rows<1>(A + i * lda, lda, B, C + i * ldc, ldc); break;
      default: break;
    }
    return;
  }
#endif
  using Stride = Eigen::OuterStride<>;
  Eigen::Map<const RowMatrixXd, 0, Stride> a(A, m, B.depth(), Stride(lda));
  Eigen::Map<RowMatrixXd, 0, Stride> c(C, m, B.rows(), Stride(ldc));
  c.noalias() = a * B.source().transpose();
}

}  // namespace assocvae::gmm
