// A B^T kernels with run-time AVX-512 / AVX2 dispatch, and the E-step row
// epilogue (see kernel.hpp).
#include "gmm/kernel.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "common/cpu.hpp"
#include "common/error.hpp"

// ASSOCVAE_GMM_NO_DISPATCH (a compile definition) leaves only the portable
// code, e.g. to test it on a CPU that has AVX-512.
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && \
    !defined(ASSOCVAE_GMM_NO_DISPATCH)
#define ASSOCVAE_GMM_X86_DISPATCH 1
#include <immintrin.h>

#include "common/lanes.hpp"
#if !defined(__AVX2__)
// Builds compiled for AVX2 use Eigen rather than the AVX2 kernel (the
// AVX-512 kernel is still chosen where the CPU has it).
#define ASSOCVAE_GMM_AVX2_DISPATCH 1
#endif
#endif

namespace assocvae::gmm {

namespace {

constexpr std::ptrdiff_t kKc = PackedBt::kKc;

/// Packed A blocks hold at most this many rows (a multiple of both MR, 6
/// and 14): an A block of kMc x kKc doubles (672 KiB) stays in L2.
constexpr std::ptrdiff_t kMc = 336;

/// 64-byte aligned view into a vector of doubles holding at least n values.
double* aligned_buffer(std::vector<double>& v, std::ptrdiff_t n) {
  const auto need = static_cast<std::size_t>(n) + 8;
  if (v.size() < need) v.resize(need);
  auto p = reinterpret_cast<std::uintptr_t>(v.data());
  p = (p + 63) & ~static_cast<std::uintptr_t>(63);
  return reinterpret_cast<double*>(p);
}

bool cpu_has_avx512() {
#ifdef ASSOCVAE_GMM_X86_DISPATCH
  return cpu_supports(SimdLevel::Avx512);
#else
  return false;
#endif
}

bool cpu_has_avx2() {
#ifdef ASSOCVAE_GMM_AVX2_DISPATCH
  return cpu_supports(SimdLevel::Avx2);
#else
  return false;
#endif
}

/// Rows of X prefetched ahead in the sparse M-step (each row's piece is a
/// short run; the hardware prefetcher would only follow it once started).
constexpr std::ptrdiff_t kPrefetchRows = 2;

inline void prefetch_row(const double* x, std::ptrdiff_t D) {
  for (std::ptrdiff_t d = 0; d < D; d += 8) __builtin_prefetch(x + d);
}

/// Pack rows [i0, i0 + mc) and depth [pc, pc + kc) of A into MR-row
/// micro-panels (depth-major, MR values per depth step), zero rows past m.
template <int MR>
void pack_a(const double* A, std::ptrdiff_t lda, std::ptrdiff_t m, std::ptrdiff_t i0,
            std::ptrdiff_t mc, std::ptrdiff_t pc, std::ptrdiff_t kc, double* dst) {
  for (std::ptrdiff_t t = 0; t * MR < mc; ++t) {
    double* d = dst + t * MR * kc;
    for (int r = 0; r < MR; ++r) {
      const std::ptrdiff_t i = i0 + t * MR + r;
      if (i < m) {
        const double* src = A + i * lda + pc;
        for (std::ptrdiff_t p = 0; p < kc; ++p) d[p * MR + r] = src[p];
      } else {
        for (std::ptrdiff_t p = 0; p < kc; ++p) d[p * MR + r] = 0.0;
      }
    }
  }
}

#ifdef ASSOCVAE_GMM_AVX2_DISPATCH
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

// Loop order (GotoBLAS style): depth block; pack A's mc x kc block into
// 6-row micro-panels (L2); then each 8-wide panel of B (kc x 8, L1) against
// every row micro-panel. Only B's rows [j0, j1) (j0 a multiple of 8) and
// depth [0, kd) are used; C's column 0 is B's row j0 (see abt_window).
__attribute__((target("avx2,fma"))) void abt_avx2(const double* A, std::ptrdiff_t lda,
                                                  std::ptrdiff_t m, const PackedBt& B,
                                                  std::ptrdiff_t j0, std::ptrdiff_t j1,
                                                  std::ptrdiff_t kd, double* C,
                                                  std::ptrdiff_t ldc) {
  const std::ptrdiff_t n = B.rows(), k = B.depth();
  static_assert(kMc % 6 == 0, "A blocks hold whole micro-panels");
  const std::ptrdiff_t panels = (n + 7) / 8;
  thread_local std::vector<double> ap_buf;
  double* ap = aligned_buffer(ap_buf, kMc * kKc);
  alignas(32) double acc[48];
  for (std::ptrdiff_t pc = 0; pc < kd; pc += kKc) {
    const std::ptrdiff_t kb = std::min(kKc, k - pc);  // the packed block's depth
    const std::ptrdiff_t kc = std::min(kb, kd - pc);  // the depth used of it
    const double* base = B.data() + pc * panels * 8;
    for (std::ptrdiff_t i0 = 0; i0 < m; i0 += kMc) {
      const std::ptrdiff_t mc = std::min(kMc, m - i0);
      const std::ptrdiff_t tiles = (mc + 5) / 6;
      pack_a<6>(A, lda, m, i0, mc, pc, kc, ap);
      for (std::ptrdiff_t jp = j0 / 8; jp * 8 < j1; ++jp) {
        const double* Bp = base + jp * kb * 8;
        const std::ptrdiff_t c0 = jp * 8 - j0, w = std::min<std::ptrdiff_t>(8, j1 - jp * 8);
        for (std::ptrdiff_t t = 0; t < tiles; ++t) {
          micro6(ap + t * 6 * kc, Bp, kc, acc);
          const int rows = static_cast<int>(std::min<std::ptrdiff_t>(6, mc - t * 6));
          for (int r = 0; r < rows; ++r) {
            double* c = C + (i0 + t * 6 + r) * ldc + c0;
            if (pc == 0)
              for (std::ptrdiff_t j = 0; j < w; ++j) c[j] = acc[r * 8 + j];
            else
              for (std::ptrdiff_t j = 0; j < w; ++j) c[j] += acc[r * 8 + j];
          }
        }
      }
    }
  }
}
#endif

#ifdef ASSOCVAE_GMM_X86_DISPATCH
// GCC 12 reports its own _mm512_undefined_pd() placeholders inside the
// AVX-512 intrinsics as "maybe uninitialized"; the warning is spurious.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

constexpr int kMr512 = 14;  // rows of A per micro-tile (24 accumulators)

// The first `rows` rows of a 16-wide tile (accumulators c0 | c1) into C at
// row(r), lanes masked by m0/m1; with `add` added to what C holds.
template <int MR, typename RowPtr>
__attribute__((target("avx512f"))) inline void store_tile16(const __m512d* c0, const __m512d* c1,
                                                            int rows, __mmask8 m0, __mmask8 m1,
                                                            bool add, RowPtr row) {
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r) {
    if (r >= rows) break;
    double* c = row(r);
    __m512d v0 = c0[r], v1 = c1[r];
    if (add) {
      v0 = _mm512_add_pd(_mm512_maskz_loadu_pd(m0, c), v0);
      v1 = _mm512_add_pd(_mm512_maskz_loadu_pd(m1, c + 8), v1);
    }
    _mm512_mask_storeu_pd(c, m0, v0);
    _mm512_mask_storeu_pd(c + 8, m1, v1);
  }
}

// MR packed rows of A (depth-major, MR per step) times one packed 16-wide
// panel of B over depth kc, 2 MR accumulators. The first `rows` rows are
// written to C (row stride ldc), lanes masked by m0/m1; with `add` the
// result is added to C (C + acc), otherwise stored.
template <int MR>
__attribute__((target("avx512f"))) void micro16(const double* __restrict Ap,
                                                const double* __restrict Bp, std::ptrdiff_t kc,
                                                double* C, std::ptrdiff_t ldc, int rows,
                                                __mmask8 m0, __mmask8 m1, bool add) {
  __m512d c0[MR], c1[MR];
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r) {
    c0[r] = _mm512_setzero_pd();
    c1[r] = _mm512_setzero_pd();
  }
  for (std::ptrdiff_t p = 0; p < kc; ++p) {
    const __m512d b0 = _mm512_load_pd(Bp);
    const __m512d b1 = _mm512_load_pd(Bp + 8);
#pragma GCC unroll 16
    for (int r = 0; r < MR; ++r) {
      const __m512d a = _mm512_set1_pd(Ap[r]);
      c0[r] = _mm512_fmadd_pd(a, b0, c0[r]);
      c1[r] = _mm512_fmadd_pd(a, b1, c1[r]);
    }
    Ap += MR;
    Bp += 16;
  }
  store_tile16<MR>(c0, c1, rows, m0, m1, add, [&](int r) { return C + r * ldc; });
}

// Loop order as abt_avx2: depth block (kc <= kKc); A block of up to kMc
// rows packed into MR-row micro-panels (L2); each 16-wide panel of B
// (kc x 16 doubles, 32 KiB at kc = 256, L1) against every micro-panel.
// The window [j0, j1) x [0, kd) as abt_avx2's, j0 a multiple of 16.
__attribute__((target("avx512f"))) void abt_avx512(const double* A, std::ptrdiff_t lda,
                                                   std::ptrdiff_t m, const PackedBt& B,
                                                   std::ptrdiff_t j0, std::ptrdiff_t j1,
                                                   std::ptrdiff_t kd, double* C,
                                                   std::ptrdiff_t ldc) {
  constexpr int MR = kMr512;
  const std::ptrdiff_t n = B.rows(), k = B.depth();
  const std::ptrdiff_t panels = (n + 15) / 16;
  thread_local std::vector<double> ap_buf;
  double* ap = aligned_buffer(ap_buf, kMc * kKc);
  for (std::ptrdiff_t pc = 0; pc < kd; pc += kKc) {
    const std::ptrdiff_t kb = std::min(kKc, k - pc);
    const std::ptrdiff_t kc = std::min(kb, kd - pc);
    const double* base = B.data() + pc * panels * 16;
    for (std::ptrdiff_t i0 = 0; i0 < m; i0 += kMc) {
      const std::ptrdiff_t mc = std::min(kMc, m - i0);
      const std::ptrdiff_t tiles = (mc + MR - 1) / MR;
      pack_a<MR>(A, lda, m, i0, mc, pc, kc, ap);
      for (std::ptrdiff_t jp = j0 / 16; jp * 16 < j1; ++jp) {
        const double* Bp = base + jp * kb * 16;
        const std::ptrdiff_t c0 = jp * 16 - j0, w = std::min<std::ptrdiff_t>(16, j1 - jp * 16);
        const auto m0 = static_cast<__mmask8>(w >= 8 ? 0xFF : (1u << w) - 1u);
        const auto m1 = static_cast<__mmask8>(w >= 16 ? 0xFF : w <= 8 ? 0u : (1u << (w - 8)) - 1u);
        for (std::ptrdiff_t t = 0; t < tiles; ++t) {
          const int rows = static_cast<int>(std::min<std::ptrdiff_t>(MR, mc - t * MR));
          micro16<MR>(ap + t * MR * kc, Bp, kc, C + (i0 + t * MR) * ldc + c0, ldc, rows, m0, m1,
                      pc > 0);
        }
      }
    }
  }
}

// e^r for |r| <= ln2 / 2 by its degree-13 Taylor polynomial: the
// coefficients, highest degree first (Horner), shared by the vector exps.
constexpr double kExpTaylor13[] = {1.0 / 6227020800.0,
                                   1.0 / 479001600.0,
                                   1.0 / 39916800.0,
                                   1.0 / 3628800.0,
                                   1.0 / 362880.0,
                                   1.0 / 40320.0,
                                   1.0 / 5040.0,
                                   1.0 / 720.0,
                                   1.0 / 120.0,
                                   1.0 / 24.0,
                                   1.0 / 6.0,
                                   0.5,
                                   1.0,
                                   1.0};

// The E-step row epilogue, one body (estep_lanes.inc) per instruction set.
#define ASSOCVAE_LANES_BODY "gmm/estep_lanes.inc"
#define ASSOCVAE_LANES_512 lanes::F64x8
#define ASSOCVAE_LANES_256 lanes::F64x4
#include "common/lanes_each_isa.hpp"

// accumulate_moments on 4 lanes, multiplies and adds unfused as in the
// portable loop (the same sums).
__attribute__((target("avx2"))) void accumulate_moments_avx2(const double* X, std::ptrdiff_t ldx,
                                                             std::ptrdiff_t w, std::ptrdiff_t n,
                                                             const std::ptrdiff_t* ptr,
                                                             const int* col, const double* val,
                                                             double* s1, double* s2,
                                                             std::ptrdiff_t ls) {
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    if (i + kPrefetchRows < n) prefetch_row(X + (i + kPrefetchRows) * ldx, w);
    const double* x = X + i * ldx;
    for (std::ptrdiff_t e = ptr[i]; e < ptr[i + 1]; ++e) {
      const __m256d v = _mm256_set1_pd(val[e]);
      double* a = s1 + static_cast<std::ptrdiff_t>(col[e]) * ls;
      double* b = s2 + static_cast<std::ptrdiff_t>(col[e]) * ls;
      std::ptrdiff_t d = 0;
      for (; d + 4 <= w; d += 4) {  // plain loads and stores (masked ones are slow on some CPUs)
        const __m256d xv = _mm256_loadu_pd(x + d);
        _mm256_storeu_pd(a + d, _mm256_add_pd(_mm256_loadu_pd(a + d), _mm256_mul_pd(v, xv)));
        _mm256_storeu_pd(
            b + d, _mm256_add_pd(_mm256_loadu_pd(b + d), _mm256_mul_pd(v, _mm256_mul_pd(xv, xv))));
      }
      for (; d < w; ++d) {
        a[d] += val[e] * x[d];
        b[d] += val[e] * (x[d] * x[d]);
      }
    }
  }
}

__attribute__((target("avx512f"))) void accumulate_moments_avx512(
    const double* X, std::ptrdiff_t ldx, std::ptrdiff_t w, std::ptrdiff_t n,
    const std::ptrdiff_t* ptr, const int* col, const double* val, double* s1, double* s2,
    std::ptrdiff_t ls) {
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    if (i + kPrefetchRows < n) prefetch_row(X + (i + kPrefetchRows) * ldx, w);
    const double* x = X + i * ldx;
    for (std::ptrdiff_t e = ptr[i]; e < ptr[i + 1]; ++e) {
      const __m512d v = _mm512_set1_pd(val[e]);
      double* a = s1 + static_cast<std::ptrdiff_t>(col[e]) * ls;
      double* b = s2 + static_cast<std::ptrdiff_t>(col[e]) * ls;
      for (std::ptrdiff_t d = 0; d < w; d += 8) {
        const __mmask8 msk = lanes::F64x8::first(w - d);
        const __m512d xv = _mm512_maskz_loadu_pd(msk, x + d);
        _mm512_mask_storeu_pd(
            a + d, msk, _mm512_add_pd(_mm512_maskz_loadu_pd(msk, a + d), _mm512_mul_pd(v, xv)));
        _mm512_mask_storeu_pd(b + d, msk,
                              _mm512_add_pd(_mm512_maskz_loadu_pd(msk, b + d),
                                            _mm512_mul_pd(v, _mm512_mul_pd(xv, xv))));
      }
    }
  }
}

// As micro16, over the na depth steps of the packed tile: step j uses the
// B row at offset idx[j] in the panel; tile row r goes to C row crow[r]
// (columns j0 ..).
template <int MR>
__attribute__((target("avx512f"))) void micro16_sparse(const double* __restrict Ap,
                                                       const double* __restrict Bp,
                                                       const std::int32_t* idx, std::ptrdiff_t na,
                                                       double* const* crow, std::ptrdiff_t j0,
                                                       int rows, __mmask8 m0, __mmask8 m1,
                                                       bool add) {
  __m512d c0[MR], c1[MR];
#pragma GCC unroll 16
  for (int r = 0; r < MR; ++r) {
    c0[r] = _mm512_setzero_pd();
    c1[r] = _mm512_setzero_pd();
  }
  for (std::ptrdiff_t j = 0; j < na; ++j) {
    const double* b = Bp + idx[j];
    const __m512d b0 = _mm512_load_pd(b);
    const __m512d b1 = _mm512_load_pd(b + 8);
#pragma GCC unroll 16
    for (int r = 0; r < MR; ++r) {
      const __m512d a = _mm512_set1_pd(Ap[r]);
      c0[r] = _mm512_fmadd_pd(a, b0, c0[r]);
      c1[r] = _mm512_fmadd_pd(a, b1, c1[r]);
    }
    Ap += MR;
  }
  store_tile16<MR>(c0, c1, rows, m0, m1, add, [&](int r) { return crow[r] + j0; });
}

// abt_sq (see kernel.hpp). Per A block of up to kMc rows: a bit mask of the
// non-zero x of every row (64 features per word) and its mean non-zero
// index; rows ordered by that index; per micro-tile, the OR of its rows'
// masks. Per depth block, each tile packs only its active depth steps
// (x^2 for depth q < D, x for q >= D, feature q mod D) with their B offsets.
__attribute__((target("avx512f"))) void abt_sq_avx512(const double* X, std::ptrdiff_t ldx,
                                                      std::ptrdiff_t m, const PackedBt& B,
                                                      double* C, std::ptrdiff_t ldc) {
  constexpr int MR = kMr512;
  const std::ptrdiff_t n = B.rows(), k = B.depth(), D = k / 2;
  const std::ptrdiff_t panels = (n + 15) / 16;
  const std::ptrdiff_t words = (D + 63) / 64;
  constexpr std::ptrdiff_t kTiles = kMc / MR;
  thread_local std::vector<double> ap_buf;
  thread_local std::vector<std::int32_t> idx;
  thread_local std::vector<std::uint64_t> row_mask, tile_mask;
  thread_local std::vector<double> key;
  thread_local std::vector<std::ptrdiff_t> order;
  double* ap = aligned_buffer(ap_buf, kMc * kKc);
  idx.resize(static_cast<std::size_t>(kTiles * kKc));
  row_mask.resize(static_cast<std::size_t>(kMc * words));
  tile_mask.resize(static_cast<std::size_t>(kTiles * words));
  key.resize(kMc);
  order.resize(kMc);
  std::ptrdiff_t na[kTiles];
  double* crow[kMc];
  const __m512d zero = _mm512_setzero_pd();
  const __m512d lane = _mm512_set_pd(7, 6, 5, 4, 3, 2, 1, 0);
  for (std::ptrdiff_t i0 = 0; i0 < m; i0 += kMc) {
    const std::ptrdiff_t mc = std::min(kMc, m - i0);
    const std::ptrdiff_t tiles = (mc + MR - 1) / MR;
    for (std::ptrdiff_t r = 0; r < mc; ++r) {
      const double* x = X + (i0 + r) * ldx;
      std::uint64_t* w = row_mask.data() + r * words;
      __m512d isum = zero;
      std::ptrdiff_t cnt = 0;
      for (std::ptrdiff_t q = 0; q < words; ++q) w[q] = 0;
      for (std::ptrdiff_t d = 0; d < D; d += 8) {
        const __mmask8 msk = lanes::F64x8::first(D - d);
        const __mmask8 nz =
            _mm512_mask_cmp_pd_mask(msk, _mm512_maskz_loadu_pd(msk, x + d), zero, _CMP_NEQ_UQ);
        w[d / 64] |= static_cast<std::uint64_t>(nz) << (d % 64);
        isum = _mm512_mask_add_pd(isum, nz, isum,
                                  _mm512_add_pd(lane, _mm512_set1_pd(static_cast<double>(d))));
        cnt += __builtin_popcount(nz);
      }
      key[r] = cnt ? _mm512_reduce_add_pd(isum) / static_cast<double>(cnt) : -1.0;
      order[r] = r;
    }
    std::stable_sort(order.begin(), order.begin() + mc,
                     [&](std::ptrdiff_t a, std::ptrdiff_t b) { return key[a] < key[b]; });
    for (std::ptrdiff_t r = 0; r < mc; ++r) crow[r] = C + (i0 + order[r]) * ldc;
    for (std::ptrdiff_t t = 0; t < tiles; ++t) {
      std::uint64_t* tm = tile_mask.data() + t * words;
      for (std::ptrdiff_t q = 0; q < words; ++q) tm[q] = 0;
      for (std::ptrdiff_t r = t * MR; r < std::min(mc, (t + 1) * MR); ++r) {
        const std::uint64_t* w = row_mask.data() + order[r] * words;
        for (std::ptrdiff_t q = 0; q < words; ++q) tm[q] |= w[q];
      }
    }
    for (std::ptrdiff_t pc = 0; pc < k; pc += kKc) {
      const std::ptrdiff_t kc = std::min(kKc, k - pc);
      for (std::ptrdiff_t t = 0; t < tiles; ++t) {
        const std::uint64_t* tm = tile_mask.data() + t * words;
        const double* src[MR];
        for (int r = 0; r < MR; ++r) {
          const std::ptrdiff_t row = t * MR + r;
          src[r] = row < mc ? X + (i0 + order[row]) * ldx : nullptr;
        }
        double* dst = ap + t * MR * kKc;
        std::int32_t* ix = idx.data() + t * kKc;
        std::ptrdiff_t cntq = 0;
        // Depth q in [pc, pc + kc): feature d = q (x^2) below D, q - D above.
        for (int half = 0; half < 2; ++half) {
          const std::ptrdiff_t q0 = std::max(pc, half * D), q1 = std::min(pc + kc, (half + 1) * D);
          for (std::ptrdiff_t q = q0; q < q1;) {
            const std::ptrdiff_t d = q - half * D;
            std::uint64_t bits = tm[d / 64] >> (d % 64);
            if (!bits) {
              q += 64 - d % 64;
              continue;
            }
            const int skip = __builtin_ctzll(bits);
            q += skip;
            if (q >= q1) break;
            const std::ptrdiff_t dd = d + skip;
            for (int r = 0; r < MR; ++r) {
              const double v = src[r] ? src[r][dd] : 0.0;
              dst[cntq * MR + r] = half == 0 ? v * v : v;
            }
            ix[cntq++] = static_cast<std::int32_t>((q - pc) * 16);
            ++q;
          }
        }
        na[t] = cntq;
      }
      const double* base = B.data() + pc * panels * 16;
      for (std::ptrdiff_t jp = 0; jp < panels; ++jp) {
        const double* Bp = base + jp * kc * 16;
        const std::ptrdiff_t j0 = jp * 16, w = std::min<std::ptrdiff_t>(16, n - j0);
        const auto m0 = static_cast<__mmask8>(w >= 8 ? 0xFF : (1u << w) - 1u);
        const auto m1 = static_cast<__mmask8>(w >= 16 ? 0xFF : w <= 8 ? 0u : (1u << (w - 8)) - 1u);
        for (std::ptrdiff_t t = 0; t < tiles; ++t) {
          const int rows = static_cast<int>(std::min<std::ptrdiff_t>(MR, mc - t * MR));
          micro16_sparse<MR>(ap + t * MR * kKc, Bp, idx.data() + t * kKc, na[t], crow + t * MR, j0,
                             rows, m0, m1, pc > 0);
        }
      }
    }
  }
}
#pragma GCC diagnostic pop
#endif

}  // namespace

bool abt_isa_supported(AbtIsa isa) {
  switch (isa) {
    case AbtIsa::Eigen:
      return true;
    case AbtIsa::Avx2:
      return cpu_has_avx2();
    case AbtIsa::Avx512:
      return cpu_has_avx512();
  }
  return false;
}

AbtIsa abt_best_isa() {
  return cpu_has_avx512() ? AbtIsa::Avx512 : cpu_has_avx2() ? AbtIsa::Avx2 : AbtIsa::Eigen;
}

const char* abt_isa_name(AbtIsa isa) {
  switch (isa) {
    case AbtIsa::Eigen:
      return "eigen";
    case AbtIsa::Avx2:
      return "avx2";
    case AbtIsa::Avx512:
      return "avx512";
  }
  return "?";
}

const char* abt_isa() { return abt_isa_name(abt_best_isa()); }

bool abt_uses_avx2() { return abt_best_isa() == AbtIsa::Avx2; }

void PackedBt::pack(CRef<RowMatrixXd> B, AbtIsa isa) {
  n_ = B.rows();
  k_ = B.cols();
  isa_ = abt_isa_supported(isa) ? isa : abt_best_isa();
  copy_ = B;
  src_ = &copy_;
  finite_ = all_finite(copy_);
  nr_ = isa_ == AbtIsa::Avx512 ? 16 : isa_ == AbtIsa::Avx2 ? 8 : 0;
  if (nr_ == 0) {
    data_ = nullptr;
    return;
  }
  // Layout: depth block pc, panel jp, depth p, lane 0..nr-1 (rows of B),
  // zero lanes past n.
  const std::ptrdiff_t nr = nr_, panels = (n_ + nr - 1) / nr;
  double* buf = aligned_buffer(buf_, panels * nr * k_);
  data_ = buf;
  for (std::ptrdiff_t pc = 0; pc < k_; pc += kKc) {
    const std::ptrdiff_t kc = std::min(kKc, k_ - pc);
    double* base = buf + pc * panels * nr;
    for (std::ptrdiff_t jp = 0; jp < panels; ++jp)
      for (std::ptrdiff_t p = 0; p < kc; ++p)
        for (std::ptrdiff_t l = 0; l < nr; ++l) {
          const std::ptrdiff_t j = jp * nr + l;
          base[(jp * kc + p) * nr + l] = j < n_ ? copy_(j, pc + p) : 0.0;
        }
  }
}

void abt(const double* A, std::ptrdiff_t lda, std::ptrdiff_t m, const PackedBt& B, double* C,
         std::ptrdiff_t ldc) {
  abt_window(A, lda, m, B, 0, B.rows(), B.depth(), C, ldc);
}

void abt_window(const double* A, std::ptrdiff_t lda, std::ptrdiff_t m, const PackedBt& B,
                std::ptrdiff_t j0, std::ptrdiff_t j1, std::ptrdiff_t kd, double* C,
                std::ptrdiff_t ldc) {
  ASSOCVAE_CHECK(0 <= j0 && j0 <= j1 && j1 <= B.rows() && 0 <= kd && kd <= B.depth() &&
                     (B.panel() == 0 || j0 % B.panel() == 0),
                 "abt_window: rows [", j0, ", ", j1, ") and depth ", kd, " outside B (", B.rows(),
                 " x ", B.depth(), ", panels of ", B.panel(), ")");
  if (m <= 0 || j1 <= j0) return;
#ifdef ASSOCVAE_GMM_X86_DISPATCH
  if (B.isa() == AbtIsa::Avx512 && kd > 0) {
    abt_avx512(A, lda, m, B, j0, j1, kd, C, ldc);
    return;
  }
#endif
#ifdef ASSOCVAE_GMM_AVX2_DISPATCH
  if (B.isa() == AbtIsa::Avx2 && kd > 0) {
    abt_avx2(A, lda, m, B, j0, j1, kd, C, ldc);
    return;
  }
#endif
  // Eigen: the whole depth (its blocking would change with kd).
  using Stride = Eigen::OuterStride<>;
  Eigen::Map<const RowMatrixXd, 0, Stride> a(A, m, B.depth(), Stride(lda));
  Eigen::Map<RowMatrixXd, 0, Stride> c(C, m, j1 - j0, Stride(ldc));
  c.noalias() = a * B.source().middleRows(j0, j1 - j0).transpose();
}

void abt_sq(const double* X, std::ptrdiff_t ldx, std::ptrdiff_t m, const PackedBt& B, double* C,
            std::ptrdiff_t ldc) {
  if (m <= 0 || B.rows() <= 0) return;
  const std::ptrdiff_t D = B.depth() / 2;
#ifdef ASSOCVAE_GMM_X86_DISPATCH
  if (B.isa() == AbtIsa::Avx512 && B.finite() && D > 0 && B.depth() == 2 * D) {
    abt_sq_avx512(X, ldx, m, B, C, ldc);
    return;
  }
#endif
  thread_local RowMatrixXd buf;
  using Stride = Eigen::OuterStride<>;
  Eigen::Map<const RowMatrixXd, 0, Stride> x(X, m, D, Stride(ldx));
  buf.resize(m, B.depth());
  buf.leftCols(D) = x.cwiseAbs2();
  buf.middleCols(D, D) = x;
  if (B.depth() > 2 * D) buf.rightCols(B.depth() - 2 * D).setZero();
  abt(buf.data(), buf.cols(), m, B, C, ldc);
}

namespace {

// Scalar reference of the epilogue (one row, the affine step already done).
void estep_row_generic(double* o, std::ptrdiff_t K, int mode, double& lse) {
  Eigen::Map<Eigen::RowVectorXd> row(o, K);
  const double m = row.maxCoeff();
  double s = 0.0;
  if (std::isfinite(m)) {
    s = m + std::log((row.array() - m).exp().sum());
  } else {
    s = m;
  }
  lse = s;
  if (mode == 1) {
    row.array() -= s;
  } else if (mode == 2) {
    // Responsibilities below 1e-300 are set to zero: they change no sum
    // (n_k >= 10 eps) and denormal arithmetic would stall the M-step.
    for (Eigen::Index k = 0; k < K; ++k) {
      const double v = row(k) - s;
      row(k) = v < -690.0 ? 0.0 : std::exp(v);
    }
  }
}

}  // namespace

void accumulate_moments(const double* X, std::ptrdiff_t ldx, std::ptrdiff_t w, std::ptrdiff_t n,
                        const std::ptrdiff_t* ptr, const int* col, const double* val, double* s1,
                        double* s2, std::ptrdiff_t ls) {
#ifdef ASSOCVAE_GMM_X86_DISPATCH
  if (cpu_has_avx512()) {
    accumulate_moments_avx512(X, ldx, w, n, ptr, col, val, s1, s2, ls);
    return;
  }
  if (cpu_supports(SimdLevel::Avx2)) {
    accumulate_moments_avx2(X, ldx, w, n, ptr, col, val, s1, s2, ls);
    return;
  }
#endif
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    if (i + kPrefetchRows < n) prefetch_row(X + (i + kPrefetchRows) * ldx, w);
    const double* x = X + i * ldx;
    for (std::ptrdiff_t e = ptr[i]; e < ptr[i + 1]; ++e) {
      const double v = val[e];
      double* a = s1 + static_cast<std::ptrdiff_t>(col[e]) * ls;
      double* b = s2 + static_cast<std::ptrdiff_t>(col[e]) * ls;
      for (std::ptrdiff_t d = 0; d < w; ++d) {
        a[d] += v * x[d];
        b[d] += v * (x[d] * x[d]);
      }
    }
  }
}

namespace {
#ifdef ASSOCVAE_GMM_X86_DISPATCH
template <int MR>
__attribute__((target("avx2,fma"))) void narrow_tile(const float* const* rows, const float* Bt,
                                                     std::ptrdiff_t D, int L, double* G,
                                                     std::ptrdiff_t ldg) {
  __m256 r[MR];
#pragma GCC unroll 12
  for (int i = 0; i < MR; ++i) r[i] = _mm256_setzero_ps();
  for (std::ptrdiff_t p = 0; p < D; ++p) {
    const __m256 b = _mm256_loadu_ps(Bt + 8 * p);
#pragma GCC unroll 12
    for (int i = 0; i < MR; ++i) r[i] = _mm256_fmadd_ps(_mm256_broadcast_ss(rows[i] + p), b, r[i]);
  }
  alignas(32) float t[8];
#pragma GCC unroll 12
  for (int i = 0; i < MR; ++i) {
    _mm256_store_ps(t, r[i]);
    for (int j = 0; j < L; ++j) G[i * ldg + j] = static_cast<double>(t[j]);
  }
}

template <int R>
__attribute__((target("avx2,fma"))) void narrow_rest(int rows_left, const float* const* rows,
                                                     const float* Bt, std::ptrdiff_t D, int L,
                                                     double* G, std::ptrdiff_t ldg) {
  if constexpr (R > 1) {
    if (rows_left < R) return narrow_rest<R - 1>(rows_left, rows, Bt, D, L, G, ldg);
  }
  narrow_tile<R>(rows, Bt, D, L, G, ldg);
}
#endif
}  // namespace

void narrow_dots_f32(const float* const* rows, std::ptrdiff_t n, const float* Bt, std::ptrdiff_t D,
                     int L, double* G, std::ptrdiff_t ldg) {
#ifdef ASSOCVAE_GMM_X86_DISPATCH
  if (cpu_supports(SimdLevel::Avx2)) {
    constexpr int MR = 12;
    for (std::ptrdiff_t i = 0; i < n; i += MR)
      narrow_rest<MR>(static_cast<int>(std::min<std::ptrdiff_t>(MR, n - i)), rows + i, Bt, D, L,
                      G + i * ldg, ldg);
    return;
  }
#endif
  for (std::ptrdiff_t i = 0; i < n; ++i)
    for (int j = 0; j < L; ++j) {
      float s = 0.0f;
      for (std::ptrdiff_t p = 0; p < D; ++p) s = std::fma(rows[i][p], Bt[8 * p + j], s);
      G[i * ldg + j] = static_cast<double>(s);
    }
}

bool all_finite(CRef<RowMatrixXd> X) {
  // x * 0 is +-0 for finite x and NaN for NaN or Inf; eight independent
  // sums per row let the loop vectorise without reassociation.
  const std::ptrdiff_t cols = X.cols();
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const double* r = X.data() + i * X.outerStride();
    double acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    std::ptrdiff_t j = 0;
    for (; j + 8 <= cols; j += 8)
      for (int l = 0; l < 8; ++l) acc[l] += r[j + l] * 0.0;
    double s = 0.0;
    for (; j < cols; ++j) s += r[j] * 0.0;
    for (int l = 0; l < 8; ++l) s += acc[l];
    if (s != 0.0) return false;
  }
  return true;
}

void estep_rows(double* O, std::ptrdiff_t n, std::ptrdiff_t K, std::ptrdiff_t ldo, const double* c,
                const double* ld, const double* lw, double cst, int mode, double* lse) {
#ifdef ASSOCVAE_GMM_X86_DISPATCH
  auto* const row = cpu_has_avx512()                ? &avx512::estep_row
                    : cpu_supports(SimdLevel::Avx2) ? &avx2::estep_row
                                                    : nullptr;
  if (row != nullptr) {
    for (std::ptrdiff_t i = 0; i < n; ++i) {
      double* o = O + i * ldo;
      if (!row(o, K, c, ld, lw, cst, mode, lse[i])) estep_row_generic(o, K, mode, lse[i]);
    }
    return;
  }
#endif
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    double* o = O + i * ldo;
    if (c) {
      Eigen::Map<Eigen::ArrayXd> row(o, K);
      row = -0.5 * (row + Eigen::Map<const Eigen::ArrayXd>(c, K)) - cst -
            Eigen::Map<const Eigen::ArrayXd>(ld, K) + Eigen::Map<const Eigen::ArrayXd>(lw, K);
    }
    estep_row_generic(o, K, mode, lse[i]);
  }
}

}  // namespace assocvae::gmm
