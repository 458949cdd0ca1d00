// Packed GEMM (see gemm.hpp). The driver packs op(B) into NR-wide panels
// and op(A) into MR-high panels (zero-padded), then runs an MR x NR
// micro-kernel over the tiles. The vector micro-kernels are compiled with
// function-level target attributes and chosen by cpuid, so the rest of the
// library keeps the default instruction set. This file includes no Eigen
// (mixing -m flags across Eigen instantiations would break the ODR).
#include "vae/gemm.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define ASSOCVAE_X86 1
#endif

namespace assocvae::vae {

namespace {

constexpr int kKC = 256;  // depth of a packed block
constexpr int kMC = 96;   // rows of a packed A block (multiple of every MR)

// ---------------------------------------------------------------- kernels
// a: kc x MR (MR contiguous per k), b: kc x NR (NR contiguous per k).
// The accumulators start at zero; C is read (acc) only at the end, so the
// result of an element does not depend on whether it sits in a full tile
// (written directly) or an edge tile (written through a temporary).

template <typename T, int MR, int NR>
void kernel_generic(int kc, const T* a, const T* b, int ldb, T* c, int ldc, bool acc) {
  T r[MR][NR] = {};
  for (int p = 0; p < kc; ++p) {
    for (int i = 0; i < MR; ++i) {
      const T ai = a[i];
      for (int j = 0; j < NR; ++j) r[i][j] += ai * b[j];
    }
    a += MR;
    b += ldb;
  }
  for (int i = 0; i < MR; ++i)
    for (int j = 0; j < NR; ++j) c[i * ldc + j] = acc ? c[i * ldc + j] + r[i][j] : r[i][j];
}

#ifdef ASSOCVAE_X86
__attribute__((target("avx2,fma"))) void kernel_avx2(int kc, const float* a, const float* b,
                                                     int ldb, float* c, int ldc, bool acc) {
  constexpr int MR = 6;
  __m256 r00 = _mm256_setzero_ps(), r01 = _mm256_setzero_ps();
  __m256 r10 = _mm256_setzero_ps(), r11 = _mm256_setzero_ps();
  __m256 r20 = _mm256_setzero_ps(), r21 = _mm256_setzero_ps();
  __m256 r30 = _mm256_setzero_ps(), r31 = _mm256_setzero_ps();
  __m256 r40 = _mm256_setzero_ps(), r41 = _mm256_setzero_ps();
  __m256 r50 = _mm256_setzero_ps(), r51 = _mm256_setzero_ps();
  for (int p = 0; p < kc; ++p) {
    const __m256 b0 = _mm256_loadu_ps(b), b1 = _mm256_loadu_ps(b + 8);
    __m256 x;
    x = _mm256_broadcast_ss(a + 0); r00 = _mm256_fmadd_ps(x, b0, r00); r01 = _mm256_fmadd_ps(x, b1, r01);
    x = _mm256_broadcast_ss(a + 1); r10 = _mm256_fmadd_ps(x, b0, r10); r11 = _mm256_fmadd_ps(x, b1, r11);
    x = _mm256_broadcast_ss(a + 2); r20 = _mm256_fmadd_ps(x, b0, r20); r21 = _mm256_fmadd_ps(x, b1, r21);
    x = _mm256_broadcast_ss(a + 3); r30 = _mm256_fmadd_ps(x, b0, r30); r31 = _mm256_fmadd_ps(x, b1, r31);
    x = _mm256_broadcast_ss(a + 4); r40 = _mm256_fmadd_ps(x, b0, r40); r41 = _mm256_fmadd_ps(x, b1, r41);
    x = _mm256_broadcast_ss(a + 5); r50 = _mm256_fmadd_ps(x, b0, r50); r51 = _mm256_fmadd_ps(x, b1, r51);
    a += MR;
    b += ldb;
  }
#define ASSOCVAE_ST8(i, lo, hi)                                        \
  do {                                                                 \
    float* ci = c + (i) * ldc;                                         \
    __m256 l_ = lo, h_ = hi;                                           \
    if (acc) {                                                         \
      l_ = _mm256_add_ps(_mm256_loadu_ps(ci), l_);                     \
      h_ = _mm256_add_ps(_mm256_loadu_ps(ci + 8), h_);                 \
    }                                                                  \
    _mm256_storeu_ps(ci, l_);                                          \
    _mm256_storeu_ps(ci + 8, h_);                                      \
  } while (0)
  ASSOCVAE_ST8(0, r00, r01); ASSOCVAE_ST8(1, r10, r11); ASSOCVAE_ST8(2, r20, r21);
  ASSOCVAE_ST8(3, r30, r31); ASSOCVAE_ST8(4, r40, r41); ASSOCVAE_ST8(5, r50, r51);
#undef ASSOCVAE_ST8
}

__attribute__((target("avx512f"))) void kernel_avx512(int kc, const float* a, const float* b,
                                                      int ldb, float* c, int ldc, bool acc) {
  constexpr int MR = 8;
  __m512 r00 = _mm512_setzero_ps(), r01 = _mm512_setzero_ps();
  __m512 r10 = _mm512_setzero_ps(), r11 = _mm512_setzero_ps();
  __m512 r20 = _mm512_setzero_ps(), r21 = _mm512_setzero_ps();
  __m512 r30 = _mm512_setzero_ps(), r31 = _mm512_setzero_ps();
  __m512 r40 = _mm512_setzero_ps(), r41 = _mm512_setzero_ps();
  __m512 r50 = _mm512_setzero_ps(), r51 = _mm512_setzero_ps();
  __m512 r60 = _mm512_setzero_ps(), r61 = _mm512_setzero_ps();
  __m512 r70 = _mm512_setzero_ps(), r71 = _mm512_setzero_ps();
  for (int p = 0; p < kc; ++p) {
    const __m512 b0 = _mm512_loadu_ps(b), b1 = _mm512_loadu_ps(b + 16);
    __m512 x;
    x = _mm512_set1_ps(a[0]); r00 = _mm512_fmadd_ps(x, b0, r00); r01 = _mm512_fmadd_ps(x, b1, r01);
    x = _mm512_set1_ps(a[1]); r10 = _mm512_fmadd_ps(x, b0, r10); r11 = _mm512_fmadd_ps(x, b1, r11);
    x = _mm512_set1_ps(a[2]); r20 = _mm512_fmadd_ps(x, b0, r20); r21 = _mm512_fmadd_ps(x, b1, r21);
    x = _mm512_set1_ps(a[3]); r30 = _mm512_fmadd_ps(x, b0, r30); r31 = _mm512_fmadd_ps(x, b1, r31);
    x = _mm512_set1_ps(a[4]); r40 = _mm512_fmadd_ps(x, b0, r40); r41 = _mm512_fmadd_ps(x, b1, r41);
    x = _mm512_set1_ps(a[5]); r50 = _mm512_fmadd_ps(x, b0, r50); r51 = _mm512_fmadd_ps(x, b1, r51);
    x = _mm512_set1_ps(a[6]); r60 = _mm512_fmadd_ps(x, b0, r60); r61 = _mm512_fmadd_ps(x, b1, r61);
    x = _mm512_set1_ps(a[7]); r70 = _mm512_fmadd_ps(x, b0, r70); r71 = _mm512_fmadd_ps(x, b1, r71);
    a += MR;
    b += ldb;
  }
#define ASSOCVAE_ST16(i, lo, hi)                                       \
  do {                                                                 \
    float* ci = c + (i) * ldc;                                         \
    __m512 l_ = lo, h_ = hi;                                           \
    if (acc) {                                                         \
      l_ = _mm512_add_ps(_mm512_loadu_ps(ci), l_);                     \
      h_ = _mm512_add_ps(_mm512_loadu_ps(ci + 16), h_);                \
    }                                                                  \
    _mm512_storeu_ps(ci, l_);                                          \
    _mm512_storeu_ps(ci + 16, h_);                                     \
  } while (0)
  ASSOCVAE_ST16(0, r00, r01); ASSOCVAE_ST16(1, r10, r11); ASSOCVAE_ST16(2, r20, r21);
  ASSOCVAE_ST16(3, r30, r31); ASSOCVAE_ST16(4, r40, r41); ASSOCVAE_ST16(5, r50, r51);
  ASSOCVAE_ST16(6, r60, r61); ASSOCVAE_ST16(7, r70, r71);
#undef ASSOCVAE_ST16
}

// C = op(A) B^T with A (m x k, lda) and B (n x k, ldb) both read in place:
// each element is a dot product of two contiguous rows, accumulated 16 lanes
// at a time (masked tail) and reduced at the end, in 4 x 4 tiles. Used for
// products with a transposed weight matrix, which would otherwise be
// re-packed on every call.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
template <int MI, int NJ>
__attribute__((target("avx512f"))) inline void nt_tile(int k, const float* a, int lda, const float* b,
                                                       int ldb, float* c, int ldc, bool acc) {
  __m512 r[MI][NJ];
  for (int i = 0; i < MI; ++i)
    for (int j = 0; j < NJ; ++j) r[i][j] = _mm512_setzero_ps();
  int p = 0;
  for (; p + 16 <= k; p += 16) {
    __m512 av[MI];
    for (int i = 0; i < MI; ++i) av[i] = _mm512_loadu_ps(a + static_cast<std::ptrdiff_t>(i) * lda + p);
    for (int j = 0; j < NJ; ++j) {
      const __m512 bj = _mm512_loadu_ps(b + static_cast<std::ptrdiff_t>(j) * ldb + p);
      for (int i = 0; i < MI; ++i) r[i][j] = _mm512_fmadd_ps(av[i], bj, r[i][j]);
    }
  }
  if (p < k) {
    const __mmask16 msk = static_cast<__mmask16>((1u << (k - p)) - 1u);
    __m512 av[MI], bv[NJ];
    for (int i = 0; i < MI; ++i) av[i] = _mm512_maskz_loadu_ps(msk, a + static_cast<std::ptrdiff_t>(i) * lda + p);
    for (int j = 0; j < NJ; ++j) bv[j] = _mm512_maskz_loadu_ps(msk, b + static_cast<std::ptrdiff_t>(j) * ldb + p);
    for (int i = 0; i < MI; ++i)
      for (int j = 0; j < NJ; ++j) r[i][j] = _mm512_fmadd_ps(av[i], bv[j], r[i][j]);
  }
  for (int i = 0; i < MI; ++i)
    for (int j = 0; j < NJ; ++j) {
      const float v = _mm512_reduce_add_ps(r[i][j]);
      float& dst = c[static_cast<std::ptrdiff_t>(i) * ldc + j];
      dst = acc ? dst + v : v;
    }
}

template <int MI>
__attribute__((target("avx512f"))) inline void nt_row_block(int n, int k, const float* a, int lda,
                                                            const float* b, int ldb, float* c, int ldc,
                                                            bool acc, int j0, int j1) {
  int j = j0;
  for (; j + 4 <= j1; j += 4) nt_tile<MI, 4>(k, a, lda, b + static_cast<std::ptrdiff_t>(j) * ldb, ldb, c + j, ldc, acc);
  for (; j < j1; ++j) nt_tile<MI, 1>(k, a, lda, b + static_cast<std::ptrdiff_t>(j) * ldb, ldb, c + j, ldc, acc);
  (void)n;
}

__attribute__((target("avx512f"))) void gemm_nt_avx512(int m, int n, int k, const float* a, int lda,
                                                       const float* b, int ldb, float* c, int ldc,
                                                       bool acc) {
  // 64 rows of B (~ k * 256 bytes) stay in cache while all rows of A pass.
  for (int j0 = 0; j0 < n; j0 += 64) {
    const int j1 = std::min(n, j0 + 64);
    int i = 0;
    for (; i + 6 <= m; i += 6)
      nt_row_block<6>(n, k, a + static_cast<std::ptrdiff_t>(i) * lda, lda, b, ldb,
                      c + static_cast<std::ptrdiff_t>(i) * ldc, ldc, acc, j0, j1);
    for (; i + 4 <= m; i += 4)
      nt_row_block<4>(n, k, a + static_cast<std::ptrdiff_t>(i) * lda, lda, b, ldb,
                      c + static_cast<std::ptrdiff_t>(i) * ldc, ldc, acc, j0, j1);
    for (; i < m; ++i)
      nt_row_block<1>(n, k, a + static_cast<std::ptrdiff_t>(i) * lda, lda, b, ldb,
                      c + static_cast<std::ptrdiff_t>(i) * ldc, ldc, acc, j0, j1);
  }
}
#pragma GCC diagnostic pop
#endif

// ---------------------------------------------------------------- packing
template <typename T, int MR>
void pack_a(bool trans, const T* a, int lda, int i0, int mc, int p0, int kc, T* dst) {
  for (int ip = 0; ip < mc; ip += MR) {
    const int rows = std::min(MR, mc - ip);
    for (int p = 0; p < kc; ++p) {
      T* d = dst + p * MR;
      if (trans) {
        const T* s = a + static_cast<std::ptrdiff_t>(p0 + p) * lda + i0 + ip;
        for (int r = 0; r < rows; ++r) d[r] = s[r];
      } else {
        const T* s = a + static_cast<std::ptrdiff_t>(i0 + ip) * lda + p0 + p;
        for (int r = 0; r < rows; ++r) d[r] = s[static_cast<std::ptrdiff_t>(r) * lda];
      }
      for (int r = rows; r < MR; ++r) d[r] = T(0);
    }
    dst += static_cast<std::ptrdiff_t>(kc) * MR;
  }
}

template <typename T, int NR>
void pack_b(bool trans, const T* b, int ldb, int n, int p0, int kc, T* dst) {
  for (int jp = 0; jp < n; jp += NR) {
    const int cols = std::min(NR, n - jp);
    for (int p = 0; p < kc; ++p) {
      T* d = dst + p * NR;
      if (!trans) {
        const T* s = b + static_cast<std::ptrdiff_t>(p0 + p) * ldb + jp;
        std::memcpy(d, s, sizeof(T) * cols);
      }
      for (int j = cols; j < NR; ++j) d[j] = T(0);
    }
    if (trans) {
      // op(B)[p][j] = B[j][p]: read each row of B contiguously
      for (int j = 0; j < cols; ++j) {
        const T* s = b + static_cast<std::ptrdiff_t>(jp + j) * ldb + p0;
        for (int p = 0; p < kc; ++p) dst[p * NR + j] = s[p];
      }
    }
    dst += static_cast<std::ptrdiff_t>(kc) * NR;
  }
}

inline int round_up(int x, int r) { return (x + r - 1) / r * r; }

template <typename T, int MR, int NR, typename Kernel>
void gemm_driver(Kernel kernel, bool ta, bool tb, int m, int n, int k, const T* a, int lda,
                 const T* b, int ldb, T* c, int ldc, bool accumulate, T* pack) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0) {
    if (!accumulate)
      for (int i = 0; i < m; ++i) std::fill(c + static_cast<std::ptrdiff_t>(i) * ldc, c + static_cast<std::ptrdiff_t>(i) * ldc + n, T(0));
    return;
  }
  // Non-transposed B is read in place (full NR-wide panels, row stride ldb);
  // only its last, partial panel is packed (zero-padded). Transposed B is
  // packed whole.
  const int n_full = tb ? 0 : n / NR * NR;
  const int n_packed = n - n_full;
  T* pa = pack;
  T* pb = pa + kMC * kKC;
  T* tmp = pb + static_cast<std::ptrdiff_t>(kKC) * round_up(std::max(n_packed, 1), NR);
  for (int p0 = 0; p0 < k; p0 += kKC) {
    const int kc = std::min(kKC, k - p0);
    const bool acc = accumulate || p0 > 0;
    if (n_packed > 0) {
      const T* bsrc = tb ? b : b + n_full;
      pack_b<T, NR>(tb, bsrc, ldb, n_packed, p0, kc, pb);
    }
    for (int i0 = 0; i0 < m; i0 += kMC) {
      const int mc = std::min(kMC, m - i0);
      pack_a<T, MR>(ta, a, lda, i0, mc, p0, kc, pa);
      for (int jp = 0; jp < n; jp += NR) {
        const int cols = std::min(NR, n - jp);
        const T* bp;
        int bld;
        if (jp < n_full) {
          bp = b + static_cast<std::ptrdiff_t>(p0) * ldb + jp;
          bld = ldb;
        } else {
          bp = pb + static_cast<std::ptrdiff_t>((jp - n_full) / NR) * kc * NR;
          bld = NR;
        }
        for (int ip = 0; ip < mc; ip += MR) {
          const int rows = std::min(MR, mc - ip);
          const T* ap = pa + static_cast<std::ptrdiff_t>(ip / MR) * kc * MR;
          T* cij = c + static_cast<std::ptrdiff_t>(i0 + ip) * ldc + jp;
          if (rows == MR && cols == NR) {
            kernel(kc, ap, bp, bld, cij, ldc, acc);
          } else {
            kernel(kc, ap, bp, bld, tmp, NR, false);
            for (int i = 0; i < rows; ++i)
              for (int j = 0; j < cols; ++j) {
                T& dst = cij[static_cast<std::ptrdiff_t>(i) * ldc + j];
                dst = acc ? dst + tmp[i * NR + j] : tmp[i * NR + j];
              }
          }
        }
      }
    }
  }
}

bool cpu_has(Isa isa) {
#ifdef ASSOCVAE_X86
  switch (isa) {
    case Isa::Generic: return true;
    case Isa::Avx2: return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case Isa::Avx512: return __builtin_cpu_supports("avx512f");
  }
  return false;
#else
  return isa == Isa::Generic;
#endif
}

}  // namespace

bool isa_supported(Isa isa) { return cpu_has(isa); }

Isa best_isa() {
  static const Isa best = cpu_has(Isa::Avx512) ? Isa::Avx512
                          : cpu_has(Isa::Avx2) ? Isa::Avx2
                                               : Isa::Generic;
  return best;
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::Generic: return "generic";
    case Isa::Avx2: return "avx2";
    case Isa::Avx512: return "avx512";
  }
  return "?";
}

Isa parse_isa(const std::string& name) {
  if (name == "auto") return best_isa();
  if (name == "generic") return Isa::Generic;
  if (name == "avx2") return Isa::Avx2;
  if (name == "avx512") return Isa::Avx512;
  throw std::invalid_argument("unknown instruction set '" + name +
                              "' (expected auto, generic, avx2 or avx512)");
}

std::size_t gemm_pack_size(int /*max_m*/, int max_n, int /*max_k*/, bool trans_b) {
  const std::size_t nmax =
      trans_b ? static_cast<std::size_t>(round_up(std::max(max_n, 1), kSplitAlign)) : kSplitAlign;
  return static_cast<std::size_t>(kMC) * kKC + static_cast<std::size_t>(kKC) * nmax + 32 * 16;
}

template <>
void gemm<float>(Isa isa, bool ta, bool tb, int m, int n, int k, const float* a, int lda,
                 const float* b, int ldb, float* c, int ldc, bool accumulate, float* pack) {
#ifdef ASSOCVAE_X86
  if (isa == Isa::Avx512 && cpu_has(Isa::Avx512) && !ta && tb && k > 0)
    return gemm_nt_avx512(m, n, k, a, lda, b, ldb, c, ldc, accumulate);
  if (isa == Isa::Avx512 && cpu_has(Isa::Avx512))
    return gemm_driver<float, 8, 32>(kernel_avx512, ta, tb, m, n, k, a, lda, b, ldb, c, ldc,
                                     accumulate, pack);
  if (isa == Isa::Avx2 && cpu_has(Isa::Avx2))
    return gemm_driver<float, 6, 16>(kernel_avx2, ta, tb, m, n, k, a, lda, b, ldb, c, ldc,
                                     accumulate, pack);
#endif
  (void)isa;
  gemm_driver<float, 4, 16>(kernel_generic<float, 4, 16>, ta, tb, m, n, k, a, lda, b, ldb, c,
                            ldc, accumulate, pack);
}

template <>
void gemm<double>(Isa, bool ta, bool tb, int m, int n, int k, const double* a, int lda,
                  const double* b, int ldb, double* c, int ldc, bool accumulate, double* pack) {
  gemm_driver<double, 4, 16>(kernel_generic<double, 4, 16>, ta, tb, m, n, k, a, lda, b, ldb, c,
                             ldc, accumulate, pack);
}

}  // namespace assocvae::vae
