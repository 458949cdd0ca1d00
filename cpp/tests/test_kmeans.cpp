// k-means for the GMM initialisation: greedy k-means++ seeding, Lloyd to
// convergence with pruning, the same bits for any thread count, the
// init_params methods and bad input.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <set>
#include <vector>

#include "common/error.hpp"
#include "common/random.hpp"
#include "gmm/gmm.hpp"
#include "harness.hpp"

using namespace assocvae;
using namespace assocvae::gmm;

namespace {

/// K well-separated spherical clusters (centre coordinates N(0, sep^2),
/// unit noise), the true labels in `truth`.
RowMatrixXd separated(int n, int d, int K, double sep, std::uint64_t seed,
                      std::vector<int>& truth) {
  Rng rng(seed);
  RowMatrixXd C = RowMatrixXd::NullaryExpr(K, d, [&] { return sep * rng.normal(); });
  RowMatrixXd X(n, d);
  truth.resize(n);
  for (int i = 0; i < n; ++i) {
    truth[i] = static_cast<int>(rng.below(static_cast<std::uint64_t>(K)));
    for (int j = 0; j < d; ++j)
      X(i, j) = C(truth[i], j) + rng.normal() + 100.0;  // offset: centring matters
  }
  return X;
}

/// Lloyd without pruning, for reference: labels by direct distances.
std::vector<int> nearest(const RowMatrixXd& X, const RowMatrixXd& C) {
  std::vector<int> l(X.rows());
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    Eigen::Index best = 0;
    (C.rowwise() - X.row(i)).rowwise().squaredNorm().minCoeff(&best);
    l[i] = static_cast<int>(best);
  }
  return l;
}

int n_found(const std::vector<int>& labels, const std::vector<int>& truth, int K) {
  // clusters whose majority label is not shared with another cluster's
  std::vector<std::vector<int>> cnt(K, std::vector<int>(K, 0));
  for (std::size_t i = 0; i < truth.size(); ++i) ++cnt[truth[i]][labels[i]];
  std::set<int> used;
  for (int k = 0; k < K; ++k)
    used.insert(static_cast<int>(std::max_element(cnt[k].begin(), cnt[k].end()) - cnt[k].begin()));
  return static_cast<int>(used.size());
}

}  // namespace

ASSOCVAE_TEST(kmeans_same_bits_for_any_thread_count) {
  std::vector<int> truth;
  RowMatrixXd X = separated(3000, 37, 12, 0.7, 5, truth);  // overlapping: many iterations
  const KMeansResult a = kmeans(X, 12, 300, 1e-6, 9, 1);
  CHECK(a.n_iter > 3);
  for (int t : {2, 3}) {
    const KMeansResult b = kmeans(X, 12, 300, 1e-6, 9, t);
    CHECK(b.labels == a.labels);
    CHECK((b.centres - a.centres).cwiseAbs().maxCoeff() == 0.0);
    CHECK(b.inertia == a.inertia && b.n_iter == a.n_iter);
    CHECK(kmeanspp_seeds(X, 12, 4, t) == kmeanspp_seeds(X, 12, 4, 1));
  }
  for (InitMethod m : {InitMethod::KMeans, InitMethod::KMeansPlusPlus, InitMethod::RandomFromData,
                       InitMethod::Random}) {
    FitOptions o;
    o.init = m;
    o.threads = 1;
    RowMatrixXd r1, r3;
    initial_resp(X, 12, o, 3, r1);
    o.threads = 3;
    initial_resp(X, 12, o, 3, r3);
    CHECK((r1 - r3).cwiseAbs().maxCoeff() == 0.0);
  }
}

ASSOCVAE_TEST(kmeans_lloyd_is_a_fixed_point) {
  // At convergence every row is labelled by its nearest centre and every
  // centre is the mean of its rows (the pruning changes nothing).
  std::vector<int> truth;
  RowMatrixXd X = separated(2000, 20, 8, 0.6, 6, truth);
  const KMeansResult r = kmeans(X, 8, 300, 0.0, 2, 2);
  CHECK(r.converged && r.n_iter < 300);
  CHECK(nearest(X, r.centres) == r.labels);
  for (int k = 0; k < 8; ++k) {
    Eigen::RowVectorXd s = Eigen::RowVectorXd::Zero(20);
    int n = 0;
    for (Eigen::Index i = 0; i < X.rows(); ++i)
      if (r.labels[i] == k) {
        s += X.row(i);
        ++n;
      }
    CHECK(n > 0);
    CHECK(((s / n) - r.centres.row(k)).cwiseAbs().maxCoeff() < 1e-9);
  }
  double inertia = 0.0;
  for (Eigen::Index i = 0; i < X.rows(); ++i)
    inertia += (X.row(i) - r.centres.row(r.labels[i])).squaredNorm();
  CHECK_NEAR(r.inertia, inertia, 1e-9 * inertia);
  // max_iter = 0: the labels of the seeds, no iteration
  const KMeansResult s = kmeans(X, 8, 0, 1e-4, 2, 2);
  CHECK(s.n_iter == 0);
  CHECK(nearest(X, s.centres) == s.labels);
}

ASSOCVAE_TEST(kmeans_greedy_seeding_covers_separated_clusters) {
  // One seed per cluster on well-separated data, and k-means then finds
  // them all, for every seed tried.
  const int K = 15;
  std::vector<int> truth;
  RowMatrixXd X = separated(3000, 30, K, 8.0, 7, truth);
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    const auto s = kmeanspp_seeds(X, K, seed, 2);
    std::set<int> hit;
    for (auto i : s) hit.insert(truth[i]);
    CHECK(static_cast<int>(hit.size()) == K);
    const KMeansResult r = kmeans(X, K, 300, 1e-4, seed, 2);
    CHECK(n_found(r.labels, truth, K) == K);
  }
  // The greedy step keeps the candidate lowering the potential most: with
  // one candidate per step (plain k-means++) the potential is never lower.
  RowMatrixXd Y = separated(2000, 10, 10, 1.0, 8, truth);
  auto potential = [&](const std::vector<std::ptrdiff_t>& s) {
    double p = 0.0;
    for (Eigen::Index i = 0; i < Y.rows(); ++i) {
      double m = 1e300;
      for (auto j : s) m = std::min(m, (Y.row(i) - Y.row(j)).squaredNorm());
      p += m;
    }
    return p;
  };
  double greedy = 0.0, plain = 0.0;
  for (std::uint64_t seed = 0; seed < 8; ++seed) {
    greedy += potential(kmeanspp_seeds(Y, 10, seed, 1));
    plain += potential(kmeanspp_seeds(Y, 10, seed, 1, 1));
  }
  CHECK(greedy < plain);
}

ASSOCVAE_TEST(kmeans_empty_cluster_relocated) {
  // Two centres on the same point: one cluster is empty after the first
  // assignment and takes the farthest row.
  std::vector<int> truth;
  RowMatrixXd X = separated(600, 5, 3, 10.0, 9, truth);
  RowMatrixXd C(3, 5);
  C.row(0) = X.row(0);
  C.row(1) = X.row(0);
  C.row(2) = X.row(1);
  const KMeansResult r = kmeans_from(X, C, 100, 1e-4, 2);
  CHECK(r.relocated >= 1);
  std::set<int> used(r.labels.begin(), r.labels.end());
  CHECK(used.size() == 3);
}

ASSOCVAE_TEST(kmeans_init_methods) {
  std::vector<int> truth;
  RowMatrixXd X = separated(900, 6, 4, 6.0, 10, truth);
  for (InitMethod m : {InitMethod::KMeans, InitMethod::KMeansPlusPlus, InitMethod::RandomFromData,
                       InitMethod::Random}) {
    FitOptions o;
    o.init = m;
    RowMatrixXd r;
    initial_resp(X, 4, o, 1, r);
    CHECK(r.rows() == 900 && r.cols() == 4);
    CHECK((r.rowwise().sum().array() - 1.0).abs().maxCoeff() < 1e-12);
    CHECK((r.array() >= 0.0).all());
    const bool hard = m != InitMethod::Random;
    CHECK(hard == ((r.array() == 0.0) || (r.array() == 1.0)).all());
    FitResult f = fit(X, 4, CovType::Diag, [&] {
      FitOptions q = o;
      q.seed = 2;
      q.tol = 1e-6;
      q.max_iter = 300;
      return q;
    }());
    CHECK(std::isfinite(f.lower_bound));
  }
  // "kmeans" on well-separated data: EM from it finds the four clusters
  FitOptions o;
  o.seed = 3;
  FitResult f = fit(X, 4, CovType::Diag, o);
  CHECK((f.mixture.weights.array() > 0.15).all());
}

ASSOCVAE_TEST(kmeans_bad_input) {
  std::vector<int> truth;
  RowMatrixXd X = separated(20, 3, 2, 5.0, 11, truth);
  CHECK_THROWS(kmeans(X, 21, 10, 1e-4, 0, 1), assocvae::InvalidArgument);
  CHECK_THROWS(kmeans(X, 0, 10, 1e-4, 0, 1), assocvae::InvalidArgument);
  CHECK_THROWS(kmeans(X, 2, -1, 1e-4, 0, 1), assocvae::InvalidArgument);
  CHECK_THROWS(kmeans(X, 2, 10, -1.0, 0, 1), assocvae::InvalidArgument);
  CHECK_THROWS(kmeans_from(X, RowMatrixXd::Zero(2, 4), 10, 1e-4, 1), assocvae::InvalidArgument);
  RowMatrixXd bad = X;
  bad(3, 1) = std::nan("");
  CHECK_THROWS(kmeans(bad, 2, 10, 1e-4, 0, 1), assocvae::InvalidArgument);
  // every row identical: seeding and Lloyd still give labels
  RowMatrixXd same = RowMatrixXd::Ones(30, 4);
  const KMeansResult r = kmeans(same, 3, 10, 1e-4, 0, 2);
  CHECK(r.labels.size() == 30);
  CHECK(r.inertia == 0.0);
}

ASSOCVAE_TEST(kmeans_split_merge_repairs_what_lloyd_cannot) {
  // Unit-noise clusters in 40-D, centres 3 sigma apart per coordinate: the
  // greedy seeding sometimes puts two seeds in one cluster and none in
  // another, and Lloyd keeps that; the split-and-merge rounds repair it and
  // never raise the cost.
  const int K = 20;
  std::vector<int> truth;
  RowMatrixXd X = separated(2000, 40, K, 3.0, 12, truth);
  int repaired = 0;
  for (std::uint64_t seed = 0; seed < 12; ++seed) {
    const KMeansResult plain = kmeans(X, K, 300, 1e-4, seed, 2, false);
    const KMeansResult r = kmeans(X, K, 300, 1e-4, seed, 2, true);
    CHECK(plain.moves == 0);
    CHECK(r.inertia <= plain.inertia);
    CHECK(n_found(r.labels, truth, K) == K);
    if (n_found(plain.labels, truth, K) < K) {
      CHECK(r.moves > 0);
      ++repaired;
    }
    CHECK(nearest(X, r.centres) == r.labels);
  }
  CHECK(repaired > 0);  // the data do defeat Lloyd alone
}
