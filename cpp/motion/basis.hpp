// Basis-function encoding of joint trajectories (the motion features x_m).
//
// A trajectory of one joint sampled at T phases z_t = t / (T - 1), t = 0..T-1,
// is approximated as
//     q(z) ~ w_0 + sum_{k=1..K} w_k phi_k(z)
// with either
//   sigmoid bases   phi_k(z) = 1 / (1 + exp(-tau (z - t0_k))), tau = 2K,
//                   t0_k = k / K (evenly spaced in [1/K, 1]), or
//   Gaussian bases  psi_k(z) = exp(-(z - mu_k)^2 / sigma), mu_k evenly spaced
//                   in [0.1, 0.9], sigma = 1/K, normalised:
//                   phi_k(z) = psi_k(z) / sum_j psi_j(z).
// Phi is the T x (K+1) design matrix [1, phi_1(z), ..., phi_K(z)]. Fitting is
// the minimum-norm least-squares solution w = Phi^+ q, with the pseudo-inverse
// Phi^+ precomputed once by a singular value decomposition (singular values
// below rcond * s_max are dropped; the normalised Gaussian bases sum to one,
// so with the offset column their design matrix is rank-deficient by one).
//
// Weight layout for a trajectory with J joints: joint-major,
//     w[j * (K+1) + 0]      = offset of joint j,
//     w[j * (K+1) + k]      = weight of basis k (1..K) of joint j,
// so K = 20, J = 7 gives the 147-dimensional x_m.
#pragma once

#include <Eigen/Core>

#include "common/eigen.hpp"

namespace assocvae::motion {

enum class BasisKind { Sigmoid, Gaussian };

class BasisFeatures {
 public:
  BasisFeatures(BasisKind kind, int n_basis, int n_steps, double rcond = 1e-10);

  BasisKind kind() const { return kind_; }
  int n_basis() const { return K_; }
  int n_steps() const { return T_; }
  /// Weights per joint: n_basis + 1.
  int n_weights() const { return K_ + 1; }
  /// T x (K+1) design matrix.
  const RowMatrixXd& design() const { return Phi_; }
  /// (K+1) x T pseudo-inverse.
  const RowMatrixXd& pinv() const { return pinv_; }
  /// Numerical rank of the design matrix.
  int rank() const { return rank_; }

  /// q: N x T x J (row-major) -> w: N x (J (K+1)) joint-major. Threads over N.
  void fit(const double* q, std::ptrdiff_t N, int J, double* w, int threads) const;
  /// w: N x (J (K+1)) -> q: N x T x J.
  void evaluate(const double* w, std::ptrdiff_t N, int J, double* q, int threads) const;

 private:
  BasisKind kind_;
  int K_, T_;
  int rank_ = 0;
  RowMatrixXd Phi_, pinv_;
};

}  // namespace assocvae::motion
