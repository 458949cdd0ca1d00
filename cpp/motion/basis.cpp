#include "motion/basis.hpp"

#include <Eigen/SVD>
#include <cmath>

#include "common/error.hpp"
#include "common/parallel.hpp"

namespace assocvae::motion {

BasisFeatures::BasisFeatures(BasisKind kind, int n_basis, int n_steps, double rcond)
    : kind_(kind), K_(n_basis), T_(n_steps) {
  ASSOCVAE_CHECK(n_basis >= 1 && n_basis <= 1000, "n_basis must be in [1, 1000], got ", n_basis);
  ASSOCVAE_CHECK(n_steps >= 2 && n_steps <= 100000, "n_steps must be in [2, 100000], got ",
                 n_steps);
  ASSOCVAE_CHECK(std::isfinite(rcond) && rcond >= 0.0 && rcond < 1.0, "rcond must be in [0, 1)");
  Phi_.resize(T_, K_ + 1);
  for (int t = 0; t < T_; ++t) {
    const double z = static_cast<double>(t) / (T_ - 1);
    Phi_(t, 0) = 1.0;
    if (kind_ == BasisKind::Sigmoid) {
      const double tau = 2.0 * K_;
      for (int k = 1; k <= K_; ++k) {
        const double t0 = static_cast<double>(k) / K_;
        Phi_(t, k) = 1.0 / (1.0 + std::exp(-tau * (z - t0)));
      }
    } else {
      const double sigma = 1.0 / K_;
      double sum = 0.0;
      for (int k = 1; k <= K_; ++k) {
        const double mu = K_ == 1 ? 0.5 : 0.1 + 0.8 * (k - 1) / (K_ - 1);
        const double g = std::exp(-(z - mu) * (z - mu) / sigma);
        Phi_(t, k) = g;
        sum += g;
      }
      for (int k = 1; k <= K_; ++k) Phi_(t, k) /= sum;
    }
  }
  Eigen::MatrixXd A = Phi_;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd& s = svd.singularValues();
  const double cut = rcond * s(0);
  Eigen::VectorXd sinv = Eigen::VectorXd::Zero(s.size());
  for (int i = 0; i < s.size(); ++i)
    if (s(i) > cut) {
      sinv(i) = 1.0 / s(i);
      ++rank_;
    }
  pinv_ = svd.matrixV() * sinv.asDiagonal() * svd.matrixU().transpose();
}

void BasisFeatures::fit(const double* q, std::ptrdiff_t N, int J, double* w, int threads) const {
  ASSOCVAE_CHECK(N >= 0 && J >= 1, "fit: need N >= 0 trajectories of J >= 1 joints");
  const int W = K_ + 1;
  ThreadPool::shared(threads).parallel_for(N, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    RowMatrixXd out(W, J);
    for (std::ptrdiff_t s = b; s < e; ++s) {
      Eigen::Map<const RowMatrixXd> Q(q + s * T_ * J, T_, J);
      out.noalias() = pinv_ * Q;  // (K+1) x J
      Eigen::Map<RowMatrixXd> Wout(w + s * W * J, J, W);
      Wout = out.transpose();
    }
  });
}

void BasisFeatures::evaluate(const double* w, std::ptrdiff_t N, int J, double* q,
                             int threads) const {
  ASSOCVAE_CHECK(N >= 0 && J >= 1, "evaluate: need N >= 0 weight vectors of J >= 1 joints");
  const int W = K_ + 1;
  ThreadPool::shared(threads).parallel_for(N, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (std::ptrdiff_t s = b; s < e; ++s) {
      Eigen::Map<const RowMatrixXd> Wm(w + s * W * J, J, W);
      Eigen::Map<RowMatrixXd> Q(q + s * T_ * J, T_, J);
      Q.noalias() = Phi_ * Wm.transpose();
    }
  });
}

}  // namespace assocvae::motion
