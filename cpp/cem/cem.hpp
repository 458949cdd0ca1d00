// The cross-entropy method (de Boer et al. 2005) over R^d with a Gaussian
// proposal and batched cost evaluation.
//
// Each iteration t draws S samples z_i ~ N(mu_t, Sigma_t), evaluates their
// costs c_i in one batch, and refits the proposal from weights w_i:
//
//   elite (top-k):  w_i = 1/k for the k cheapest samples, 0 otherwise;
//   exponential  :  w_i ∝ exp(-h (c_i - c_min) / (c_max - c_min))   (PI-BB style,
//                   uniform when every cost is equal);
//
//   mu'    = sum_i w_i z_i,
//   Sigma' = sum_i w_i (z_i - mu')(z_i - mu')^T   (only the diagonal when diagonal),
//   mu_{t+1}    = a mu' + (1 - a) mu_t,
//   Sigma_{t+1} = a Sigma' + (1 - a) Sigma_t,      a = smoothing in (0, 1],
//
// then floors the covariance: diagonal variances (or, for a full covariance,
// the eigenvalues) below `variance_floor` are raised to it, so that the
// proposal never collapses to a point before the iteration cap.
//
// The search stops after `iterations` iterations, or earlier when the largest
// proposal standard deviation falls below `std_tolerance` or the best cost has
// improved by less than `cost_tolerance` over `patience` consecutive
// iterations. The starting mean and the final mean are evaluated too, and the
// best point ever evaluated is returned. Costs that are NaN rank last (as
// +inf); a batch with no finite cost is an error.
//
// Randomness comes from the project's portable Rng only: one seed gives one
// result on every platform. The optimiser preallocates everything it needs at
// construction; `minimize` does not allocate inside the iteration loop (beyond
// what the cost callback does) except to grow the history it returns.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cstdint>
#include <string>
#include <vector>

#include "common/eigen.hpp"
#include "common/random.hpp"

namespace assocvae::cem {

/// A cost evaluated for a batch of points: rows of z (S, d) -> S costs.
/// Implementations may keep mutable workspaces (one instance per thread).
class BatchCost {
 public:
  virtual ~BatchCost() = default;
  /// Dimension d of the search space.
  virtual int dim() const = 0;
  /// Write cost(z.row(i)) into costs[i] for every row i; z.rows() <= the
  /// largest batch the optimiser asks for (samples or 1).
  virtual void evaluate(CRef<RowMatrixXd> z, Eigen::Ref<VectorXd> costs) = 0;
};

enum class Weighting { Elite, Exponential };
enum class CovarianceKind { Diagonal, Full };
/// "elite" | "exponential" (InvalidArgument naming `weighting` otherwise).
Weighting parse_weighting(const std::string& name);
const char* to_string(Weighting w);
/// "diagonal" | "full" (InvalidArgument naming `covariance` otherwise).
CovarianceKind parse_covariance(const std::string& name);
const char* to_string(CovarianceKind c);

struct Options {
  int samples = 20;     ///< S, samples per iteration (>= 2)
  int iterations = 20;  ///< iteration cap (>= 1)
  Weighting weighting = Weighting::Elite;
  int elite = 0;              ///< k for elite selection, 1 <= k <= S (k >= 2 to refit a spread);
                              ///< 0: max(2, S / 4) (see elite_count())
  double temperature = 10.0;  ///< h for exponential weighting (> 0)
  CovarianceKind covariance = CovarianceKind::Diagonal;
  double smoothing = 1.0;        ///< a in (0, 1]: 1 = no smoothing
  double variance_floor = 1e-6;  ///< lower bound on variances / eigenvalues (>= 0)
  double std_tolerance = 0.0;    ///< stop when max std < this (0 disables)
  double cost_tolerance = 0.0;   ///< stop when best improves < this over `patience` iterations
  int patience = 0;              ///< 0 disables the cost test
  std::uint64_t seed = 0;

  /// Throw InvalidArgument naming the first bad setting.
  void validate() const;
  /// The number of elite samples used: `elite`, or max(2, samples / 4) when 0.
  int elite_count() const { return elite > 0 ? elite : (samples / 4 > 2 ? samples / 4 : 2); }
};

/// One row per iteration that ran (t = 0 .. iterations_run - 1).
struct History {
  RowMatrixXd mean;           ///< (T, d): proposal mean after the refit of iteration t
  RowMatrixXd best_sample;    ///< (T, d): cheapest sample drawn at iteration t
  VectorXd best_sample_cost;  ///< (T): its cost
  VectorXd mean_sample_cost;  ///< (T): average finite cost of the samples at iteration t
  VectorXd best_cost;         ///< (T): best cost so far (starting mean included)
  VectorXd max_std;           ///< (T): largest proposal standard deviation after the refit
};

struct Result {
  VectorXd best;  ///< best point evaluated (start, samples, final mean)
  double best_cost = 0.0;
  VectorXd mean;            ///< final proposal mean
  RowMatrixXd covariance;   ///< final proposal covariance (d, d)
  double start_cost = 0.0;  ///< cost of the starting mean
  double final_mean_cost = 0.0;
  int iterations_run = 0;
  bool converged = false;  ///< stopped by a tolerance test before the cap
  long evaluations = 0;    ///< number of cost evaluations (points)
  History history;
};

/// Cross-entropy minimiser for a fixed dimension and options; owns its
/// workspaces, so use one instance per thread.
class Optimizer {
 public:
  Optimizer(int dim, const Options& options);

  int dim() const { return d_; }
  const Options& options() const { return opt_; }

  /// Minimise `cost` starting from N(mean0, diag(std0^2)).
  Result minimize(BatchCost& cost, CRef<VectorXd> mean0, CRef<VectorXd> std0);
  /// Minimise `cost` starting from N(mean0, cov0) (cov0 symmetric positive definite).
  Result minimize_full(BatchCost& cost, CRef<VectorXd> mean0, CRef<RowMatrixXd> cov0);

 private:
  Result run(BatchCost& cost, CRef<VectorXd> mean0);
  void draw();
  void refit();
  void apply_floor();
  double max_std() const;

  int d_;
  Options opt_;
  Rng rng_;
  // workspaces
  VectorXd mean_, std_, weights_, costs_, ranked_, one_cost_, new_mean_;
  RowMatrixXd samples_, one_;
  MatrixXd cov_, chol_, new_cov_, tmp_;
  std::vector<int> order_;
  Eigen::LLT<MatrixXd> llt_;
  Eigen::SelfAdjointEigenSolver<MatrixXd> eig_;
};

}  // namespace assocvae::cem
