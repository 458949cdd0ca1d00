// Gaussian mixture models in float64: EM with full or diagonal covariances,
// PCA keeping a fraction of the variance, and Gaussian mixture regression.
//
// Mixture.  p(x) = sum_k w_k N(x; mu_k, Sigma_k), x in R^D, K components.
//   full: Sigma_k is a D x D SPD matrix, held through its lower Cholesky
//         factor L_k (Sigma_k = L_k L_k^T); with y = L_k^{-1} (x - mu_k),
//         log N(x; mu_k, Sigma_k) = -1/2 (D log 2 pi + |y|^2) - sum_d log L_k[d,d].
//   diag: Sigma_k = diag(s_k), with precisions p_k = 1 / s_k,
//         log N = -1/2 (D log 2 pi + sum_d p_kd (x_d - mu_kd)^2) + 1/2 sum_d log p_kd,
//         evaluated as two GEMMs: (x o x) p_k^T - 2 x (mu_k o p_k)^T + mu_k^2 . p_k.
//
// EM (Dempster, Laird, Rubin 1977), in scikit-learn's conventions:
//   E-step  r_ik = w_k N(x_i; k) / sum_j w_j N(x_i; j), computed in log space
//           with log-sum-exp; the mean log-likelihood l = 1/N sum_i log p(x_i).
//   M-step  n_k = sum_i r_ik + 10 eps, w_k = n_k / sum n_k, mu_k = sum_i r_ik x_i / n_k,
//           Sigma_k = sum_i r_ik (x_i - mu_k)(x_i - mu_k)^T / n_k + reg I
//           (diag: sum_i r_ik x_i^2 / n_k - mu_k^2 + reg).
//   Stop when |l_t - l_{t-1}| < tol (l_t evaluated before the t-th M-step) or
//   after max_iter iterations. Responsibilities are kept (N x K); nothing of
//   size N x K x D is ever formed: the E-step works on row chunks, the M-step
//   gathers, per component, only the rows with a non-zero responsibility
//   (exact: zero terms add nothing) and accumulates the scatter with a
//   symmetric rank-k update (its lower triangle, mirrored), or uses a dense
//   GEMM where responsibilities are dense. The full E-step's products
//   x L_k^{-T} run band by band over the depth each band needs (L_k^{-1} is
//   lower triangular). Memory O(N K + K D^2).
//
// Work is spread over the project ThreadPool; partial sums are combined in a
// fixed order, so results depend only on the inputs, the seed and the thread count.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "common/eigen.hpp"

namespace assocvae::gmm {

enum class CovType { Full, Diag };

/// Parameters of a Gaussian mixture (weights, means, covariances) plus the
/// Cholesky factors derived from them by refresh().
struct Mixture {
  CovType type = CovType::Full;
  Eigen::VectorXd weights;       ///< K, positive, summing to one
  RowMatrixXd means;             ///< K x D
  RowMatrixXd covariances;       ///< full: (K*D) x D, block k = Sigma_k; diag: K x D variances
  RowMatrixXd chol;              ///< full: (K*D) x D, block k = L_k (lower); diag: K x D precisions
  Eigen::VectorXd log_det_half;  ///< K: 1/2 log det Sigma_k

  int n_components() const { return static_cast<int>(means.rows()); }
  int n_features() const { return static_cast<int>(means.cols()); }
  /// Number of free parameters (for BIC/AIC).
  double n_parameters() const;
  /// Recompute chol and log_det_half from covariances. Where a covariance is
  /// not positive definite, `extra_reg` (times 10 on each failure) is added to
  /// its diagonal until it is; returns the number of components so repaired.
  int refresh(double extra_reg = 1e-10);
  /// Check shapes, positivity and finiteness; throws InvalidArgument.
  void validate() const;
};

/// Weighted log-densities log(w_k N(x_i; k)) into `out` (N x K) and the
/// per-sample log-likelihood log p(x_i) into `lse` (N); on return `out` holds
/// the log-responsibilities when `normalize` is true.
void weighted_log_prob(const Mixture& mix, CRef<RowMatrixXd> X, RowMatrixXd& out,
                       Eigen::VectorXd& lse, bool normalize, int threads);

/// How EM's first responsibilities are made (scikit-learn's init_params).
///   KMeans:         greedy k-means++ seeding, Lloyd to convergence (at most
///                   kmeans_iter iterations), split-and-merge moves when
///                   kmeans_refine, hard labels;
///   KMeansPlusPlus: the greedy k-means++ seeds alone, every row labelled by
///                   its nearest seed;
///   Random:         uniform random responsibilities, normalised per row;
///   RandomFromData: K distinct random rows as centres, nearest-centre labels.
/// Hard labels give one M-step; its mixture starts EM.
enum class InitMethod { KMeans, KMeansPlusPlus, Random, RandomFromData };

/// "kmeans" | "k-means++" | "random" | "random_from_data" (InvalidArgument naming
/// `init_params` otherwise).
InitMethod parse_init(const std::string& name);
const char* to_string(InitMethod m);
/// "full" | "diag" (InvalidArgument naming `covariance_type` otherwise).
CovType parse_cov_type(const std::string& name);

/// EM settings: the one definition of every default (the Python layer reads
/// them from the bound struct).
struct FitOptions {
  int max_iter = 100;
  double tol = 1e-3;
  double reg_covar = 1e-6;
  int n_init = 1;
  InitMethod init = InitMethod::KMeans;
  int kmeans_iter = 300;      ///< cap on Lloyd iterations (InitMethod::KMeans)
  double kmeans_tol = 1e-4;   ///< Lloyd stops when the centres move less (see kmeans())
  bool kmeans_refine = true;  ///< split-and-merge moves after Lloyd (see kmeans())
  std::uint64_t seed = 0;
  int threads = 0;  ///< 0: all hardware threads
  /// Throw InvalidArgument naming the first bad setting.
  void validate() const;
};

struct FitResult {
  Mixture mixture;
  bool converged = false;
  int n_iter = 0;
  double lower_bound = 0.0;     ///< mean log-likelihood at the last E-step
  std::vector<double> history;  ///< mean log-likelihood at each E-step (best run)
  int repaired = 0;             ///< covariances that needed extra regularisation
  int empty = 0;                ///< components that lost (almost) all samples
  int best_init = 0;
};

/// Progress callback: (init, iteration, mean log-likelihood); return false to stop.
using Progress = std::function<bool(int, int, double)>;

// ---------------------------------------------------------------------------
// k-means (kmeans.cpp). Squared distances are formed as
// |x - m|^2 - 2 (x - m).(c - m) + |c - m|^2 (m the column means of X, which
// keeps the cancellation small), the cross terms by the abt() GEMM kernel on
// row chunks; every row's distances, hence its label, depend only on that
// row, and every sum runs in a fixed order (row order, or fixed chunks
// combined in chunk order), so the results are the same bits for any thread
// count.

/// Greedy k-means++ seeding (Arthur and Vassilvitskii 2007, with several
/// candidates per step): the first seed uniform; then, at each step,
/// `n_trials` candidates drawn with probability proportional to D(x)^2 (the
/// squared distance to the nearest seed so far), keeping the one that lowers
/// the potential sum_i D(x_i)^2 most. n_trials <= 0: 2 + floor(log K).
/// Returns the K row indices.
std::vector<std::ptrdiff_t> kmeanspp_seeds(CRef<RowMatrixXd> X, int K, std::uint64_t seed,
                                           int threads, int n_trials = 0);

struct KMeansResult {
  std::vector<int> labels;  ///< N: nearest centre of every row (for the final centres)
  RowMatrixXd centres;      ///< K x D
  double inertia = 0.0;     ///< sum of squared distances to the nearest centre
  int n_iter = 0;           ///< Lloyd iterations run
  bool converged = false;   ///< stopped before max_iter
  int relocated = 0;        ///< empty clusters moved to far points
  int moves = 0;            ///< split-and-merge moves (kmeans() with refine)
};

/// Lloyd's k-means from the given centres (K x D): assign every row to its
/// nearest centre, move each centre to the mean of its rows (an empty cluster
/// takes the row farthest from its centre), until no label changes, or the
/// total squared centre shift is at most tol * (mean variance of X's
/// columns), or after max_iter iterations (0: labels for `centres` only).
/// Rows whose label provably cannot change (bounds on the distances to the
/// nearest and second-nearest centres, updated by how far the centres moved,
/// after Hamerly 2010) skip the distance products.
KMeansResult kmeans_from(CRef<RowMatrixXd> X, const RowMatrixXd& centres, int max_iter, double tol,
                         int threads);

/// Greedy k-means++ seeding, then Lloyd (kmeans_from). With `refine` (and
/// max_iter > 0), then up to 3 rounds of split-and-merge moves, each
/// followed by Lloyd: while the best 2-means split of one cluster lowers the
/// k-means cost more than merging the cheapest pair of two others raises it,
/// do both (at most ceil(K / 10) moves a round). Every move lowers the cost;
/// it repairs what Lloyd cannot (two centres in one cluster, one over two).
KMeansResult kmeans(CRef<RowMatrixXd> X, int K, int max_iter, double tol, std::uint64_t seed,
                    int threads, bool refine = true);

/// kmeans(...).labels.
std::vector<int> kmeans_labels(CRef<RowMatrixXd> X, int K, int kmeans_iter, std::uint64_t seed,
                               int threads, double tol = 1e-4, bool refine = true);

/// The initial responsibilities (N x K) of one EM start, by opt.init with
/// the given seed (one-hot rows for the hard-label methods).
void initial_resp(CRef<RowMatrixXd> X, int K, const FitOptions& opt, std::uint64_t seed,
                  RowMatrixXd& resp);

/// One M-step from responsibilities `resp` (N x K). Returns the number of
/// repaired covariances; `empty` receives the number of near-empty components.
int m_step(CRef<RowMatrixXd> X, const RowMatrixXd& resp, CovType type, double reg_covar,
           Mixture& mix, int threads, int* empty = nullptr);

/// Fit by EM from n_init starts made by opt.init (each with its own stream of
/// opt.seed), keeping the one with the best lower bound.
FitResult fit(CRef<RowMatrixXd> X, int K, CovType type, const FitOptions& opt,
              const Progress& progress = nullptr);

/// EM from the given mixture (no initialisation).
FitResult fit_from(CRef<RowMatrixXd> X, const Mixture& start, const FitOptions& opt,
                   const Progress& progress = nullptr);

/// Draw n samples (and their component labels) from the mixture.
void sample(const Mixture& mix, int n, std::uint64_t seed, RowMatrixXd& X,
            std::vector<int>& labels);

// ---------------------------------------------------------------------------
// PCA: X ~ mean + Z C, with C (k x D) the leading eigenvectors of the sample
// covariance S = Xc^T Xc / (N - 1) (or, when N < D, from the Gram matrix
// Xc Xc^T, equivalent to the SVD of Xc), k the least number whose explained
// variance reaches the requested fraction. Signs: the largest-magnitude entry
// of every component is positive.
struct Pca {
  Eigen::VectorXd mean;                ///< D
  RowMatrixXd components;              ///< k x D, orthonormal rows
  Eigen::VectorXd explained_variance;  ///< k (eigenvalues of S)
  double total_variance = 0.0;         ///< trace S
};

/// n_components > 0 fixes k; otherwise k is chosen by `variance` in (0, 1].
Pca pca_fit(CRef<RowMatrixXd> X, double variance, int n_components, int threads);
RowMatrixXd pca_transform(const Pca& p, CRef<RowMatrixXd> X, int threads);
RowMatrixXd pca_inverse(const Pca& p, CRef<RowMatrixXd> Z, int threads);

// ---------------------------------------------------------------------------
// Gaussian mixture regression (Ghahramani and Jordan 1994; Calinon 2007):
// with x = (x_i, x_o), p(x_o | x_i) = sum_k h_k(x_i) N(x_o; m_k(x_i), S_k),
//   h_k(x_i) = w_k N(x_i; mu_k,i, Sigma_k,ii) / sum_j (...)        (gating)
//   m_k(x_i) = mu_k,o + A_k (x_i - mu_k,i),  A_k = Sigma_k,oi Sigma_k,ii^{-1}
//   S_k      = Sigma_k,oo - A_k Sigma_k,io
// and the prediction is the mixture mean sum_k h_k m_k.
struct Gmr {
  std::vector<int> in_dims, out_dims;
  Mixture marginal;        ///< the mixture over x_i (full or diag)
  RowMatrixXd mean_out;    ///< K x O
  RowMatrixXd regression;  ///< (K*O) x I, block k = A_k (zero for diag)
  RowMatrixXd cond_cov;    ///< (K*O) x O, block k = S_k
};

Gmr gmr_build(const Mixture& mix, const std::vector<int>& in_dims,
              const std::vector<int>& out_dims);

/// Predictions (N x O); log_gating (N x K) gets log h_k(x_i) when non-null;
/// component_means (N x K*O) gets m_k(x_i) when non-null.
void gmr_predict(const Gmr& g, CRef<RowMatrixXd> X_in, RowMatrixXd& mean, RowMatrixXd* log_gating,
                 RowMatrixXd* component_means, int threads);

}  // namespace assocvae::gmm
