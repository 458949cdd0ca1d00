// PCA and Gaussian mixture regression (see gmm.hpp).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <set>

#include "common/error.hpp"
#include "common/parallel.hpp"
#include "gmm/gmm.hpp"
#include "gmm/kernel.hpp"

namespace assocvae::gmm {

namespace {
constexpr std::ptrdiff_t kRows = 512;

/// out = (X - shift) * M^T + add, over row chunks in parallel.
RowMatrixXd affine_rows(CRef<RowMatrixXd> X, const Eigen::RowVectorXd& shift, CRef<RowMatrixXd> M,
                        const Eigen::RowVectorXd& add, int threads) {
  const auto N = X.rows();
  RowMatrixXd out(N, M.rows());
  const auto nc = (N + kRows - 1) / kRows;
  ThreadPool::shared(threads).parallel_for(nc, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (auto c = b; c < e; ++c) {
      const auto r0 = c * kRows, n = std::min(kRows, N - c * kRows);
      out.middleRows(r0, n).noalias() = (X.middleRows(r0, n).rowwise() - shift) * M.transpose();
      out.middleRows(r0, n).rowwise() += add;
    }
  });
  return out;
}
}  // namespace

Pca pca_fit(CRef<RowMatrixXd> X, double variance, int n_components, int threads) {
  const auto N = X.rows(), D = X.cols();
  ASSOCVAE_CHECK(N >= 2 && D >= 1, "X: PCA needs at least 2 samples, got ", N);
  ASSOCVAE_CHECK(all_finite(X), "X: contains NaN or Inf");
  ASSOCVAE_CHECK(n_components > 0 || (variance > 0.0 && variance <= 1.0),
                 "variance: must be in (0, 1], got ", variance);
  ASSOCVAE_CHECK(n_components <= std::min(N, D),
                 "n_components: must be <= min(N, D) = ", std::min(N, D), ", got ", n_components);
  ThreadPool& pool = ThreadPool::shared(threads);
  const int T = pool.num_threads();
  const auto nc = (N + kRows - 1) / kRows;
  Pca p;
  // Mean: partial sums per slot, combined in slot order.
  std::vector<Eigen::RowVectorXd> part(T, Eigen::RowVectorXd::Zero(D));
  pool.parallel_for(nc, [&](std::ptrdiff_t b, std::ptrdiff_t e, int s) {
    for (auto c = b; c < e; ++c)
      part[s] += X.middleRows(c * kRows, std::min(kRows, N - c * kRows)).colwise().sum();
  });
  for (int t = 1; t < T; ++t) part[0] += part[t];
  p.mean = (part[0] / static_cast<double>(N)).transpose();
  const Eigen::RowVectorXd mu = p.mean.transpose();
  const double denom = static_cast<double>(N - 1);

  Eigen::VectorXd evals;
  Eigen::MatrixXd evecs;  // D x r, columns = directions, descending eigenvalue
  if (N >= D) {
    std::vector<Eigen::MatrixXd> S(T, Eigen::MatrixXd::Zero(D, D));
    pool.parallel_for(nc, [&](std::ptrdiff_t b, std::ptrdiff_t e, int s) {
      Eigen::MatrixXd xc;
      for (auto c = b; c < e; ++c) {
        const auto n = std::min(kRows, N - c * kRows);
        xc = (X.middleRows(c * kRows, n).rowwise() - mu).transpose();
        S[s].selfadjointView<Eigen::Lower>().rankUpdate(xc);
      }
    });
    for (int t = 1; t < T; ++t) S[0] += S[t];
    Eigen::MatrixXd C = S[0].selfadjointView<Eigen::Lower>();
    C /= denom;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(C);
    ASSOCVAE_CHECK(es.info() == Eigen::Success, "PCA: eigen-decomposition failed");
    evals = es.eigenvalues().reverse();
    evecs = es.eigenvectors().rowwise().reverse();
  } else {
    // N < D: eigenvectors of the Gram matrix Xc Xc^T give those of S.
    RowMatrixXd Xc = X.rowwise() - mu;
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(N, N);
    G.selfadjointView<Eigen::Lower>().rankUpdate(Xc);
    G = G.selfadjointView<Eigen::Lower>();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(G);
    ASSOCVAE_CHECK(es.info() == Eigen::Success, "PCA: eigen-decomposition failed");
    const Eigen::VectorXd g = es.eigenvalues().reverse().cwiseMax(0.0);
    const Eigen::MatrixXd U = es.eigenvectors().rowwise().reverse();
    evals = g / denom;
    evecs = Xc.transpose() * U;
    for (Eigen::Index j = 0; j < evecs.cols(); ++j) {
      const double nrm = evecs.col(j).norm();
      if (nrm > 0) evecs.col(j) /= nrm;
    }
  }
  evals = evals.cwiseMax(0.0);
  p.total_variance = evals.sum();
  Eigen::Index k = n_components;
  if (k <= 0) {
    k = 1;
    if (p.total_variance > 0) {
      double acc = 0.0;
      for (k = 0; k < evals.size();) {
        acc += evals(k++);
        if (acc >= variance * p.total_variance * (1.0 - 1e-12)) break;
      }
    }
  }
  k = std::min<Eigen::Index>(k, evecs.cols());
  p.components = evecs.leftCols(k).transpose();
  for (Eigen::Index j = 0; j < k; ++j) {
    Eigen::Index arg = 0;
    p.components.row(j).cwiseAbs().maxCoeff(&arg);
    if (p.components(j, arg) < 0) p.components.row(j) *= -1.0;
  }
  p.explained_variance = evals.head(k);
  return p;
}

RowMatrixXd pca_transform(const Pca& p, CRef<RowMatrixXd> X, int threads) {
  ASSOCVAE_CHECK(X.cols() == p.mean.size(), "X: expected ", p.mean.size(), " columns, got ",
                 X.cols());
  return affine_rows(X, p.mean.transpose(), p.components,
                     Eigen::RowVectorXd::Zero(p.components.rows()), threads);
}

RowMatrixXd pca_inverse(const Pca& p, CRef<RowMatrixXd> Z, int threads) {
  ASSOCVAE_CHECK(Z.cols() == p.components.rows(), "Z: expected ", p.components.rows(),
                 " columns, got ", Z.cols());
  const RowMatrixXd Ct = p.components.transpose();
  return affine_rows(Z, Eigen::RowVectorXd::Zero(Z.cols()), Ct, p.mean.transpose(), threads);
}

Gmr gmr_build(const Mixture& mix, const std::vector<int>& in_dims,
              const std::vector<int>& out_dims) {
  const int K = mix.n_components();
  const int D = mix.n_features();
  ASSOCVAE_CHECK(!in_dims.empty(), "in_dims: must not be empty");
  ASSOCVAE_CHECK(!out_dims.empty(), "out_dims: must not be empty");
  std::set<int> seen;
  for (int d : in_dims) {
    ASSOCVAE_CHECK(d >= 0 && d < D, "in_dims: index ", d, " out of range [0, ", D, ")");
    ASSOCVAE_CHECK(seen.insert(d).second, "in_dims: index ", d, " repeated");
  }
  for (int d : out_dims) {
    ASSOCVAE_CHECK(d >= 0 && d < D, "out_dims: index ", d, " out of range [0, ", D, ")");
    ASSOCVAE_CHECK(seen.insert(d).second, "out_dims: index ", d, " repeated or also in in_dims");
  }
  const int I = static_cast<int>(in_dims.size()), O = static_cast<int>(out_dims.size());
  Gmr g;
  g.in_dims = in_dims;
  g.out_dims = out_dims;
  g.marginal.type = mix.type;
  g.marginal.weights = mix.weights;
  g.marginal.means.resize(K, I);
  g.mean_out.resize(K, O);
  g.regression.setZero(static_cast<Eigen::Index>(K) * O, I);
  g.cond_cov.setZero(static_cast<Eigen::Index>(K) * O, O);
  g.marginal.covariances.resize(mix.type == CovType::Full ? K * I : K, I);
  for (int k = 0; k < K; ++k) {
    for (int a = 0; a < I; ++a) g.marginal.means(k, a) = mix.means(k, in_dims[a]);
    for (int a = 0; a < O; ++a) g.mean_out(k, a) = mix.means(k, out_dims[a]);
    if (mix.type == CovType::Diag) {
      for (int a = 0; a < I; ++a) g.marginal.covariances(k, a) = mix.covariances(k, in_dims[a]);
      for (int a = 0; a < O; ++a) g.cond_cov(k * O + a, a) = mix.covariances(k, out_dims[a]);
      continue;
    }
    auto S = mix.covariances.middleRows(static_cast<Eigen::Index>(k) * D, D);
    Eigen::MatrixXd Sii(I, I), Soi(O, I), Soo(O, O);
    for (int a = 0; a < I; ++a)
      for (int b = 0; b < I; ++b) Sii(a, b) = S(in_dims[a], in_dims[b]);
    for (int a = 0; a < O; ++a) {
      for (int b = 0; b < I; ++b) Soi(a, b) = S(out_dims[a], in_dims[b]);
      for (int b = 0; b < O; ++b) Soo(a, b) = S(out_dims[a], out_dims[b]);
    }
    g.marginal.covariances.middleRows(static_cast<Eigen::Index>(k) * I, I) = Sii;
    Eigen::LLT<Eigen::MatrixXd> llt(Sii);
    ASSOCVAE_CHECK(llt.info() == Eigen::Success, "mixture: input block of covariance ", k,
                   " is not positive definite");
    const Eigen::MatrixXd A = llt.solve(Soi.transpose()).transpose();  // Soi Sii^{-1}
    g.regression.middleRows(static_cast<Eigen::Index>(k) * O, O) = A;
    Eigen::MatrixXd C = Soo - A * Soi.transpose();
    g.cond_cov.middleRows(static_cast<Eigen::Index>(k) * O, O) = 0.5 * (C + C.transpose());
  }
  g.marginal.refresh(1e-10);
  return g;
}

void gmr_predict(const Gmr& g, CRef<RowMatrixXd> X_in, RowMatrixXd& mean, RowMatrixXd* log_gating,
                 RowMatrixXd* component_means, int threads) {
  const int K = g.marginal.n_components();
  const auto I = static_cast<Eigen::Index>(g.in_dims.size());
  const auto O = static_cast<Eigen::Index>(g.out_dims.size());
  ASSOCVAE_CHECK(X_in.cols() == I, "X_in: expected ", I, " columns (len(in_dims)), got ",
                 X_in.cols());
  ASSOCVAE_CHECK(all_finite(X_in), "X_in: contains NaN or Inf");
  const auto N = X_in.rows();
  RowMatrixXd lg;
  RowMatrixXd& H = log_gating ? *log_gating : lg;
  Eigen::VectorXd lse;
  weighted_log_prob(g.marginal, X_in, H, lse, true, threads);
  mean.setZero(N, O);
  if (component_means) component_means->resize(N, K * O);
  const bool diag = g.marginal.type == CovType::Diag;
  const auto nc = (N + kRows - 1) / kRows;
  ThreadPool::shared(threads).parallel_for(nc, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    RowMatrixXd mk(kRows, O);
    for (auto c = b; c < e; ++c) {
      const auto r0 = c * kRows, n = std::min(kRows, N - c * kRows);
      auto Xc = X_in.middleRows(r0, n);
      for (int k = 0; k < K; ++k) {
        auto M = mk.topRows(n);
        if (diag) {
          M.rowwise() = g.mean_out.row(k);
        } else {
          M.noalias() = (Xc.rowwise() - g.marginal.means.row(k)) *
                        g.regression.middleRows(static_cast<Eigen::Index>(k) * O, O).transpose();
          M.rowwise() += g.mean_out.row(k);
        }
        const Eigen::ArrayXd h = H.block(r0, k, n, 1).array().exp();
        mean.middleRows(r0, n).array() += M.array().colwise() * h;
        if (component_means) component_means->block(r0, k * O, n, O) = M;
      }
    }
  });
}

}  // namespace assocvae::gmm
