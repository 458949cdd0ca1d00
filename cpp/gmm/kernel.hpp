// C = A B^T for the diagonal-covariance E-step, with a run-time choice of an
// AVX-512 or AVX2/FMA kernel on x86-64 (function-level target attributes,
// chosen by cpuid): in the portable default build Eigen's GEMM is limited to
// SSE2, a quarter or an eighth of what the CPU can do. Builds compiled for
// AVX2 themselves (-march=native) use the AVX-512 kernel where the CPU has
// it, Eigen otherwise.
//
// Usage: pack B once (PackedBt), then call abt() on any row block of A from
// any thread; the result does not depend on the thread or the block split:
// every element of C is the sum, in depth order, of kc-long FMA chains
// (each started from zero), added to C block after block. The AVX2 and
// AVX-512 kernels therefore give identical results.
//
// Also here, with the same run-time dispatch: abt_sq (the E-step product
// packed straight from X, skipping exact zeros), the vectorised row epilogue
// of the E-step (log-sum-exp and responsibilities), the sparse M-step's
// moment sums and a fast finiteness check.
#pragma once

#include <cstddef>
#include <vector>

#include "common/eigen.hpp"

namespace assocvae::gmm {

/// Kernels for abt(): Eigen's GEMM (whatever the build's flags give), the
/// AVX2/FMA 6 x 8 and the AVX-512 14 x 16 micro-kernels.
enum class AbtIsa { Eigen, Avx2, Avx512 };

/// True when this build and CPU can run `isa`.
bool abt_isa_supported(AbtIsa isa);
/// The kernel abt() uses by default (the fastest supported).
AbtIsa abt_best_isa();
const char* abt_isa_name(AbtIsa isa);
/// Name of the default kernel: "avx512", "avx2" or "eigen".
const char* abt_isa();

/// B (n x k, row-major) packed in panels of NR rows (16 for AVX-512, 8 for
/// AVX2), depth blocks of kKc.
class PackedBt {
 public:
  static constexpr std::ptrdiff_t kKc = 256;
  PackedBt() = default;
  // Not copyable: data() and source() point into the object itself.
  PackedBt(const PackedBt&) = delete;
  PackedBt& operator=(const PackedBt&) = delete;
  /// Pack for `isa` (unsupported: the best supported one).
  void pack(CRef<RowMatrixXd> B, AbtIsa isa);
  void pack(CRef<RowMatrixXd> B) { pack(B, abt_best_isa()); }
  std::ptrdiff_t rows() const { return n_; }
  std::ptrdiff_t depth() const { return k_; }
  AbtIsa isa() const { return isa_; }
  /// Panel width (rows of B per panel); 0 for the Eigen kernel.
  std::ptrdiff_t panel() const { return nr_; }
  bool enabled() const { return isa_ != AbtIsa::Eigen; }
  /// True when every entry of B is finite (zero terms may then be skipped).
  bool finite() const { return finite_; }
  const RowMatrixXd& source() const { return *src_; }
  const double* data() const { return data_; }

 private:
  std::vector<double> buf_;
  const double* data_ = nullptr;  // 64-byte aligned start inside buf_
  std::ptrdiff_t n_ = 0, k_ = 0, nr_ = 0;
  AbtIsa isa_ = AbtIsa::Eigen;
  bool finite_ = false;
  const RowMatrixXd* src_ = nullptr;
  RowMatrixXd copy_;
};

/// C (m x n) = A (m x k) B^T, C row-major with leading dimension ldc.
void abt(const double* A, std::ptrdiff_t lda, std::ptrdiff_t m, const PackedBt& B, double* C,
         std::ptrdiff_t ldc);

/// C (m x (j1 - j0)) = A (m x kd) B[j0:j1, 0:kd]^T: a window of abt()'s
/// product, for triangular and symmetric products (the full-covariance
/// E-step and M-step). j0 must be a multiple of B.panel(). Where B's rows
/// [j0, j1) are zero past depth kd and A is finite, the result has the bits
/// of the same columns of abt() (up to the sign of zeros): every element is
/// the same FMA chains with the zero terms left out. kd = B.depth() gives
/// those columns of abt() exactly. The Eigen kernel multiplies over the whole
/// depth (A must then have B.depth() columns) and blocks the narrower product
/// its own way: the same values to rounding, not the same bits.
void abt_window(const double* A, std::ptrdiff_t lda, std::ptrdiff_t m, const PackedBt& B,
                std::ptrdiff_t j0, std::ptrdiff_t j1, std::ptrdiff_t kd, double* C,
                std::ptrdiff_t ldc);

/// C (m x n) = [X o X, X] B^T for B of depth 2 D and X (m x D, row stride
/// ldx): the diagonal E-step product, with the same results as abt() on the
/// explicit [X o X, X]. The AVX-512 path packs straight from X and skips the
/// depth steps where every row of a micro-tile has x = 0 (exact: those terms
/// are zeros, B being finite), after ordering each row block by the mean
/// index of its non-zeros so that rows with similar zero patterns share
/// tiles (the order changes no result). Other kernels form [X o X, X] in a
/// buffer and call abt().
void abt_sq(const double* X, std::ptrdiff_t ldx, std::ptrdiff_t m, const PackedBt& B, double* C,
            std::ptrdiff_t ldc);

/// True when abt() uses the AVX2/FMA kernel by default.
bool abt_uses_avx2();

/// E-step epilogue on n rows of O (K values each, row stride ldo), in place.
/// With `c` non-null, first o <- -0.5 (o + c_k) - cst - ld_k + lw_k (the
/// diagonal log-densities from the GEMM result). Then lse_i = log sum_k
/// exp(o_ik) (max-shifted) and, by mode: 0 keep o; 1 o - lse; 2 exp(o - lse),
/// values below exp(-690) set to zero. Rows whose maximum is not finite keep
/// lse = max and are normalised like the scalar code does. The AVX-512 path
/// uses its own exp (within 2 ulp; 0 below e^-708) and, in mode 2, forms
/// exp(o - max) / sum, which reuses the exponentials of the sum.
void estep_rows(double* O, std::ptrdiff_t n, std::ptrdiff_t K, std::ptrdiff_t ldo, const double* c,
                const double* ld, const double* lw, double cst, int mode, double* lse);

/// Sparse diagonal M-step sums over n rows of X (w columns each, row
/// stride ldx) and their non-zero responsibilities in CSR form (row i:
/// entries ptr[i] .. ptr[i+1] - 1 of col/val), in row order: for each entry
/// (k, v) of row i, s1[k ls + d] += v x_id and s2[k ls + d] += v x_id^2
/// (ls >= w; best 64-byte aligned sums with ls a multiple of 8).
void accumulate_moments(const double* X, std::ptrdiff_t ldx, std::ptrdiff_t w, std::ptrdiff_t n,
                        const std::ptrdiff_t* ptr, const int* col, const double* val, double* s1,
                        double* s2, std::ptrdiff_t ls);

/// G (n x L doubles, row stride ldg) = the products of n float rows of depth
/// D (rows[i] points at row i) with L <= 8 float vectors, given as Bt (D x 8,
/// row p holding the L vectors' p-th values, the rest zero): the k-means++
/// seeding's distances to its few candidates. Each product is one float FMA
/// chain over the depth (about 1e-6 relative error at D = 1000), whichever
/// kernel runs (AVX2/FMA in tiles of 12 rows, or portable), so results do not
/// depend on the CPU's kernel or on how the rows are split.
void narrow_dots_f32(const float* const* rows, std::ptrdiff_t n, const float* Bt, std::ptrdiff_t D,
                     int L, double* G, std::ptrdiff_t ldg);

/// True when X holds no NaN or Inf. About ten times faster than Eigen's
/// allFinite() on large row-major maps, which it does not vectorise.
bool all_finite(CRef<RowMatrixXd> X);

}  // namespace assocvae::gmm
