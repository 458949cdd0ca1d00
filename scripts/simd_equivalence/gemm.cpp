// scripts/simd_equivalence.sh: cpp/vae/gemm.cpp's products and Adam-epilogue products
// over edge shapes, transposes and accumulation, at instruction set ISA, the raw output
// bits to stdout. SRC is the gemm.cpp; MAXLEVEL what the stand-in CPU probe reports.
#include <cstdio>
#include <random>
#include <vector>
#include SRC
namespace assocvae {
bool cpu_supports(SimdLevel l) { return static_cast<int>(l) <= MAXLEVEL; }
SimdLevel cpu_simd_level() { return static_cast<SimdLevel>(MAXLEVEL); }
namespace vae::simd {
template <>
void adam_update<float>(Isa, std::size_t, float*, const float*, float*, float*, float, float, float,
                        float, float) {
  std::abort();
}
template <>
void adam_update<double>(Isa, std::size_t, double*, const double*, double*, double*, double, double,
                         double, double, double) {
  std::abort();
}
}  // namespace vae::simd
}  // namespace assocvae
using namespace assocvae::vae;
int main() {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1, 1);
  const Isa isa = static_cast<Isa>(ISA);
  std::vector<float> pack(gemm_pack_size(600, 600, 600, true) +
                          gemm_pack_size(600, 600, 600, false));
  for (int m : {1, 2, 5, 13, 64})
    for (int n : {1, 7, 16, 17, 33, 100, 500})
      for (int k : {1, 3, 32, 33, 200}) {
        for (int ta = 0; ta < 2; ++ta)
          for (int tb = 0; tb < 2; ++tb)
            for (int acc = 0; acc < 2; ++acc) {
              std::vector<float> a(m * k), b(k * n), c(m * n);
              for (auto& x : a) x = u(rng);
              for (auto& x : b) x = u(rng);
              for (auto& x : c) x = u(rng);
              gemm<float>(isa, ta, tb, m, n, k, a.data(), ta ? m : k, b.data(), tb ? k : n,
                          c.data(), n, acc, pack.data());
              fwrite(c.data(), 4, c.size(), stdout);
            }
        if (k <= gemm_adam_max_depth())
          for (int ta = 0; ta < 2; ++ta) {
            std::vector<float> a(m * k), b(k * n), g(m * n), p(m * n), m1(m * n), m2(m * n);
            for (auto& x : a) x = u(rng);
            for (auto& x : b) x = u(rng);
            for (auto& x : p) x = u(rng);
            for (auto& x : m1) x = 0.01f * u(rng);
            for (auto& x : m2) x = 1e-4f * u(rng) * u(rng) + 1e-6f;
            AdamStep s{1e-3f, 0.9f, 0.999f, 1.2f, 1e-8f};
            gemm_adam<float>(isa, ta, m, n, k, a.data(), ta ? m : k, b.data(), n, g.data(),
                             p.data(), m1.data(), m2.data(), n, s, pack.data());
            fwrite(p.data(), 4, p.size(), stdout);
            fwrite(m1.data(), 4, m1.size(), stdout);
            fwrite(m2.data(), 4, m2.size(), stdout);
          }
      }
}
