// Packed GEMM (see gemm.hpp). The generic driver packs op(A) into MR-high
// panels (zero-padded) and reads B in place (packing transposed B and a
// partial last panel), then runs an MR x NR micro-kernel over the tiles.
// The AVX-512 and AVX2 drivers (the networks' shapes: 20 or 64 rows against
// weight matrices of a few hundred columns) read A in place too, use tiles of
// up to 14 x 32 (AVX-512) or 6 x 16 (AVX2) whose heights split the rows
// evenly (20 rows: 10 + 10, or 5 x 4), mask partial panels instead of packing
// them, and turn A B^T into B A^T so that the weight matrix is the in-place
// side. The vector micro-kernels are compiled with function-level target
// attributes and chosen by cpuid, so the rest of the library keeps the
// default instruction set. This file includes no Eigen
// (mixing -m flags across Eigen instantiations would break the ODR).
#include "vae/gemm.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define ASSOCVAE_X86 1
#include "common/lanes.hpp"
#include "vae/adam_simd.hpp"
#endif
#include "common/cpu.hpp"
#include "vae/simd.hpp"

// GCC 12 reports its own _mm512_undefined_ps() placeholders inside the
// AVX-512 intrinsics (masked loads, reductions) as "maybe uninitialized"; the
// warning is spurious.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

namespace assocvae::vae {

static_assert(static_cast<int>(Isa::Avx2) == static_cast<int>(SimdLevel::Avx2) &&
                  static_cast<int>(Isa::Avx512) == static_cast<int>(SimdLevel::Avx512),
              "vae::Isa mirrors SimdLevel");

namespace {

constexpr int kKC = 256;     // depth of a packed block
constexpr int kMC = 112;     // rows of a packed A block (a multiple of the generic and AVX2 MR)
constexpr int kKC512 = 192;  // largest depth block of the AVX-512 driver (<= kKC)
// A B^T products at least this deep run as B A^T (B read in place, A^T
// packed) and are transposed back; shallower ones pack B^T directly. The
// choice depends on k only, so column blocks of one product (thread splits)
// take the same path and round the same way.
constexpr int kNtMinDepth = 32;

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
// Where the kernels' finished tiles go (StoreC, AdamTile), one body
// (tile_store_lanes.inc) per instruction set.
#define ASSOCVAE_LANES_BODY "vae/tile_store_lanes.inc"
#define ASSOCVAE_LANES_512 lanes::F32x16
#define ASSOCVAE_LANES_256 lanes::F32x8
#include "common/lanes_each_isa.hpp"

// The AVX2 in-place driver's micro-kernel: MR x (8 NV) tile over depth kc,
// op(A)(i, p) at a[i * si + p * sp] (in place: si = lda, sp = 1; a packed
// tile: si = 1, sp = MR), B rows at b + p * ldb. MASKED loads B under a
// column mask (cols < 8 NV), so a partial panel is read in place. Each
// element is one FMA chain over p whatever MR and the edge. The finished tile
// goes to out.store(row, vector, value, mask, full) (avx2::StoreC or
// avx2::AdamTile).
template <int MR, int NV, bool MASKED, typename Out>
__attribute__((target("avx2,fma"))) void kernel256(int kc, const float* a, int si, int sp,
                                                   const float* b, int ldb, const Out& out,
                                                   int cols) {
  __m256i mk[NV];
#pragma GCC unroll 4
  for (int v = 0; v < NV; ++v) mk[v] = lanes::F32x8::first(cols - 8 * v);
  const float* ar[MR];
#pragma GCC unroll 6
  for (int i = 0; i < MR; ++i) ar[i] = a + static_cast<std::ptrdiff_t>(i) * si;
  __m256 r[MR][NV];
#pragma GCC unroll 6
  for (int i = 0; i < MR; ++i)
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) r[i][v] = _mm256_setzero_ps();
  std::ptrdiff_t o = 0;
  for (int p = 0; p < kc; ++p) {
    __m256 bv[NV];
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v)
      bv[v] = MASKED ? _mm256_maskload_ps(b + 8 * v, mk[v]) : _mm256_loadu_ps(b + 8 * v);
#pragma GCC unroll 6
    for (int i = 0; i < MR; ++i) {
      const __m256 x = _mm256_broadcast_ss(ar[i] + o);
#pragma GCC unroll 4
      for (int v = 0; v < NV; ++v) r[i][v] = _mm256_fmadd_ps(x, bv[v], r[i][v]);
    }
    o += sp;
    b += ldb;
  }
#pragma GCC unroll 6
  for (int i = 0; i < MR; ++i)
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) out.store(i, v, r[i][v], mk[v], !MASKED || cols >= 8 * (v + 1));
}

// One row of op(A) (a GEMV) over one depth block, the AVX2 driver's path
// for m = 1: c[0, n) = (or +=) sum_p a[p] b[p][.]. The rows of B are read
// whole and in order, four at a time, into accumulators that stay in L1
// (chunks of kGemvCols columns), so the hardware prefetchers stream the
// weight matrix instead of chasing one short tile down its rows (a single
// image's encoder reads 2.6 MB of weights and is bound by that stream).
// Each element is still one FMA chain over p from zero, added to C at the
// end: the bits of kernel256's tiles, so a row alone matches its row in a
// taller product.
constexpr int kGemvCols = 512;

// R consecutive depth steps p0.. p0+R-1 of gemv256 over the chunk's vectors.
template <int R>
__attribute__((target("avx2,fma"))) inline void gemv256_steps(const float* a, const float* b,
                                                              int ldb, int full, bool part,
                                                              __m256i mk, float* t) {
  __m256 x[R];
  const float* br[R];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
    x[r] = _mm256_broadcast_ss(a + r);
    br[r] = b + static_cast<std::ptrdiff_t>(r) * ldb;
  }
  for (int v = 0; v < full; ++v) {
    __m256 acc = _mm256_load_ps(t + 8 * v);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) acc = _mm256_fmadd_ps(x[r], _mm256_loadu_ps(br[r] + 8 * v), acc);
    _mm256_store_ps(t + 8 * v, acc);
  }
  if (part) {
    const int o = 8 * full;
    __m256 acc = _mm256_load_ps(t + o);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) acc = _mm256_fmadd_ps(x[r], _mm256_maskload_ps(br[r] + o, mk), acc);
    _mm256_store_ps(t + o, acc);
  }
}

__attribute__((target("avx2,fma"))) void gemv256(int kc, const float* a, const float* b, int ldb,
                                                 int n, float* c, bool acc) {
  alignas(32) float t[kGemvCols];
  for (int j0 = 0; j0 < n; j0 += kGemvCols) {
    const int w = std::min(kGemvCols, n - j0);
    const int full = w / 8;
    const bool part = w % 8 != 0;
    const __m256i mk = lanes::F32x8::first(w % 8);
    const int vecs = full + (part ? 1 : 0);
    for (int v = 0; v < vecs; ++v) _mm256_store_ps(t + 8 * v, _mm256_setzero_ps());
    const float* bj = b + j0;
    int p = 0;
    for (; p + 4 <= kc; p += 4)  // 8 steps measured no faster: the stream is the bound
      gemv256_steps<4>(a + p, bj + static_cast<std::ptrdiff_t>(p) * ldb, ldb, full, part, mk, t);
    for (; p < kc; ++p)
      gemv256_steps<1>(a + p, bj + static_cast<std::ptrdiff_t>(p) * ldb, ldb, full, part, mk, t);
    const avx2::StoreC out{c + j0, 0, acc};
    for (int v = 0; v < vecs; ++v) out.store(0, v, _mm256_load_ps(t + 8 * v), mk, v < full);
  }
}

// Runs the R-row kernel256 for R = rows (1 <= rows <= MRmax).
template <int NV, int R, typename Out>
__attribute__((target("avx2,fma"))) void tile256(int rows, int kc, const float* a, int si, int sp,
                                                 const float* b, int ldb, const Out& out,
                                                 int cols) {
  if constexpr (R > 1) {
    if (rows < R) return tile256<NV, R - 1>(rows, kc, a, si, sp, b, ldb, out, cols);
  }
  if (cols == 8 * NV)
    kernel256<R, NV, false>(kc, a, si, sp, b, ldb, out, cols);
  else
    kernel256<R, NV, true>(kc, a, si, sp, b, ldb, out, cols);
}

// MR x (16 NV) tile over depth kc, NV = 1 or 2 vectors of 16 columns per
// row; rows/cols (<= MR, <= 16 NV) say how much of the tile is stored
// (masked), so edge tiles need no temporary. Each element is one FMA chain
// over p whatever MR, NV and the edge, so results do not depend on the tile
// shape chosen for a call. A is a packed micro-panel (MR values per depth
// step) or, with lda > 0, read in place: row i at a + i * lda. The finished
// tile goes to out.store(row, vector, value, mask, full).
template <int MR, int NV, typename Out>
__attribute__((target("avx512f"))) inline void kernel512(int kc, const float* a, int lda,
                                                         const float* b, int ldb, const Out& out,
                                                         int rows, int cols) {
  // B is loaded under the column mask, so a partial panel of B can be read
  // in place (masked-off lanes are neither read nor faulted).
  __mmask16 mk[NV];
#pragma GCC unroll 2
  for (int v = 0; v < NV; ++v) {
    const int w = std::min(16, std::max(0, cols - 16 * v));
    mk[v] = static_cast<__mmask16>(w == 16 ? 0xFFFFu : (1u << w) - 1u);
  }
  __m512 r[MR][NV];
#pragma GCC unroll 16
  for (int i = 0; i < MR; ++i)
#pragma GCC unroll 2
    for (int v = 0; v < NV; ++v) r[i][v] = _mm512_setzero_ps();
  for (int p = 0; p < kc; ++p) {
    __m512 bv[NV];
#pragma GCC unroll 2
    for (int v = 0; v < NV; ++v) bv[v] = _mm512_maskz_loadu_ps(mk[v], b + 16 * v);
#pragma GCC unroll 16
    for (int i = 0; i < MR; ++i) {
      const __m512 x = _mm512_set1_ps(lda > 0 ? a[static_cast<std::ptrdiff_t>(i) * lda] : a[i]);
#pragma GCC unroll 2
      for (int v = 0; v < NV; ++v) r[i][v] = _mm512_fmadd_ps(x, bv[v], r[i][v]);
    }
    a += lda > 0 ? 1 : MR;
    b += ldb;
  }
  const bool full = cols == 16 * NV;
#pragma GCC unroll 16
  for (int i = 0; i < MR; ++i) {
    if (i >= rows) break;
#pragma GCC unroll 2
    for (int v = 0; v < NV; ++v) out.store(i, v, r[i][v], mk[v], full);
  }
}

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

// m, n or k zero: C is left (accumulate) or zeroed; returns whether the product was empty.
template <typename T>
bool empty_product(int m, int n, int k, T* c, int ldc, bool accumulate) {
  if (m <= 0 || n <= 0) return true;
  if (k > 0) return false;
  if (!accumulate)
    for (int i = 0; i < m; ++i)
      std::fill(c + static_cast<std::ptrdiff_t>(i) * ldc,
                c + static_cast<std::ptrdiff_t>(i) * ldc + n, T(0));
  return true;
}

template <typename T, int MR, int NR, typename Kernel>
void gemm_driver(Kernel kernel, bool ta, bool tb, int m, int n, int k, const T* a, int lda,
                 const T* b, int ldb, T* c, int ldc, bool accumulate, T* pack) {
  if (empty_product(m, n, k, c, ldc, accumulate)) return;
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

#ifdef ASSOCVAE_X86
// The AVX-512 driver: like gemm_driver, with 14-row micro-tiles and one
// remainder tile of exactly the rows left (so 20 or 64 rows need no padding),
// A read in place unless transposed, masked edge tiles, and depth blocks of
// equal size (at most kKC512; the split depends on k only).
constexpr int kMR512 = 14;
constexpr int kMC512 = 8 * kMR512;
static_assert(kMC512 <= kMC, "pack buffer too small");
constexpr int kMR256 = 6;  // the AVX2 driver's largest tile height
constexpr int kMC256 = 16 * kMR256;
static_assert(kMC256 <= kMC, "pack buffer too small");

// Runs the R-row kernel for R = rows (1 <= rows <= kMR512); Out is
// avx512::StoreC or avx512::AdamTile.
template <int NV, int R, typename Out>
__attribute__((target("avx512f"))) inline void tile512(int rows, int kc, const float* a, int lda,
                                                       const float* b, int ldb, const Out& out,
                                                       int cols) {
  if constexpr (R > 1) {
    if (rows < R) return tile512<NV, R - 1>(rows, kc, a, lda, b, ldb, out, cols);
  }
  kernel512<R, NV>(kc, a, lda, b, ldb, out, R, cols);
}

// Rows per micro-tile for a block of mc rows: as even as possible in tiles of
// at most max_mr (kMR512: 20 rows 10 + 10, 64 rows 13 x 4 + 12; kMR256: 20
// rows 5 x 4), since short tiles are bound by loads rather than FMAs.
int panel_rows(int mc, int max_mr = kMR512) {
  const int panels = (mc + max_mr - 1) / max_mr;
  return (mc + panels - 1) / panels;
}

// Depth of the equal blocks a depth k is split into (at most max_kc each,
// a multiple of 4): it depends on k only, so column or row blocks of one
// product take the same blocks and round the same way.
int depth_block(int k, int max_kc) {
  const int blocks = (k + max_kc - 1) / max_kc;
  return round_up((k + blocks - 1) / blocks, 4);
}

// Packs rows [i0, i0 + mc) x depth [p0, p0 + kc) of op(A) for the AVX-512
// driver: tiles of mr rows (the last may be shorter), the tile at row ip at
// offset ip * kc holding its rows' values for each depth step.
void pack_a512(bool ta, const float* a, int lda, int i0, int mc, int mr, int p0, int kc,
               float* pa) {
  for (int ip = 0; ip < mc; ip += mr) {
    const int rows = std::min(mr, mc - ip);
    float* d = pa + static_cast<std::ptrdiff_t>(ip) * kc;
    for (int p = 0; p < kc; ++p)
      for (int r = 0; r < rows; ++r)
        d[p * rows + r] = ta ? a[static_cast<std::ptrdiff_t>(p0 + p) * lda + i0 + ip + r]
                             : a[static_cast<std::ptrdiff_t>(i0 + ip + r) * lda + p0 + p];
  }
}

template <int NV>
__attribute__((target("avx512f"))) void driver512(bool ta, bool tb, int m, int n, int k,
                                                  const float* a, int lda, const float* b, int ldb,
                                                  float* c, int ldc, bool accumulate, float* pack) {
  constexpr int NR = 16 * NV;
  // Non-transposed B is read in place (the kernel masks a partial panel);
  // transposed B is packed whole.
  const int kcb = depth_block(k, kKC512);
  float* pa = pack;
  float* pb = pa + kMC * kKC;
  for (int p0 = 0; p0 < k; p0 += kcb) {
    const int kc = std::min(kcb, k - p0);
    const avx512::StoreC out0{c, ldc, accumulate || p0 > 0};
    if (tb) pack_b<float, NR>(true, b, ldb, n, p0, kc, pb);
    for (int i0 = 0; i0 < m; i0 += kMC512) {
      const int mc = std::min(kMC512, m - i0);
      const int mr = panel_rows(mc);
      if (ta) pack_a512(true, a, lda, i0, mc, mr, p0, kc, pa);
      for (int jp = 0; jp < n; jp += NR) {
        const int cols = std::min(NR, n - jp);
        const float* bp = tb ? pb + static_cast<std::ptrdiff_t>(jp / NR) * kc * NR
                             : b + static_cast<std::ptrdiff_t>(p0) * ldb + jp;
        const int bld = tb ? NR : ldb;
        for (int ip = 0; ip < mc; ip += mr) {
          const int rows = std::min(mr, mc - ip);
          avx512::StoreC out = out0;
          out.c = c + static_cast<std::ptrdiff_t>(i0 + ip) * ldc + jp;
          const float* ap = ta ? pa + static_cast<std::ptrdiff_t>(ip) * kc
                               : a + static_cast<std::ptrdiff_t>(i0 + ip) * lda + p0;
          tile512<NV, kMR512>(rows, kc, ap, ta ? 0 : lda, bp, bld, out, cols);
        }
      }
    }
  }
}

// The AVX2 driver: the AVX-512 driver's scheme (A and non-transposed B read
// in place, tiles of exactly the rows left, a partial panel masked, equal
// depth blocks) with tiles of at most kMR256 x 16.

void driver256(bool ta, bool tb, int m, int n, int k, const float* a, int lda, const float* b,
               int ldb, float* c, int ldc, bool accumulate, float* pack) {
  constexpr int NV = 2, NR = 8 * NV;
  const int kcb = depth_block(k, kKC);
  float* pa = pack;
  float* pb = pa + kMC * kKC;
  for (int p0 = 0; p0 < k; p0 += kcb) {
    const int kc = std::min(kcb, k - p0);
    const bool acc = accumulate || p0 > 0;
    if (tb) pack_b<float, NR>(true, b, ldb, n, p0, kc, pb);
    for (int i0 = 0; i0 < m; i0 += kMC256) {
      const int mc = std::min(kMC256, m - i0);
      const int mr = panel_rows(mc, kMR256);
      if (ta) pack_a512(true, a, lda, i0, mc, mr, p0, kc, pa);
      if (mc == 1 && !tb) {
        // One row (a GEMV): B streamed row by row (gemv256).
        const float* ap = ta ? pa : a + static_cast<std::ptrdiff_t>(i0) * lda + p0;
        gemv256(kc, ap, b + static_cast<std::ptrdiff_t>(p0) * ldb, ldb, n,
                c + static_cast<std::ptrdiff_t>(i0) * ldc, acc);
        continue;
      }
      for (int jp = 0; jp < n; jp += NR) {
        const float* bp = tb ? pb + static_cast<std::ptrdiff_t>(jp / NR) * kc * NR
                             : b + static_cast<std::ptrdiff_t>(p0) * ldb + jp;
        for (int ip = 0; ip < mc; ip += mr) {
          const int rows = std::min(mr, mc - ip);
          const float* ap = ta ? pa + static_cast<std::ptrdiff_t>(ip) * kc
                               : a + static_cast<std::ptrdiff_t>(i0 + ip) * lda + p0;
          const avx2::StoreC out{c + static_cast<std::ptrdiff_t>(i0 + ip) * ldc + jp, ldc, acc};
          tile256<NV, kMR256>(rows, kc, ap, ta ? 1 : lda, ta ? rows : 1, bp, tb ? NR : ldb, out,
                              std::min(NR, n - jp));
        }
      }
    }
  }
}

// driver512_adam's scheme on the AVX2 tiles (depth k <= kKC512, one block).
void driver256_adam(bool ta, int m, int n, int k, const float* a, int lda, const float* b, int ldb,
                    float* p, float* m1, float* m2, int ld, const AdamStep& s, float* pack) {
  constexpr int NV = 2, NR = 8 * NV;
  float* pa = pack;
  for (int i0 = 0; i0 < m; i0 += kMC256) {
    const int mc = std::min(kMC256, m - i0);
    const int mr = panel_rows(mc, kMR256);
    if (ta) pack_a512(true, a, lda, i0, mc, mr, 0, k, pa);
    for (int ip = 0; ip < mc; ip += mr) {
      const int rows = std::min(mr, mc - ip);
      const float* ap = ta ? pa + static_cast<std::ptrdiff_t>(ip) * k
                           : a + static_cast<std::ptrdiff_t>(i0 + ip) * lda;
      for (int jp = 0; jp < n; jp += NR) {
        const std::ptrdiff_t off = static_cast<std::ptrdiff_t>(i0 + ip) * ld + jp;
        const avx2::AdamTile out{p + off, m1 + off, m2 + off, ld, &s};
        tile256<NV, kMR256>(rows, k, ap, ta ? 1 : lda, ta ? rows : 1, b + jp, ldb, out,
                            std::min(NR, n - jp));
      }
    }
  }
}

// G = op(A) B (depth k <= kKC512, one block) with Adam applied tile by tile
// (see gemm_adam). Row panels outer, column tiles inner: each row's
// parameters are swept left to right.
template <int NV>
__attribute__((target("avx512f"))) void driver512_adam(bool ta, int m, int n, int k, const float* a,
                                                       int lda, const float* b, int ldb, float* p,
                                                       float* m1, float* m2, int ld,
                                                       const AdamStep& s, float* pack) {
  constexpr int NR = 16 * NV;
  float* pa = pack;
  for (int i0 = 0; i0 < m; i0 += kMC512) {
    const int mc = std::min(kMC512, m - i0);
    const int mr = panel_rows(mc);
    if (ta) pack_a512(true, a, lda, i0, mc, mr, 0, k, pa);
    for (int ip = 0; ip < mc; ip += mr) {
      const int rows = std::min(mr, mc - ip);
      const float* ap = ta ? pa + static_cast<std::ptrdiff_t>(ip) * k
                           : a + static_cast<std::ptrdiff_t>(i0 + ip) * lda;
      for (int jp = 0; jp < n; jp += NR) {
        const int cols = std::min(NR, n - jp);
        const std::ptrdiff_t off = static_cast<std::ptrdiff_t>(i0 + ip) * ld + jp;
        const avx512::AdamTile out{p + off, m1 + off, m2 + off, ld, &s};
        tile512<NV, kMR512>(rows, k, ap, ta ? 0 : lda, b + jp, ldb, out, cols);
      }
    }
  }
}
#endif

// c (m x n, ldc) = (or +=) s^T for s (n x m, contiguous), in 16 x 16 blocks.
void transpose_into(const float* s, int n, int m, float* c, int ldc, bool acc) {
  constexpr int B = 16;
  for (int j0 = 0; j0 < n; j0 += B) {
    const int j1 = std::min(n, j0 + B);
    for (int i0 = 0; i0 < m; i0 += B) {
      const int i1 = std::min(m, i0 + B);
      for (int i = i0; i < i1; ++i) {
        float* ci = c + static_cast<std::ptrdiff_t>(i) * ldc;
        if (acc)
          for (int j = j0; j < j1; ++j) ci[j] += s[static_cast<std::ptrdiff_t>(j) * m + i];
        else
          for (int j = j0; j < j1; ++j) ci[j] = s[static_cast<std::ptrdiff_t>(j) * m + i];
      }
    }
  }
}

bool cpu_has(Isa isa) {
#ifdef ASSOCVAE_X86
  return cpu_supports(static_cast<SimdLevel>(static_cast<int>(isa)));
#else
  return isa == Isa::Generic;
#endif
}

}  // namespace

bool isa_supported(Isa isa) { return cpu_has(isa); }

Isa best_isa() {
#ifdef ASSOCVAE_X86
  return static_cast<Isa>(static_cast<int>(cpu_simd_level()));
#else
  return Isa::Generic;
#endif
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::Generic:
      return "generic";
    case Isa::Avx2:
      return "avx2";
    case Isa::Avx512:
      return "avx512";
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

std::size_t gemm_pack_size(int max_m, int max_n, int /*max_k*/, bool trans_b) {
  const std::size_t nmax =
      trans_b ? static_cast<std::size_t>(round_up(std::max({max_m, max_n, 1}), kSplitAlign))
              : kSplitAlign;
  // A B^T products also need an n x m scratch for C^T (the vector paths).
  const std::size_t scratch = trans_b ? static_cast<std::size_t>(std::max(max_m, 1)) *
                                            static_cast<std::size_t>(std::max(max_n, 1))
                                      : 0;
  return static_cast<std::size_t>(kMC) * kKC + static_cast<std::size_t>(kKC) * nmax + 32 * 16 +
         scratch;
}

template <>
void gemm<float>(Isa isa, bool ta, bool tb, int m, int n, int k, const float* a, int lda,
                 const float* b, int ldb, float* c, int ldc, bool accumulate, float* pack) {
#ifdef ASSOCVAE_X86
  const bool v512 = isa == Isa::Avx512 && cpu_has(Isa::Avx512);
  if (v512 || (isa == Isa::Avx2 && cpu_has(Isa::Avx2))) {
    if (empty_product(m, n, k, c, ldc, accumulate)) return;
    if (!ta && tb && k >= kNtMinDepth) {
      // C = A B^T as C^T = B A^T: B (n x k) is read in place as the tall
      // side, A^T (k x m, m small) is packed, C^T lands in scratch after the
      // packing buffers and is transposed into C.
      float* ct = pack + kMC * kKC + static_cast<std::ptrdiff_t>(kKC) * round_up(m, kSplitAlign);
      if (!v512)
        driver256(false, true, n, m, k, b, ldb, a, lda, ct, m, false, pack);
      else if (m <= 16)
        driver512<1>(false, true, n, m, k, b, ldb, a, lda, ct, m, false, pack);
      else
        driver512<2>(false, true, n, m, k, b, ldb, a, lda, ct, m, false, pack);
      transpose_into(ct, n, m, c, ldc, accumulate);
      return;
    }
    if (!v512) return driver256(ta, tb, m, n, k, a, lda, b, ldb, c, ldc, accumulate, pack);
    if (n <= 16) return driver512<1>(ta, tb, m, n, k, a, lda, b, ldb, c, ldc, accumulate, pack);
    return driver512<2>(ta, tb, m, n, k, a, lda, b, ldb, c, ldc, accumulate, pack);
  }
#endif
  (void)isa;
  gemm_driver<float, 4, 16>(kernel_generic<float, 4, 16>, ta, tb, m, n, k, a, lda, b, ldb, c, ldc,
                            accumulate, pack);
}

template <>
void gemm<double>(Isa, bool ta, bool tb, int m, int n, int k, const double* a, int lda,
                  const double* b, int ldb, double* c, int ldc, bool accumulate, double* pack) {
  gemm_driver<double, 4, 16>(kernel_generic<double, 4, 16>, ta, tb, m, n, k, a, lda, b, ldb, c, ldc,
                             accumulate, pack);
}

int gemm_adam_max_depth() { return kKC512; }

namespace {
// G into g, then Adam over it: one call when the rows are contiguous.
template <typename T>
void gemm_then_adam(Isa isa, bool ta, int m, int n, int k, const T* a, int lda, const T* b, int ldb,
                    T* g, T* p, T* m1, T* m2, int ld, const AdamStepT<T>& s, T* pack) {
  gemm<T>(isa, ta, false, m, n, k, a, lda, b, ldb, g, ld, false, pack);
  const int calls = ld == n ? 1 : m;
  const std::size_t len = static_cast<std::size_t>(n) * (ld == n ? m : 1);
  for (int i = 0; i < calls; ++i) {
    const std::ptrdiff_t o = static_cast<std::ptrdiff_t>(i) * ld;
    simd::adam_update<T>(isa, len, p + o, g + o, m1 + o, m2 + o, s.step, s.b1, s.b2, s.inv_sqrt_bc2,
                         s.eps);
  }
}
}  // namespace

template <>
void gemm_adam<float>(Isa isa, bool ta, int m, int n, int k, const float* a, int lda,
                      const float* b, int ldb, float* g, float* p, float* m1, float* m2, int ld,
                      const AdamStep& s, float* pack) {
  if (m <= 0 || n <= 0) return;
#ifdef ASSOCVAE_X86
  if (isa == Isa::Avx512 && cpu_has(Isa::Avx512) && k > 0 && k <= kKC512) {
    if (n <= 16) return driver512_adam<1>(ta, m, n, k, a, lda, b, ldb, p, m1, m2, ld, s, pack);
    return driver512_adam<2>(ta, m, n, k, a, lda, b, ldb, p, m1, m2, ld, s, pack);
  }
  if (isa == Isa::Avx2 && cpu_has(Isa::Avx2) && k > 0 && k <= kKC512)
    return driver256_adam(ta, m, n, k, a, lda, b, ldb, p, m1, m2, ld, s, pack);
#endif
  gemm_then_adam<float>(isa, ta, m, n, k, a, lda, b, ldb, g, p, m1, m2, ld, s, pack);
}

template <>
void gemm_adam<double>(Isa isa, bool ta, int m, int n, int k, const double* a, int lda,
                       const double* b, int ldb, double* g, double* p, double* m1, double* m2,
                       int ld, const AdamStepT<double>& s, double* pack) {
  if (m <= 0 || n <= 0) return;
  gemm_then_adam<double>(isa, ta, m, n, k, a, lda, b, ldb, g, p, m1, m2, ld, s, pack);
}

}  // namespace assocvae::vae
