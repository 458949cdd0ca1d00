// The AVX2 micro-tile shapes, depth blocks and loop orders for the CEM decoder's 20-row
// products (20 x 500 x 500 and 20 x 588 x 500, A and B row-major and read in place, as the
// engine's AVX2 driver reads them), in GFLOP/s, best of 7 x 200 products; 18 and 21 rows where
// the tile height does not divide 20, and 20 rows as 6 + 6 + 4 + 4. The engine's scheme is
// "5x16 kc<=256 j-outer" ("5x16 x4 ... kc<=256" in the first lines).
// Stand-alone (not part of the engine's build; needs an AVX2/FMA CPU). Build and run from the
// repository root, and read it next to numpy's 1-thread sgemm peak of the same minutes
// (`PYTHONPATH=python .venv/bin/python benchmarks/machine.py --threads 1` before and after):
//   g++ -O2 -std=c++17 -o /tmp/tile_shapes benchmarks/tile_shapes.cpp && /tmp/tile_shapes
// The runs on the AMD EPYC (Zen 3), 2026-12-24: benchmarks/results/cem.md, "Tile shapes"; their
// output: benchmarks/results/speed_targets/amd_epyc_zen3_run3/tile_shapes.txt.
#include <immintrin.h>
#include <chrono>
#include <cstdio>
#include <vector>
#include <algorithm>
#include <random>
// C[m x n] = A[m x k] B[k x n], A, B row-major in place.
template <int MR, int NV, bool FULL>
__attribute__((target("avx2,fma"), noinline)) void kern0(int kc, const float* a, int lda, const float* b, int ldb, float* c, int ldc, bool acc, int cols) {
  __m256i mk[NV];
  for (int v = 0; v < NV; ++v) { int w = std::min(8, std::max(0, cols - 8*v)); alignas(32) int m[8]; for(int l=0;l<8;++l) m[l]= l<w?-1:0; mk[v]=_mm256_load_si256((const __m256i*)m);}
  __m256 r[MR][NV];
  _Pragma("GCC unroll 8") for (int i = 0; i < MR; ++i) _Pragma("GCC unroll 4") for (int v = 0; v < NV; ++v) r[i][v] = _mm256_setzero_ps();
  const bool full = FULL;
  for (int p = 0; p < kc; ++p) {
    __m256 bv[NV];
    _Pragma("GCC unroll 4") for (int v = 0; v < NV; ++v) bv[v] = full ? _mm256_loadu_ps(b + 8*v) : _mm256_maskload_ps(b + 8*v, mk[v]);
    _Pragma("GCC unroll 8") for (int i = 0; i < MR; ++i) { __m256 x = _mm256_broadcast_ss(a + i*lda + p); _Pragma("GCC unroll 4") for (int v = 0; v < NV; ++v) r[i][v] = _mm256_fmadd_ps(x, bv[v], r[i][v]); }
    b += ldb;
  }
  _Pragma("GCC unroll 8") for (int i = 0; i < MR; ++i) _Pragma("GCC unroll 4") for (int v = 0; v < NV; ++v) {
    float* d = c + i*ldc + 8*v;
    __m256 x = r[i][v];
    if (acc) x = _mm256_add_ps(x, _mm256_maskload_ps(d, mk[v]));
    _mm256_maskstore_ps(d, mk[v], x);
  }
}
template <int MR, int NV>
void kern(int kc, const float* a, int lda, const float* b, int ldb, float* c, int ldc, bool acc, int cols) { if (cols == 8*NV) kern0<MR,NV,true>(kc,a,lda,b,ldb,c,ldc,acc,cols); else kern0<MR,NV,false>(kc,a,lda,b,ldb,c,ldc,acc,cols);}
template <int MR, int NV>
void drive(int m, int n, int k, const float* a, const float* b, float* c, int kcmax, bool jouter) {
  constexpr int NR = 8*NV;
  int blocks = (k + kcmax - 1)/kcmax; int kcb = ((k + blocks -1)/blocks + 3)/4*4;
  for (int p0 = 0; p0 < k; p0 += kcb) {
    int kc = std::min(kcb, k - p0);
    if (jouter) {
      for (int jp = 0; jp < n; jp += NR)
        for (int ip = 0; ip < m; ip += MR)
          kern<MR,NV>(kc, a + ip*k + p0, k, b + p0*n + jp, n, c + ip*n + jp, n, p0 > 0, std::min(NR, n-jp));
    } else {
      for (int ip = 0; ip < m; ip += MR)
        for (int jp = 0; jp < n; jp += NR)
          kern<MR,NV>(kc, a + ip*k + p0, k, b + p0*n + jp, n, c + ip*n + jp, n, p0 > 0, std::min(NR, n-jp));
    }
  }
}
template <int MR, int NV>
void bench(const char* name, int m, int n, int k, int kcmax, bool jouter) {
  std::vector<float> a(m*k), b(k*n), c(m*n);
  std::mt19937 g(1);
  std::uniform_real_distribution<float> u(0, 1);
  for (auto& x : a) x = u(g); for (auto& x : b) x = u(g);
  double best = 1e9;
  for (int r = 0; r < 7; ++r) {
    auto t = std::chrono::steady_clock::now();
    for (int it = 0; it < 200; ++it) drive<MR,NV>(m, n, k, a.data(), b.data(), c.data(), kcmax, jouter);
    double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    best = std::min(best, s);
  }
  printf("%-10s kc<=%3d %s m%d n%d k%d: %6.1f GF/s\n", name, kcmax, jouter?"j-outer":"i-outer", m, n, k, 2.0*m*n*k*200/best/1e9);
}
// 20 rows as panels of 6, 6, 4, 4 (j outer)
void drive_mix(int m, int n, int k, const float* a, const float* b, float* c, int kcmax) {
  int blocks = (k + kcmax - 1)/kcmax; int kcb = ((k + blocks -1)/blocks + 3)/4*4;
  for (int p0 = 0; p0 < k; p0 += kcb) {
    int kc = std::min(kcb, k - p0);
    for (int jp = 0; jp < n; jp += 16) {
      int cols = std::min(16, n-jp);
      kern<6,2>(kc, a + 0*k + p0, k, b + p0*n + jp, n, c + 0*n + jp, n, p0 > 0, cols);
      kern<6,2>(kc, a + 6*k + p0, k, b + p0*n + jp, n, c + 6*n + jp, n, p0 > 0, cols);
      kern<4,2>(kc, a + 12*k + p0, k, b + p0*n + jp, n, c + 12*n + jp, n, p0 > 0, cols);
      kern<4,2>(kc, a + 16*k + p0, k, b + p0*n + jp, n, c + 16*n + jp, n, p0 > 0, cols);
    }
  }
}
template <int MR, int NV, bool MIX>
void bench2(const char* name, int n, int kcmax) {
  int m = 20, k = 500;
  std::vector<float> a(m*k), b(k*n), c(m*n);
  for (auto& x : a) x = 0.5f; for (auto& x : b) x = 0.25f;
  double best = 1e9;
  for (int r = 0; r < 7; ++r) {
    auto t = std::chrono::steady_clock::now();
    for (int it = 0; it < 200; ++it) { if (MIX) drive_mix(m, n, k, a.data(), b.data(), c.data(), kcmax); else drive<MR,NV>(m, n, k, a.data(), b.data(), c.data(), kcmax, true); }
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count());
  }
  printf("%-12s n%d kc<=%d: %6.1f GF/s\n", name, n, kcmax, 2.0*m*n*k*200/best/1e9);
}
int main() {
  // 20 rows split evenly (the engine: 5 x 4) against 6 + 6 + 4 + 4, same depth blocks
  for (int n : {588, 500})
    for (int kc : {256, 512}) {
      bench2<5, 2, false>("5x16 x4", n, kc);
      bench2<6, 2, true>("6,6,4,4 x16", n, kc);
    }
  for (int n : {588, 500}) {
  for (int kc : {256, 128, 512}) {
    bench<5,2>("5x16", 20, n, 500, kc, true);
    bench<4,3>("4x24", 20, n, 500, kc, true);
    bench<5,2>("5x16", 20, n, 500, kc, false);
    bench<4,3>("4x24", 20, n, 500, kc, false);
    bench<6,2>("6x16(20)", 18, n, 500, kc, true);
    bench<3,4>("3x32", 21, n, 500, kc, true);
    bench<2,4>("2x32", 20, n, 500, kc, true);
  }}
}
