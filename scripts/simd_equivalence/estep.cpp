// scripts/simd_equivalence.sh: the E-step row epilogue of cpp/gmm/kernel.cpp on fixed
// random rows (every tail length, all three modes, with and without the affine step,
// -inf and huge entries), the raw output bits to stdout. SRC is the kernel.cpp; FN its
// row kernel.
#include <cstdio>
#include <limits>
#include <random>
#include <vector>
#include SRC
using namespace assocvae::gmm;
int main() {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<long> Ks;
  for (long k = 1; k <= 20; ++k) Ks.push_back(k);
  for (long k : {50, 350, 351, 931}) Ks.push_back(k);
  for (int rep = 0; rep < 4; ++rep)
    for (long K : Ks)
      for (int mode = 0; mode < 3; ++mode)
        for (int withc = 0; withc < 2; ++withc) {
          std::vector<double> o(K), c(K), ld(K), lw(K);
          for (long k = 0; k < K; ++k) {
            o[k] = (rep == 3 ? 2000 : 200) * u(rng);
            c[k] = 50 * u(rng);
            ld[k] = 3 * u(rng);
            lw[k] = std::log(0.5 * (u(rng) + 1.01));
          }
          if (rep == 2 && K > 3) {
            o[1] = -std::numeric_limits<double>::infinity();
            o[2] = -1e300;
          }
          double lse = 0;
          bool ok =
              FN(o.data(), K, withc ? c.data() : nullptr, ld.data(), lw.data(), 1.7, mode, lse);
          fwrite(&ok, 1, 1, stdout);
          fwrite(&lse, 8, 1, stdout);
          fwrite(o.data(), 8, K, stdout);
        }
}
namespace assocvae {
bool cpu_supports(SimdLevel) { return false; }
}  // namespace assocvae
