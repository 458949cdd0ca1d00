#include "ilqr/ilqr.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.hpp"

namespace assocvae::ilqr {

void StepDerivatives::resize(int n, int m) {
  fx.setZero(n, n);
  fu.setZero(n, m);
  lx.setZero(n);
  lu.setZero(m);
  lxx.setZero(n, n);
  luu.setZero(m, m);
  lux.setZero(m, n);
}

void Options::validate() const {
  ASSOCVAE_CHECK(max_iterations >= 0, "max_iterations: must be >= 0, got ", max_iterations);
  ASSOCVAE_CHECK(cost_tol >= 0 && std::isfinite(cost_tol),
                 "cost_tol: must be finite and >= 0, got ", cost_tol);
  ASSOCVAE_CHECK(grad_tol >= 0 && std::isfinite(grad_tol),
                 "grad_tol: must be finite and >= 0, got ", grad_tol);
  ASSOCVAE_CHECK(accept_ratio >= 0 && accept_ratio < 1, "accept_ratio: must lie in [0, 1), got ",
                 accept_ratio);
  ASSOCVAE_CHECK(line_search_steps >= 1 && line_search_steps <= 10000,
                 "line_search_steps: must be in [1, 10000], got ", line_search_steps);
  ASSOCVAE_CHECK(alpha_decay > 0 && alpha_decay < 1, "alpha_decay: must lie in (0, 1), got ",
                 alpha_decay);
  ASSOCVAE_CHECK(mu_min > 0 && std::isfinite(mu_min), "mu_min: must be finite and > 0, got ",
                 mu_min);
  ASSOCVAE_CHECK(mu_max > mu_min && std::isfinite(mu_max), "mu_max: must be finite and > mu_min (",
                 mu_min, "), got ", mu_max);
  ASSOCVAE_CHECK(mu_init >= 0 && mu_init <= mu_max, "mu_init: must lie in [0, mu_max], got ",
                 mu_init);
  ASSOCVAE_CHECK(mu_factor > 1 && std::isfinite(mu_factor),
                 "mu_factor: must be finite and > 1, got ", mu_factor);
  ASSOCVAE_CHECK(step_increase >= 0 && step_increase <= 1,
                 "step_increase: must lie in [0, 1], got ", step_increase);
  ASSOCVAE_CHECK(step_decrease >= step_increase && step_decrease <= 1,
                 "step_decrease: must lie in [step_increase, 1], got ", step_decrease);
}

Regularisation parse_regularisation(const std::string& name) {
  if (name == "control") return Regularisation::Control;
  if (name == "state") return Regularisation::State;
  if (name == "both") return Regularisation::Both;
  ASSOCVAE_THROW(InvalidArgument,
                 "regularisation: must be one of 'state', 'control', 'both', got '", name, "'");
}

const char* to_string(Regularisation r) {
  switch (r) {
    case Regularisation::Control:
      return "control";
    case Regularisation::State:
      return "state";
    case Regularisation::Both:
      return "both";
  }
  return "unknown";
}

const char* to_string(StopReason r) {
  switch (r) {
    case StopReason::CostChange:
      return "relative cost change below tolerance";
    case StopReason::Gradient:
      return "gradient below tolerance";
    case StopReason::SmallReduction:
      return "expected reduction negligible";
    case StopReason::IterationLimit:
      return "iteration limit reached";
    case StopReason::RegularisationLimit:
      return "regularisation limit reached (no descent step found)";
    case StopReason::NonFinite:
      return "non-finite cost or state";
  }
  return "unknown";
}

Solver::Solver(Options options) : opt_(options) { opt_.validate(); }

void Solver::resize(int n, int m, int N) {
  if (n == n_ && m == m_ && N == N_) return;
  n_ = n;
  m_ = m;
  N_ = N;
  X_.setZero(N + 1, n);
  Xn_.setZero(N + 1, n);
  U_.setZero(N, m);
  Un_.setZero(N, m);
  d_.assign(N, StepDerivatives{});
  for (auto& d : d_) d.resize(n, m);
  lNx_.setZero(n);
  lNxx_.setZero(n, n);
  k_.assign(N, Eigen::VectorXd::Zero(m));
  K_.assign(N, Eigen::MatrixXd::Zero(m, n));
  Vx_.setZero(n);
  Qx_.setZero(n);
  Qu_.setZero(m);
  dx_.setZero(n);
  xt_.setZero(n);
  ut_.setZero(m);
  xn_.setZero(n);
  Vxx_.setZero(n, n);
  Qxx_.setZero(n, n);
  Quu_.setZero(m, m);
  Qux_.setZero(m, n);
  Quur_.setZero(m, m);
  Quxr_.setZero(m, n);
  VxxFx_.setZero(n, n);
  VxxFu_.setZero(n, m);
  tmp_nn_.setZero(n, n);
  llt_.compute(Eigen::MatrixXd::Identity(m, m));  // preallocates, with every member initialised
}

double Solver::rollout(Problem& p, CRef<Eigen::VectorXd> x0, const RowMatrixXd& U, RowMatrixXd& X) {
  X.row(0) = x0.transpose();
  double J = 0.0;
  for (int t = 0; t < N_; ++t) {
    xt_ = X.row(t).transpose();
    ut_ = U.row(t).transpose();
    J += p.step(t, xt_, ut_, xn_);
    X.row(t + 1) = xn_.transpose();
  }
  xt_ = X.row(N_).transpose();
  J += p.terminal(xt_);
  if (!std::isfinite(J) || !X.allFinite()) return std::numeric_limits<double>::infinity();
  return J;
}

void Solver::linearise(Problem& p) {
  for (int t = 0; t < N_; ++t) {
    xt_ = X_.row(t).transpose();
    ut_ = U_.row(t).transpose();
    p.step_derivatives(t, xt_, ut_, d_[t]);
  }
  xt_ = X_.row(N_).transpose();
  p.terminal_derivatives(xt_, lNx_, lNxx_);
}

// Q-function expansion for the double integrator (see Problem::double_integrator_dt),
// with V' = [[A, B], [C, D]] in blocks of the configuration/velocity halves:
//   V' f_x = [V'_{:,q}, dt V'_{:,q} + V'_{:,v}],  V' f_u = dt^2 V'_{:,q} + dt V'_{:,v},
//   f_x^T Y = [Y_q; dt Y_q + Y_v],                 f_u^T Y = dt^2 Y_q + dt Y_v.
void Solver::expand_double_integrator(const StepDerivatives& d, double dt) {
  const int m = m_;
  const double dt2 = dt * dt;
  VxxFx_.leftCols(m) = Vxx_.leftCols(m);
  VxxFx_.rightCols(m) = dt * Vxx_.leftCols(m) + Vxx_.rightCols(m);
  VxxFu_ = dt2 * Vxx_.leftCols(m) + dt * Vxx_.rightCols(m);
  Qx_.head(m) = d.lx.head(m) + Vx_.head(m);
  Qx_.tail(m) = d.lx.tail(m) + dt * Vx_.head(m) + Vx_.tail(m);
  Qu_ = d.lu + dt2 * Vx_.head(m) + dt * Vx_.tail(m);
  Qxx_.topRows(m) = d.lxx.topRows(m) + VxxFx_.topRows(m);
  Qxx_.bottomRows(m) = d.lxx.bottomRows(m) + dt * VxxFx_.topRows(m) + VxxFx_.bottomRows(m);
  Quu_ = d.luu + dt2 * VxxFu_.topRows(m) + dt * VxxFu_.bottomRows(m);
  Qux_ = d.lux + dt2 * VxxFx_.topRows(m) + dt * VxxFx_.bottomRows(m);
}

bool Solver::backward(double mu) {
  const double di_dt = problem_dt_;
  Vx_ = lNx_;
  Vxx_ = lNxx_;
  dv1_ = 0.0;
  dv2_ = 0.0;
  const bool state_reg = opt_.regularisation != Regularisation::Control;
  const bool control_reg = opt_.regularisation != Regularisation::State;
  for (int t = N_ - 1; t >= 0; --t) {
    const StepDerivatives& d = d_[t];
    if (di_dt > 0) {
      expand_double_integrator(d, di_dt);
    } else {
      VxxFx_.noalias() = Vxx_ * d.fx;
      VxxFu_.noalias() = Vxx_ * d.fu;
      Qx_ = d.lx;
      Qx_.noalias() += d.fx.transpose() * Vx_;
      Qu_ = d.lu;
      Qu_.noalias() += d.fu.transpose() * Vx_;
      Qxx_ = d.lxx;
      Qxx_.noalias() += d.fx.transpose() * VxxFx_;
      Quu_ = d.luu;
      Quu_.noalias() += d.fu.transpose() * VxxFu_;
      Qux_ = d.lux;
      Qux_.noalias() += d.fu.transpose() * VxxFx_;
    }
    Quur_ = Quu_;
    Quxr_ = Qux_;
    if (mu > 0) {
      if (state_reg && di_dt > 0) {
        // f_u^T f_u = (dt^4 + dt^2) I,  f_u^T f_x = [dt^2 I, (dt^3 + dt) I]
        const double h = di_dt, h2 = h * h;
        Quur_.diagonal().array() += mu * (h2 * h2 + h2);
        Quxr_.leftCols(m_).diagonal().array() += mu * h2;
        Quxr_.rightCols(m_).diagonal().array() += mu * (h2 * h + h);
      } else if (state_reg) {
        Quur_.noalias() += mu * (d.fu.transpose() * d.fu);
        Quxr_.noalias() += mu * (d.fu.transpose() * d.fx);
      }
      if (control_reg) Quur_.diagonal().array() += mu;
    }
    llt_.compute(Quur_);  // reads the lower triangle only
    if (llt_.info() != Eigen::Success) return false;
    Eigen::VectorXd& k = k_[t];
    Eigen::MatrixXd& K = K_[t];
    k = -Qu_;
    llt_.solveInPlace(k);
    K = -Quxr_;
    llt_.solveInPlace(K);
    if (!k.allFinite() || !K.allFinite()) return false;
    dv1_ += k.dot(Qu_);
    // Quu k reused through ut_ (size m) as scratch.
    ut_.noalias() = Quu_ * k;
    dv2_ += 0.5 * k.dot(ut_);
    // V_x = Q_x + K^T Quu k + K^T Q_u + Q_ux^T k
    Vx_ = Qx_;
    Vx_.noalias() += K.transpose() * ut_;
    Vx_.noalias() += K.transpose() * Qu_;
    Vx_.noalias() += Qux_.transpose() * k;
    // V_xx = Q_xx + K^T Quu K + K^T Q_ux + Q_ux^T K
    Vxx_ = Qxx_;
    VxxFu_.noalias() = K.transpose() * Quu_;  // n x m scratch
    Vxx_.noalias() += VxxFu_ * K;
    tmp_nn_.noalias() = K.transpose() * Qux_;
    Vxx_ += tmp_nn_;
    Vxx_ += tmp_nn_.transpose();
    tmp_nn_ = Vxx_.transpose();
    Vxx_ += tmp_nn_;
    Vxx_ *= 0.5;
  }
  return true;
}

double Solver::forward(Problem& p, double alpha) {
  Xn_.row(0) = X_.row(0);
  double J = 0.0;
  for (int t = 0; t < N_; ++t) {
    xt_ = Xn_.row(t).transpose();
    dx_ = xt_ - X_.row(t).transpose();
    ut_ = U_.row(t).transpose();
    ut_ += alpha * k_[t];
    ut_.noalias() += K_[t] * dx_;
    Un_.row(t) = ut_.transpose();
    J += p.step(t, xt_, ut_, xn_);
    if (!std::isfinite(J)) return std::numeric_limits<double>::infinity();
    Xn_.row(t + 1) = xn_.transpose();
  }
  xt_ = Xn_.row(N_).transpose();
  J += p.terminal(xt_);
  if (!std::isfinite(J) || !Xn_.allFinite()) return std::numeric_limits<double>::infinity();
  return J;
}

Report Solver::solve(Problem& p, CRef<Eigen::VectorXd> x0, Eigen::Ref<RowMatrixXd> U,
                     Eigen::Ref<RowMatrixXd> X) {
  const int n = p.state_dim(), m = p.control_dim(), N = p.horizon();
  ASSOCVAE_CHECK(n > 0 && m > 0 && N > 0, "problem dimensions must be positive (n=", n, ", m=", m,
                 ", N=", N, ")");
  ASSOCVAE_CHECK(x0.size() == n, "x0: expected ", n, " values, got ", x0.size());
  ASSOCVAE_CHECK(U.rows() == N && U.cols() == m, "U: expected shape (", N, ", ", m, "), got (",
                 U.rows(), ", ", U.cols(), ")");
  ASSOCVAE_CHECK(X.rows() == N + 1 && X.cols() == n, "X: expected shape (", N + 1, ", ", n,
                 "), got (", X.rows(), ", ", X.cols(), ")");
  ASSOCVAE_CHECK(x0.allFinite(), "x0 contains NaN or Inf");
  ASSOCVAE_CHECK(U.allFinite(), "U contains NaN or Inf");
  resize(n, m, N);
  problem_dt_ = p.double_integrator_dt();
  ASSOCVAE_CHECK(problem_dt_ >= 0 && std::isfinite(problem_dt_),
                 "double_integrator_dt must be >= 0");
  ASSOCVAE_CHECK(problem_dt_ == 0 || n == 2 * m,
                 "a double-integrator problem needs state_dim == 2 * control_dim");

  Report rep;
  rep.cost_history.reserve(opt_.max_iterations + 1);
  U_ = U;
  double J = rollout(p, x0, U_, X_);
  rep.initial_cost = J;
  rep.cost_history.push_back(J);
  if (!std::isfinite(J)) {
    rep.cost = J;
    rep.reason = StopReason::NonFinite;
    X = X_;
    return rep;
  }

  double mu = opt_.mu_init, delta = 1.0;
  const double d0 = opt_.mu_factor;
  auto increase = [&] {
    delta = std::max(d0, delta * d0);
    mu = std::max(opt_.mu_min, mu * delta);
  };
  auto decrease = [&] {
    delta = std::min(1.0 / d0, delta / d0);
    mu = mu * delta > opt_.mu_min ? mu * delta : 0.0;
  };

  StopReason reason = StopReason::IterationLimit;
  bool need_linearise = true;
  double alpha = 1.0;
  int it = 0;
  for (; it < opt_.max_iterations; ++it) {
    if (need_linearise) linearise(p);
    need_linearise = false;
    // Backward pass, raising mu until Q_uu is positive definite.
    bool ok = false;
    while (!ok) {
      ok = backward(mu);
      ++rep.backward_passes;
      if (!ok) {
        increase();
        if (mu > opt_.mu_max) break;
      }
    }
    if (!ok) {
      reason = StopReason::RegularisationLimit;
      break;
    }
    // Gradient measure.
    double g = 0.0;
    for (int t = 0; t < N_; ++t)
      g = std::max(g, k_[t].cwiseAbs().maxCoeff() / (U_.row(t).cwiseAbs().maxCoeff() + 1.0));
    rep.gradient = g;
    if (g < opt_.grad_tol && mu < 1e-3) {
      reason = StopReason::Gradient;
      rep.cost_history.push_back(J);
      ++it;
      break;
    }
    // Line search.
    bool accepted = false;
    double Jn = J, expected = 0.0;
    alpha = 1.0;
    for (int j = 0; j < opt_.line_search_steps; ++j, alpha *= opt_.alpha_decay) {
      Jn = forward(p, alpha);
      ++rep.forward_passes;
      expected = -(alpha * dv1_ + alpha * alpha * dv2_);
      if (!std::isfinite(Jn)) continue;
      const double actual = J - Jn;
      if (expected > 0 ? actual >= opt_.accept_ratio * expected : actual > 0) {
        accepted = true;
        break;
      }
    }
    if (accepted) {
      const double change = std::abs(J - Jn) / std::max(std::abs(J), 1e-300);
      X_.swap(Xn_);
      U_.swap(Un_);
      J = Jn;
      rep.cost_history.push_back(J);
      // Trust-region flavour: a full step means the model held, so loosen
      // the regularisation; a shortened step means it did not, so tighten.
      if (alpha >= opt_.step_decrease)
        decrease();
      else if (alpha <= opt_.step_increase)
        increase();
      need_linearise = true;
      if (change < opt_.cost_tol) {
        reason = StopReason::CostChange;
        ++it;
        break;
      }
    } else {
      rep.cost_history.push_back(J);
      // Expected reduction negligible: nothing left to gain at this model.
      const double full = -(dv1_ + dv2_);
      if (full >= 0 && full < opt_.cost_tol * std::max(std::abs(J), 1e-300) && mu < 1e-3) {
        reason = StopReason::SmallReduction;
        ++it;
        break;
      }
      increase();
      if (mu > opt_.mu_max) {
        reason = StopReason::RegularisationLimit;
        ++it;
        break;
      }
    }
  }
  rep.iterations = it;
  rep.cost = J;
  rep.mu = mu;
  rep.reason = reason;
  rep.converged = is_converged(reason);
  U = U_;
  X = X_;
  return rep;
}

}  // namespace assocvae::ilqr
