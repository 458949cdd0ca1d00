// Dense matrix products for the networks: packed, cache-blocked GEMM with
// micro-kernels chosen at run time for the CPU (AVX-512, AVX2/FMA, or
// portable C++), so that the default build needs no -march flag.
//
//   C[M x N] = op(A)[M x K] * op(B)[K x N]        (accumulate = false)
//   C[M x N] += op(A)[M x K] * op(B)[K x N]       (accumulate = true)
//
// All matrices are row-major with leading dimensions lda, ldb, ldc;
// op(A) = A (stored M x K) or A^T (stored K x M) when trans_a, likewise B.
// `pack` is caller-owned scratch of at least gemm_pack_size(...) elements,
// so a call allocates nothing. Each element of C is computed by the same
// sequence of operations whatever the shape of the sub-problem it falls in
// (full or edge tile, position in C), so splitting a product into column or
// row blocks over threads gives bit-identical results.
//
// float uses the vector kernels; double uses the portable kernel only (it
// serves the finite-difference gradient checks).
#pragma once

#include <cstddef>
#include <string>

namespace assocvae::vae {

/// Instruction-set family of the float GEMM micro-kernel (values as
/// assocvae::SimdLevel, common/cpu.hpp).
enum class Isa { Generic = 0, Avx2 = 1, Avx512 = 2 };

/// The best kernel this CPU supports (common/cpu.hpp's probe, capped by
/// ASSOCVAE_ISA).
Isa best_isa();
/// Whether this CPU can run kernels of `isa`.
bool isa_supported(Isa isa);
const char* isa_name(Isa isa);
/// Parse "generic" | "avx2" | "avx512" | "auto" (auto = best_isa()).
Isa parse_isa(const std::string& name);

/// Scratch elements needed by gemm() for products with at most these sizes
/// (trans_b: whether any call has a transposed B, which is packed whole;
/// a non-transposed B is read in place).
std::size_t gemm_pack_size(int max_m, int max_n, int max_k, bool trans_b = true);

template <typename T>
void gemm(Isa isa, bool trans_a, bool trans_b, int m, int n, int k, const T* a, int lda, const T* b,
          int ldb, T* c, int ldc, bool accumulate, T* pack);

/// One Adam step's scalars: p -= step * m / (sqrt(v) * inv_sqrt_bc2 + eps)
/// after m = b1 m + (1-b1) g, v = b2 v + (1-b2) g^2 (see simd::adam_update).
template <typename T>
struct AdamStepT {
  T step, b1, b2, inv_sqrt_bc2, eps;
};
using AdamStep = AdamStepT<float>;

/// G = op(A) B (m x n, depth k), then one Adam step on the parameters p and
/// moments m1, m2, which are laid out like G (row-major, leading dimension
/// ld). For float with the AVX-512 or AVX2 kernels and k <= gemm_adam_max_depth() the
/// update runs in the GEMM's epilogue and g is not written; otherwise G goes
/// to g (same layout) and simd::adam_update runs after. The parameters come
/// out bit-identical either way.
template <typename T>
void gemm_adam(Isa isa, bool trans_a, int m, int n, int k, const T* a, int lda, const T* b, int ldb,
               T* g, T* p, T* m1, T* m2, int ld, const AdamStepT<T>& s, T* pack);
int gemm_adam_max_depth();

/// Column granularity used when splitting a product over threads: a multiple
/// of every kernel's panel width.
constexpr int kSplitAlign = 32;

}  // namespace assocvae::vae
