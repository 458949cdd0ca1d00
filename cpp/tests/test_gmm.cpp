// Gaussian mixtures, PCA and GMR in the engine: densities against the
// textbook formula, EM monotonicity, determinism, PCA reconstruction and the
// one-component GMR as the linear-Gaussian conditional.
#include <Eigen/Dense>
#include <cmath>
#include <iostream>
#include <limits>
#include <string>

#include "common/error.hpp"
#include "common/random.hpp"
#include "gmm/gmm.hpp"
#include "gmm/kernel.hpp"
#include "harness.hpp"

using namespace assocvae;
using namespace assocvae::gmm;

namespace {

RowMatrixXd two_clusters(int n, int d, std::uint64_t seed) {
  Rng rng(seed);
  RowMatrixXd X(n, d);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < d; ++j) X(i, j) = rng.normal() + (i % 2 ? 5.0 : -5.0) + 0.3 * j;
  return X;
}

Mixture random_mixture(CovType t, int K, int D, std::uint64_t seed) {
  Rng rng(seed);
  Mixture m;
  m.type = t;
  m.weights = Eigen::VectorXd::Constant(K, 1.0 / K);
  m.means = RowMatrixXd::NullaryExpr(K, D, [&] { return rng.normal(); });
  if (t == CovType::Full) {
    m.covariances.resize(K * D, D);
    for (int k = 0; k < K; ++k) {
      Eigen::MatrixXd A = Eigen::MatrixXd::NullaryExpr(D, D, [&] { return rng.normal(); });
      m.covariances.middleRows(k * D, D) = A * A.transpose() + Eigen::MatrixXd::Identity(D, D);
    }
  } else {
    m.covariances = RowMatrixXd::NullaryExpr(K, D, [&] { return 0.5 + rng.uniform(); });
  }
  m.refresh();
  return m;
}

}  // namespace

ASSOCVAE_TEST(gmm_log_density_matches_formula) {
  for (CovType t : {CovType::Full, CovType::Diag}) {
    const int K = 3, D = 4;
    Mixture m = random_mixture(t, K, D, 1);
    RowMatrixXd X = two_clusters(7, D, 2);
    RowMatrixXd out;
    Eigen::VectorXd lse;
    weighted_log_prob(m, X, out, lse, false, 2);
    for (int i = 0; i < 7; ++i) {
      double p = 0.0;
      for (int k = 0; k < K; ++k) {
        Eigen::MatrixXd S = t == CovType::Full ? Eigen::MatrixXd(m.covariances.middleRows(k * D, D))
                                               : Eigen::MatrixXd(m.covariances.row(k).asDiagonal());
        Eigen::VectorXd r = (X.row(i) - m.means.row(k)).transpose();
        const double q = r.dot(S.inverse() * r);
        const double lp =
            std::log(m.weights(k)) - 0.5 * (D * std::log(2 * M_PI) + std::log(S.determinant()) + q);
        CHECK_NEAR(out(i, k), lp, 1e-10);
        p += std::exp(lp);
      }
      CHECK_NEAR(lse(i), std::log(p), 1e-10);
    }
  }
}

ASSOCVAE_TEST(gmm_em_monotone_and_deterministic) {
  RowMatrixXd X = two_clusters(400, 3, 3);
  for (CovType t : {CovType::Full, CovType::Diag}) {
    FitOptions o;
    o.seed = 7;
    o.threads = 2;
    o.tol = 1e-8;
    FitResult a = fit(X, 3, t, o);
    FitResult b = fit(X, 3, t, o);
    CHECK(a.lower_bound == b.lower_bound);
    CHECK((a.mixture.means - b.mixture.means).cwiseAbs().maxCoeff() == 0.0);
    for (std::size_t i = 1; i < a.history.size(); ++i)
      CHECK(a.history[i] >= a.history[i - 1] - 1e-10);
    CHECK(std::abs(a.mixture.weights.sum() - 1.0) < 1e-12);
  }
}

ASSOCVAE_TEST(gmm_bad_input) {
  RowMatrixXd X = two_clusters(5, 2, 4);
  FitOptions o;
  CHECK_THROWS(fit(X, 6, CovType::Full, o), assocvae::InvalidArgument);
  X(0, 0) = std::nan("");
  CHECK_THROWS(fit(X, 2, CovType::Full, o), assocvae::InvalidArgument);
  Mixture m = random_mixture(CovType::Full, 2, 3, 5);
  CHECK_THROWS(gmr_build(m, {0, 1}, {1}), assocvae::InvalidArgument);
  CHECK_THROWS(gmr_build(m, {0, 3}, {1}), assocvae::InvalidArgument);
}

ASSOCVAE_TEST(gmm_singular_covariance_repaired) {
  RowMatrixXd X = two_clusters(50, 3, 6);
  X.col(1).setConstant(2.0);
  FitOptions o;
  o.reg_covar = 0.0;
  o.max_iter = 5;
  FitResult r = fit(X, 2, CovType::Full, o);
  CHECK(r.repaired > 0);
  CHECK(r.mixture.covariances.allFinite());
  CHECK(std::isfinite(r.lower_bound));
}

ASSOCVAE_TEST(gmm_pca_reconstructs) {
  Rng rng(8);
  RowMatrixXd Z = RowMatrixXd::NullaryExpr(200, 3, [&] { return rng.normal(); });
  RowMatrixXd A = RowMatrixXd::NullaryExpr(3, 8, [&] { return rng.normal(); });
  RowMatrixXd X = Z * A;
  X.rowwise() += Eigen::RowVectorXd::LinSpaced(8, 1, 8);
  Pca p = pca_fit(X, 0.999999, 0, 2);
  CHECK(p.components.rows() == 3);
  RowMatrixXd back = pca_inverse(p, pca_transform(p, X, 2), 2);
  CHECK((back - X).cwiseAbs().maxCoeff() < 1e-8);
  CHECK(((p.components * p.components.transpose()) - Eigen::MatrixXd::Identity(3, 3))
            .cwiseAbs()
            .maxCoeff() < 1e-10);
}

ASSOCVAE_TEST(gmm_gmr_single_component_is_conditional_gaussian) {
  Mixture m = random_mixture(CovType::Full, 1, 4, 9);
  Gmr g = gmr_build(m, {0, 2}, {1, 3});
  RowMatrixXd Xin(2, 2);
  Xin << 0.1, -0.4, 1.0, 2.0;
  RowMatrixXd mean;
  gmr_predict(g, Xin, mean, nullptr, nullptr, 1);
  Eigen::MatrixXd S = m.covariances;
  Eigen::MatrixXd Sii(2, 2), Soi(2, 2);
  const int in[2] = {0, 2}, out[2] = {1, 3};
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) {
      Sii(a, b) = S(in[a], in[b]);
      Soi(a, b) = S(out[a], in[b]);
    }
  for (int i = 0; i < 2; ++i) {
    Eigen::Vector2d dx(Xin(i, 0) - m.means(0, 0), Xin(i, 1) - m.means(0, 2));
    Eigen::Vector2d want = Eigen::Vector2d(m.means(0, 1), m.means(0, 3)) + Soi * Sii.inverse() * dx;
    CHECK_NEAR(mean(i, 0), want(0), 1e-10);
    CHECK_NEAR(mean(i, 1), want(1), 1e-10);
  }
}

ASSOCVAE_TEST(gmm_abt_kernel_matches_eigen) {
  for (int m : {1, 5, 6, 13}) {
    RowMatrixXd A = RowMatrixXd::Random(m, 300), B = RowMatrixXd::Random(19, 300);
    PackedBt P;
    P.pack(B);
    RowMatrixXd C(m, 21);
    C.setConstant(7.0);
    abt(A.data(), A.cols(), m, P, C.data(), C.cols());
    RowMatrixXd want = A * B.transpose();
    CHECK((C.leftCols(19) - want).cwiseAbs().maxCoeff() < 1e-11);
    CHECK((C.rightCols(2).array() == 7.0).all());  // columns beyond n untouched
  }
}

namespace {

// Plain triple-loop A B^T in long double: the reference for the kernels.
RowMatrixXd reference_abt(const RowMatrixXd& A, const RowMatrixXd& B) {
  RowMatrixXd C(A.rows(), B.rows());
  for (Eigen::Index i = 0; i < A.rows(); ++i)
    for (Eigen::Index j = 0; j < B.rows(); ++j) {
      long double s = 0;
      for (Eigen::Index p = 0; p < A.cols(); ++p) s += static_cast<long double>(A(i, p)) * B(j, p);
      C(i, j) = static_cast<double>(s);
    }
  return C;
}

// C = A B^T with the given kernel, into a wider buffer (ldc = n + 3) filled
// with a sentinel: returns false if anything outside the m x n block moved.
bool run_abt(AbtIsa isa, const RowMatrixXd& A, const RowMatrixXd& B, RowMatrixXd& C) {
  PackedBt P;
  P.pack(B, isa);
  CHECK(P.isa() == isa);
  const auto m = A.rows(), n = B.rows();
  RowMatrixXd buf = RowMatrixXd::Constant(m + 1, n + 3, -3.25);
  abt(A.data(), A.cols(), m, P, buf.data(), buf.cols());
  C = buf.topLeftCorner(m, n);
  return (buf.rightCols(3).array() == -3.25).all() && (buf.bottomRows(1).array() == -3.25).all();
}

}  // namespace

ASSOCVAE_TEST(gmm_abt_avx512_matches_reference) {
  if (!abt_isa_supported(AbtIsa::Avx512)) {
    std::cout << "  (skipped: this CPU has no AVX-512F)\n";
    return;
  }
  CHECK(abt_best_isa() == AbtIsa::Avx512);
  CHECK(std::string(abt_isa()) == "avx512");
  // m, n, k off the 14-row tiles, 16-wide panels and 256-deep blocks
  // (k = 1 and k < 256 included), and m past one 336-row A block.
  const int sizes[][3] = {{1, 1, 1},     {1, 17, 3},   {13, 16, 255},  {15, 31, 257},
                          {29, 47, 600}, {3, 350, 70}, {341, 23, 513}, {14, 8, 256}};
  for (const auto& s : sizes) {
    const int m = s[0], n = s[1], k = s[2];
    RowMatrixXd A = RowMatrixXd::Random(m, k), B = RowMatrixXd::Random(n, k), C;
    CHECK(run_abt(AbtIsa::Avx512, A, B, C));
    const RowMatrixXd want = reference_abt(A, B);
    CHECK((C - want).cwiseAbs().maxCoeff() < 1e-13 * k);
    if (abt_isa_supported(AbtIsa::Avx2)) {
      // Same FMA chains over the same depth blocks: identical results.
      RowMatrixXd C2;
      CHECK(run_abt(AbtIsa::Avx2, A, B, C2));
      CHECK((C2.array() == C.array()).all());
    }
    // Any row split gives the same bits (rows 0..s-1, then the rest).
    if (m > 1) {
      PackedBt P;
      P.pack(B, AbtIsa::Avx512);
      const int split = m / 2 + 1;
      RowMatrixXd D(m, n);
      abt(A.data(), k, split, P, D.data(), n);
      abt(A.data() + split * k, k, m - split, P, D.data() + split * n, n);
      CHECK((D.array() == C.array()).all());
    }
  }
}

ASSOCVAE_TEST(gmm_abt_window_gives_the_bits_of_abt) {
  // Windows of rows [j0, j1) and depth kd of a packed B, on every kernel:
  // with kd the whole depth the columns of abt() exactly; with B's window
  // rows zero past kd (a lower-triangular B, as the full-covariance E-step
  // packs) the same values from the shorter product (Eigen: to rounding).
  // Nothing outside the window's columns of C is written; windows off the
  // panel grid, past B's rows or past its depth are refused.
  Rng rng(11);
  for (const int k : {7, 200, 257, 600}) {
    const int m = 29, n = 2 * k / 3 + 5;
    RowMatrixXd A = RowMatrixXd::NullaryExpr(m, k, [&] { return rng.normal(); });
    RowMatrixXd B = RowMatrixXd::NullaryExpr(n, k, [&] { return rng.normal(); });
    RowMatrixXd T = B;  // row j zero past column j
    for (int j = 0; j < n; ++j)
      for (int p = j + 1; p < k; ++p) T(j, p) = 0.0;
    for (AbtIsa isa : {AbtIsa::Avx512, AbtIsa::Avx2, AbtIsa::Eigen}) {
      if (!abt_isa_supported(isa)) continue;
      PackedBt P, PT;
      P.pack(B, isa);
      PT.pack(T, isa);
      const std::ptrdiff_t step = std::max<std::ptrdiff_t>(P.panel(), 1);
      RowMatrixXd full(m, n), fullT(m, n);
      abt(A.data(), k, m, P, full.data(), n);
      abt(A.data(), k, m, PT, fullT.data(), n);
      for (std::ptrdiff_t j0 = 0; j0 < n; j0 += 3 * step) {
        const std::ptrdiff_t j1 = std::min<std::ptrdiff_t>(n, j0 + 2 * step + 3), w = j1 - j0;
        RowMatrixXd buf = RowMatrixXd::Constant(m, w + 2, -3.25);
        abt_window(A.data(), k, m, P, j0, j1, k, buf.data(), buf.cols());
        // Eigen blocks a narrower product differently: the same values to rounding.
        const double tol = isa == AbtIsa::Eigen ? 1e-13 * k : 0.0;
        CHECK((buf.leftCols(w) - full.middleCols(j0, w)).cwiseAbs().maxCoeff() <= tol);
        CHECK((buf.rightCols(2).array() == -3.25).all());
        const std::ptrdiff_t kd = std::min<std::ptrdiff_t>(k, j1);
        buf.setConstant(-3.25);
        abt_window(A.data(), k, m, PT, j0, j1, kd, buf.data(), buf.cols());
        CHECK((buf.leftCols(w) - fullT.middleCols(j0, w)).cwiseAbs().maxCoeff() <= tol);
        CHECK((buf.rightCols(2).array() == -3.25).all());
      }
      if (step > 1) {
        RowMatrixXd buf(m, n);
        CHECK_THROWS(abt_window(A.data(), k, m, P, 1, n, k, buf.data(), n),
                     assocvae::InvalidArgument);
      }
      RowMatrixXd buf(m, n);
      CHECK_THROWS(abt_window(A.data(), k, m, P, 0, n + 1, k, buf.data(), n),
                   assocvae::InvalidArgument);
      CHECK_THROWS(abt_window(A.data(), k, m, P, 0, n, k + 1, buf.data(), n),
                   assocvae::InvalidArgument);
    }
  }
}

ASSOCVAE_TEST(gmm_abt_sq_matches_explicit_product) {
  // [X o X, X] B^T with many exact zeros in X (whole columns, whole rows,
  // scattered), odd sizes, rows past one A block: the same bits as abt() on
  // the explicit product with the dense kernels (skipped terms are zeros),
  // and close to the long-double reference.
  const int sizes[][3] = {{1, 1, 1}, {13, 17, 9}, {29, 33, 130}, {140, 350, 131}, {341, 19, 70}};
  Rng rng(5);
  for (const auto& s : sizes) {
    const int m = s[0], n = s[1], D = s[2];
    RowMatrixXd X =
        RowMatrixXd::NullaryExpr(m, D, [&] { return rng.uniform() < 0.6 ? 0.0 : rng.normal(); });
    for (int d = 0; d < D; d += 3) X.col(d).setZero();
    if (m > 3) X.row(2).setZero();
    RowMatrixXd A(m, 2 * D);
    A << X.cwiseAbs2(), X;
    RowMatrixXd B = RowMatrixXd::Random(n, 2 * D);
    const RowMatrixXd want = reference_abt(A, B);
    for (AbtIsa isa : {AbtIsa::Avx512, AbtIsa::Avx2, AbtIsa::Eigen}) {
      if (!abt_isa_supported(isa)) continue;
      PackedBt P;
      P.pack(B, isa);
      RowMatrixXd buf = RowMatrixXd::Constant(m, n + 2, -3.25), dense(m, n);
      abt_sq(X.data(), X.cols(), m, P, buf.data(), buf.cols());
      CHECK((buf.rightCols(2).array() == -3.25).all());
      abt(A.data(), A.cols(), m, P, dense.data(), n);
      CHECK((buf.leftCols(n).array() == dense.array()).all());
      CHECK((buf.leftCols(n) - want).cwiseAbs().maxCoeff() < 1e-13 * 2 * D);
    }
  }
}

ASSOCVAE_TEST(gmm_estep_rows_matches_scalar_formula) {
  // Rows with large spreads (most terms far below e^-708), a constant row,
  // a -inf log-density and a K that is not a multiple of 8.
  const int n = 6, K = 37;
  Rng rng(11);
  RowMatrixXd O = RowMatrixXd::NullaryExpr(n, K, [&] { return 800.0 * rng.normal(); });
  O.row(1).setConstant(-2.0);
  O(2, 3) = std::numeric_limits<double>::infinity();  // log-density -inf
  Eigen::VectorXd c = Eigen::VectorXd::NullaryExpr(K, [&] { return rng.normal(); });
  Eigen::VectorXd ld = Eigen::VectorXd::NullaryExpr(K, [&] { return rng.normal(); });
  Eigen::VectorXd lw = Eigen::VectorXd::NullaryExpr(K, [&] { return -std::abs(rng.normal()); });
  for (int mode : {0, 1, 2}) {
    RowMatrixXd R = O;
    Eigen::VectorXd lse(n);
    estep_rows(R.data(), n, K, K, c.data(), ld.data(), lw.data(), 3.5, mode, lse.data());
    for (int i = 0; i < n; ++i) {
      Eigen::ArrayXd v(K);
      for (int k = 0; k < K; ++k) v(k) = -0.5 * (O(i, k) + c(k)) - 3.5 - ld(k) + lw(k);
      const double m = v.maxCoeff();
      const double s = m + std::log((v - m).exp().sum());
      CHECK_NEAR(lse(i), s, 1e-12 * std::max(1.0, std::abs(s)));
      for (int k = 0; k < K; ++k) {
        const double want = mode == 0   ? v(k)
                            : mode == 1 ? v(k) - s
                                        : (v(k) - s < -690.0 ? 0.0 : std::exp(v(k) - s));
        if (std::isinf(want)) {
          CHECK(R(i, k) == want);
        } else {
          const double tol =
              mode == 2 ? 1e-14 + 1e-12 * want : 1e-12 * std::max(1.0, std::abs(want));
          CHECK_NEAR(R(i, k), want, tol);
        }
      }
    }
  }
}
