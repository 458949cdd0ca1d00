// AVX2 masked (vmaskmov) against plain loads and stores of a 584-float array, per vector.
//   g++ -O2 -o /tmp/masked_moves benchmarks/results/speed_targets/amd_epyc_zen3/masked_part_before_after/masked_moves.cpp && /tmp/masked_moves
// On the AMD EPYC (Zen 3), 2026-12-23 23:58 UTC, the preset training on the other core:
//   masked=0: 0.43 and 0.59 ns per vector; masked=1: 6.04 and 5.27 ns (two runs).
#include <immintrin.h>
#include <chrono>
#include <cstdio>
#include <vector>
__attribute__((target("avx2,fma"))) __attribute__((noinline)) void a(float* o, const float* y, int n, int masked) {
  for (int j = 0; j < n; j += 8) {
    __m256i mk = _mm256_cmpgt_epi32(_mm256_set1_epi32(n - j), _mm256_setr_epi32(0,1,2,3,4,5,6,7));
    __m256 v = masked ? _mm256_maskload_ps(y + j, mk) : _mm256_loadu_ps(y + j);
    v = _mm256_add_ps(v, _mm256_set1_ps(1.f));
    if (masked) _mm256_maskstore_ps(o + j, mk, v); else _mm256_storeu_ps(o + j, v);
  }
}
int main() {
  std::vector<float> y(592, 1.f), o(592);
  for (int m = 0; m < 2; ++m) {
    auto t = std::chrono::steady_clock::now();
    for (int r = 0; r < 200000; ++r) a(o.data(), y.data(), 584, m);
    double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    printf("masked=%d: %.2f ns per vector\n", m, s / 200000 / 73 * 1e9);
  }
}
