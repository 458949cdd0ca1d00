// scripts/simd_equivalence.sh: the element-wise kernels of cpp/vae/simd.cpp (Adam,
// bias + sigmoid, BCE) on fixed random inputs, every partial-vector length, the raw
// output bits to stdout. SRC is the simd.cpp to test; ADAM, SIGM, BCE name its kernels.
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>
#include SRC
namespace assocvae::vae {
bool isa_supported(Isa) { return false; }
}  // namespace assocvae::vae
using namespace assocvae::vae::simd;
static void put(const float* x, size_t n) { fwrite(x, 4, n, stdout); }
static void putd(double d) { fwrite(&d, 8, 1, stdout); }
int main() {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1, 1);
  auto fill = [&](std::vector<float>& v, float scale, bool special) {
    for (auto& x : v) x = scale * u(rng);
    if (special && v.size() > 5) {
      v[1] = -0.0f;
      v[2] = 0.0f;
      v[3] = 1e-30f;
      v[4] = -200.0f;
      v[5] = 95.0f;
    }
  };
  std::vector<size_t> sizes;
  for (size_t n = 1; n <= 40; ++n) sizes.push_back(n);
  for (size_t n : {100, 500, 784, 1000, 1003}) sizes.push_back(n);
  for (int rep = 0; rep < 3; ++rep)
    for (size_t n : sizes) {
      std::vector<float> p(n), g(n), m(n), v(n), y(n), b(n), out(n), l(n), x(n), gg(n);
      fill(p, 1, false);
      fill(g, 0.1f, true);
      fill(m, 0.01f, false);
      fill(v, 0.001f, false);
      for (auto& q : v) q = q * q;  // v >= 0
      if (n > 3) v[2] = 0.0f;
      ADAM(n, p.data(), g.data(), m.data(), v.data(), 1e-3f, 0.9f, 0.999f, 1.3f, 1e-8f);
      put(p.data(), n);
      put(m.data(), n);
      put(v.data(), n);
      fill(y, 30, true);
      fill(b, 3, false);
      SIGM(static_cast<int>(n), y.data(), rep == 1 ? nullptr : b.data(), out.data());
      put(out.data(), n);
      fill(l, 20, true);
      for (auto& q : x) q = 0.5f * (u(rng) + 1);
      putd(BCE(static_cast<int>(n), l.data(), x.data(), gg.data(), 0.37f));
      put(gg.data(), n);
    }
}
