// C = A B^T for the diagonal-covariance E-step, with a run-time choice of an
// AVX2/FMA kernel on x86-64 builds that were not compiled for AVX2 themselves
// (the portable default build): Eigen's GEMM is then limited to SSE2, about a
// quarter of what the CPU can do. Builds with -march=native use Eigen.
//
// Usage: pack B once (PackedBt), then call abt() on any row block of A from
// any thread; the result does not depend on the thread or the block split.
#pragma once

#include <cstddef>
#include <vector>

#include "common/eigen.hpp"

namespace assocvae::gmm {

/// B (n x k, row-major) packed in panels of 8 rows, depth blocks of kKc.
class PackedBt {
 public:
  static constexpr std::ptrdiff_t kKc = 256;
  void pack(CRef<RowMatrixXd> B);
  std::ptrdiff_t rows() const { return n_; }
  std::ptrdiff_t depth() const { return k_; }
  bool enabled() const { return enabled_; }
  const RowMatrixXd& source() const { return *src_; }
  const double* data() const { return buf_.data(); }

 private:
  std::vector<double> buf_;
  std::ptrdiff_t n_ = 0, k_ = 0;
  bool enabled_ = false;
  const RowMatrixXd* src_ = nullptr;
  RowMatrixXd copy_;
};

/// C (m x n) = A (m x k) B^T, C row-major with leading dimension ldc.
void abt(const double* A, std::ptrdiff_t lda, std::ptrdiff_t m, const PackedBt& B, double* C,
         std::ptrdiff_t ldc);

/// True when abt() uses the AVX2/FMA kernel.
bool abt_uses_avx2();

}  // namespace assocvae::gmm
