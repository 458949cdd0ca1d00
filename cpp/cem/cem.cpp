#include "cem/cem.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "common/error.hpp"

namespace assocvae::cem {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

template <typename M>
void append_row(M& m, int row, const Eigen::Ref<const VectorXd>& v) {
  if (m.rows() <= row)
    m.conservativeResize(std::max<Eigen::Index>(2 * m.rows(), row + 1), m.cols());
  m.row(row) = v.transpose();
}
void append(VectorXd& v, int i, double x) {
  if (v.size() <= i) v.conservativeResize(std::max<Eigen::Index>(2 * v.size(), i + 1));
  v[i] = x;
}
}  // namespace

void Options::validate() const {
  ASSOCVAE_CHECK(samples >= 2 && samples <= 100000, "samples: must be in [2, 100000], got ",
                 samples);
  ASSOCVAE_CHECK(iterations >= 1 && iterations <= 100000,
                 "iterations: must be in [1, 100000], got ", iterations);
  if (weighting == Weighting::Elite)
    ASSOCVAE_CHECK(elite >= 0 && elite <= samples, "elite: must be in [1, samples=", samples,
                   "] (0: samples / 4, at least 2), got ", elite);
  ASSOCVAE_CHECK(std::isfinite(temperature) && temperature > 0,
                 "temperature: must be finite and > 0, got ", temperature);
  ASSOCVAE_CHECK(std::isfinite(smoothing) && smoothing > 0 && smoothing <= 1,
                 "smoothing: must be in (0, 1], got ", smoothing);
  ASSOCVAE_CHECK(std::isfinite(variance_floor) && variance_floor >= 0,
                 "variance_floor: must be finite and >= 0, got ", variance_floor);
  ASSOCVAE_CHECK(std::isfinite(std_tolerance) && std_tolerance >= 0,
                 "std_tolerance: must be finite and >= 0, got ", std_tolerance);
  ASSOCVAE_CHECK(std::isfinite(cost_tolerance) && cost_tolerance >= 0,
                 "cost_tolerance: must be finite and >= 0, got ", cost_tolerance);
  ASSOCVAE_CHECK(patience >= 0, "patience: must be >= 0, got ", patience);
}

Weighting parse_weighting(const std::string& name) {
  if (name == "elite") return Weighting::Elite;
  if (name == "exponential") return Weighting::Exponential;
  ASSOCVAE_THROW(InvalidArgument, "weighting: must be one of 'elite', 'exponential', got '", name,
                 "'");
}

const char* to_string(Weighting w) { return w == Weighting::Elite ? "elite" : "exponential"; }

CovarianceKind parse_covariance(const std::string& name) {
  if (name == "diagonal") return CovarianceKind::Diagonal;
  if (name == "full") return CovarianceKind::Full;
  ASSOCVAE_THROW(InvalidArgument, "covariance: must be one of 'diagonal', 'full', got '", name,
                 "'");
}

const char* to_string(CovarianceKind c) {
  return c == CovarianceKind::Diagonal ? "diagonal" : "full";
}

Optimizer::Optimizer(int dim, const Options& options)
    : d_(dim), opt_(options), llt_(std::max(dim, 1)), eig_(std::max(dim, 1)) {
  ASSOCVAE_CHECK(dim >= 1, "cem: dimension must be >= 1, got ", dim);
  opt_.validate();
  const int S = opt_.samples;
  mean_.resize(d_);
  std_.resize(d_);
  new_mean_.resize(d_);
  weights_.resize(S);
  costs_.resize(S);
  ranked_.resize(S);
  one_cost_.resize(1);
  samples_.resize(S, d_);
  one_.resize(1, d_);
  cov_.resize(d_, d_);
  chol_.resize(d_, d_);
  new_cov_.resize(d_, d_);
  tmp_.resize(d_, d_);
  order_.resize(S);
}

Result Optimizer::minimize(BatchCost& cost, CRef<VectorXd> mean0, CRef<VectorXd> std0) {
  ASSOCVAE_CHECK(std0.size() == d_, "cem: std0 must have ", d_, " entries, got ", std0.size());
  for (int j = 0; j < d_; ++j)
    ASSOCVAE_CHECK(std::isfinite(std0[j]) && std0[j] > 0, "cem: std0[", j,
                   "] must be finite and > 0, got ", std0[j]);
  cov_.setZero();
  cov_.diagonal() = std0.array().square().matrix();
  return run(cost, mean0);
}

Result Optimizer::minimize_full(BatchCost& cost, CRef<VectorXd> mean0, CRef<RowMatrixXd> cov0) {
  ASSOCVAE_CHECK(cov0.rows() == d_ && cov0.cols() == d_, "cem: cov0 must be (", d_, ", ", d_,
                 "), got (", cov0.rows(), ", ", cov0.cols(), ")");
  ASSOCVAE_CHECK(cov0.allFinite(), "cem: cov0 contains NaN or Inf");
  ASSOCVAE_CHECK((cov0 - cov0.transpose()).cwiseAbs().maxCoeff() <=
                     1e-9 * std::max(1.0, cov0.cwiseAbs().maxCoeff()),
                 "cem: cov0 must be symmetric");
  cov_ = cov0;
  llt_.compute(cov_);
  ASSOCVAE_CHECK(llt_.info() == Eigen::Success, "cem: cov0 must be positive definite");
  if (opt_.covariance == CovarianceKind::Diagonal) {
    // A diagonal search keeps only the variances of the starting covariance.
    tmp_ = cov_.diagonal().asDiagonal();
    cov_ = tmp_;
  }
  return run(cost, mean0);
}

double Optimizer::max_std() const { return std::sqrt(std::max(0.0, cov_.diagonal().maxCoeff())); }

void Optimizer::draw() {
  if (opt_.covariance == CovarianceKind::Diagonal) {
    for (int j = 0; j < d_; ++j) std_[j] = std::sqrt(cov_(j, j));
    for (int i = 0; i < opt_.samples; ++i)
      for (int j = 0; j < d_; ++j) samples_(i, j) = mean_[j] + std_[j] * rng_.normal();
  } else {
    llt_.compute(cov_);
    if (llt_.info() != Eigen::Success) {
      // Numerically indefinite after the floor (floor 0): fall back to the
      // eigen-decomposition with negative eigenvalues clipped at zero.
      eig_.compute(cov_);
      chol_.noalias() =
          eig_.eigenvectors() * eig_.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
    } else {
      chol_ = llt_.matrixL();
    }
    for (int i = 0; i < opt_.samples; ++i) {
      for (int j = 0; j < d_; ++j) std_[j] = rng_.normal();
      samples_.row(i) = mean_.transpose();
      samples_.row(i).noalias() += (chol_ * std_).transpose();
    }
  }
}

void Optimizer::refit() {
  const int S = opt_.samples;
  // Rank: NaN counts as +inf.
  for (int i = 0; i < S; ++i) ranked_[i] = std::isnan(costs_[i]) ? kInf : costs_[i];
  weights_.setZero();
  if (opt_.weighting == Weighting::Elite) {
    std::iota(order_.begin(), order_.end(), 0);
    const int k = opt_.elite_count();
    std::partial_sort(order_.begin(), order_.begin() + k, order_.end(), [&](int a, int b) {
      return ranked_[a] < ranked_[b] || (ranked_[a] == ranked_[b] && a < b);
    });
    int used = 0;
    for (int r = 0; r < k; ++r)
      if (std::isfinite(ranked_[order_[r]])) ++used;
    for (int r = 0; r < k; ++r)
      if (std::isfinite(ranked_[order_[r]])) weights_[order_[r]] = 1.0 / used;
  } else {
    double cmin = kInf, cmax = -kInf;
    for (int i = 0; i < S; ++i)
      if (std::isfinite(ranked_[i])) {
        cmin = std::min(cmin, ranked_[i]);
        cmax = std::max(cmax, ranked_[i]);
      }
    const double span = cmax - cmin;
    double sum = 0.0;
    for (int i = 0; i < S; ++i) {
      if (!std::isfinite(ranked_[i])) continue;
      weights_[i] = span > 0 ? std::exp(-opt_.temperature * (ranked_[i] - cmin) / span) : 1.0;
      sum += weights_[i];
    }
    weights_ /= sum;
  }
  new_mean_.noalias() = samples_.transpose() * weights_;
  new_cov_.setZero();
  for (int i = 0; i < S; ++i) {
    if (weights_[i] == 0.0) continue;
    std_ = samples_.row(i).transpose() - new_mean_;
    if (opt_.covariance == CovarianceKind::Diagonal)
      new_cov_.diagonal().array() += weights_[i] * std_.array().square();
    else
      new_cov_.noalias() += weights_[i] * std_ * std_.transpose();
  }
  const double a = opt_.smoothing;
  mean_ = a * new_mean_ + (1.0 - a) * mean_;
  cov_ = a * new_cov_ + (1.0 - a) * cov_;
  apply_floor();
}

void Optimizer::apply_floor() {
  const double f = opt_.variance_floor;
  if (opt_.covariance == CovarianceKind::Diagonal) {
    for (int j = 0; j < d_; ++j) cov_(j, j) = std::max(cov_(j, j), f);
    return;
  }
  tmp_ = 0.5 * (cov_ + cov_.transpose());
  eig_.compute(tmp_);
  if (eig_.eigenvalues().minCoeff() >= f) {
    cov_ = tmp_;
    return;
  }
  chol_.noalias() = eig_.eigenvectors() * eig_.eigenvalues().cwiseMax(f).asDiagonal();
  cov_.noalias() = chol_ * eig_.eigenvectors().transpose();
}

Result Optimizer::run(BatchCost& cost, CRef<VectorXd> mean0) {
  ASSOCVAE_CHECK(cost.dim() == d_, "cem: cost dimension ", cost.dim(), " != optimiser dimension ",
                 d_);
  ASSOCVAE_CHECK(mean0.size() == d_, "cem: mean0 must have ", d_, " entries, got ", mean0.size());
  ASSOCVAE_CHECK(mean0.allFinite(), "cem: mean0 contains NaN or Inf");
  rng_.reseed(opt_.seed);
  mean_ = mean0;
  apply_floor();

  Result res;
  const int T = opt_.iterations;
  History& h = res.history;
  h.mean.resize(T, d_);
  h.best_sample.resize(T, d_);
  h.best_sample_cost.resize(T);
  h.mean_sample_cost.resize(T);
  h.best_cost.resize(T);
  h.max_std.resize(T);

  one_.row(0) = mean_.transpose();
  cost.evaluate(one_, one_cost_);
  res.evaluations = 1;
  res.start_cost = one_cost_[0];
  res.best = mean_;
  res.best_cost = std::isnan(res.start_cost) ? kInf : res.start_cost;

  double last_improved_cost = res.best_cost;
  int stale = 0;
  int t = 0;
  for (; t < T; ++t) {
    draw();
    cost.evaluate(samples_, costs_);
    res.evaluations += opt_.samples;
    int ibest = -1;
    double sum = 0.0;
    int nfinite = 0;
    for (int i = 0; i < opt_.samples; ++i) {
      const double c = costs_[i];
      if (!std::isfinite(c)) continue;
      sum += c;
      ++nfinite;
      if (ibest < 0 || c < costs_[ibest]) ibest = i;
    }
    if (nfinite == 0)
      ASSOCVAE_THROW(Error, "cem: every cost in the batch of iteration ", t, " is NaN or Inf");
    if (costs_[ibest] < res.best_cost) {
      res.best_cost = costs_[ibest];
      res.best = samples_.row(ibest).transpose();
    }
    refit();
    append_row(h.mean, t, mean_);
    append_row(h.best_sample, t, samples_.row(ibest).transpose());
    append(h.best_sample_cost, t, costs_[ibest]);
    append(h.mean_sample_cost, t, sum / nfinite);
    append(h.best_cost, t, res.best_cost);
    const double ms = max_std();
    append(h.max_std, t, ms);

    bool stop = false;
    if (opt_.std_tolerance > 0 && ms < opt_.std_tolerance) stop = true;
    if (opt_.patience > 0) {
      if (last_improved_cost - res.best_cost >= opt_.cost_tolerance &&
          res.best_cost < last_improved_cost) {
        last_improved_cost = res.best_cost;
        stale = 0;
      } else if (++stale >= opt_.patience) {
        stop = true;
      }
    }
    if (stop) {
      res.converged = true;
      ++t;
      break;
    }
  }
  res.iterations_run = t;
  h.mean.conservativeResize(t, d_);
  h.best_sample.conservativeResize(t, d_);
  h.best_sample_cost.conservativeResize(t);
  h.mean_sample_cost.conservativeResize(t);
  h.best_cost.conservativeResize(t);
  h.max_std.conservativeResize(t);

  one_.row(0) = mean_.transpose();
  cost.evaluate(one_, one_cost_);
  res.evaluations += 1;
  res.final_mean_cost = one_cost_[0];
  if (one_cost_[0] < res.best_cost) {
    res.best_cost = one_cost_[0];
    res.best = mean_;
  }
  if (!std::isfinite(res.best_cost)) ASSOCVAE_THROW(Error, "cem: no finite cost was found");
  res.mean = mean_;
  res.covariance = cov_;
  return res;
}

}  // namespace assocvae::cem
