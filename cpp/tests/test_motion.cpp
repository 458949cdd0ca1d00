#include <cmath>
#include <vector>

#include "common/error.hpp"
#include "common/random.hpp"
#include "harness.hpp"
#include "motion/basis.hpp"

using namespace assocvae;
using namespace assocvae::motion;

ASSOCVAE_TEST(motion_sigmoid_round_trip_recovers_weights) {
  BasisFeatures bf(BasisKind::Sigmoid, 20, 100);
  CHECK(bf.rank() == 21);
  CHECK_NEAR(bf.design()(0, 0), 1.0, 0.0);
  CHECK_NEAR(bf.design()(50, 10), 1.0 / (1.0 + std::exp(-40.0 * (50.0 / 99.0 - 0.5))), 1e-15);
  const int N = 4, J = 7;
  Rng rng(7);
  std::vector<double> w(N * J * 21), q(N * 100 * J), w2(w.size());
  for (double& x : w) x = rng.normal();
  bf.evaluate(w.data(), N, J, q.data(), 2);
  bf.fit(q.data(), N, J, w2.data(), 2);
  for (size_t i = 0; i < w.size(); ++i) CHECK_NEAR(w2[i], w[i], 1e-8);
  // Joint-major layout: q[s, t, j] = sum_k Phi[t, k] w[s, j * 21 + k].
  double v = 0.0;
  for (int k = 0; k < 21; ++k) v += bf.design()(37, k) * w[1 * J * 21 + 3 * 21 + k];
  CHECK_NEAR(q[1 * 100 * J + 37 * J + 3], v, 1e-12);
}

ASSOCVAE_TEST(motion_gaussian_bases_are_normalised) {
  BasisFeatures bf(BasisKind::Gaussian, 20, 100);
  for (int t = 0; t < 100; ++t) {
    double s = 0.0;
    for (int k = 1; k <= 20; ++k) s += bf.design()(t, k);
    CHECK_NEAR(s, 1.0, 1e-14);
  }
  CHECK(bf.rank() < 21);
  // A constant trajectory is represented exactly.
  std::vector<double> q(100, 0.25), w(21), q2(100);
  bf.fit(q.data(), 1, 1, w.data(), 1);
  bf.evaluate(w.data(), 1, 1, q2.data(), 1);
  for (int t = 0; t < 100; ++t) CHECK_NEAR(q2[t], 0.25, 1e-8);  // ill-conditioned design
}

ASSOCVAE_TEST(motion_bad_parameters_throw) {
  CHECK_THROWS(BasisFeatures(BasisKind::Sigmoid, 0, 100), InvalidArgument);
  CHECK_THROWS(BasisFeatures(BasisKind::Sigmoid, 20, 1), InvalidArgument);
  CHECK_THROWS(BasisFeatures(BasisKind::Gaussian, 20, 100, -1.0), InvalidArgument);
}
