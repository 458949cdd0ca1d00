#include "ilqr/writing.hpp"

#include <algorithm>
#include <cmath>

#include "common/error.hpp"

namespace assocvae::ilqr {

void WritingCost::validate() const {
  ASSOCVAE_CHECK(weights.allFinite() && (weights.array() >= 0).all(),
                 "weights must be finite and >= 0");
  ASSOCVAE_CHECK(std::isfinite(effort) && effort >= 0, "effort must be finite and >= 0, got ",
                 effort);
  ASSOCVAE_CHECK(std::isfinite(position_scale) && position_scale > 0,
                 "position_scale must be finite and > 0, got ", position_scale);
  ASSOCVAE_CHECK(std::isfinite(dt) && dt > 0, "dt must be finite and > 0, got ", dt);
  ASSOCVAE_CHECK(std::isfinite(limit_weight) && limit_weight >= 0,
                 "limit_weight must be finite and >= 0, got ", limit_weight);
  ASSOCVAE_CHECK(std::isfinite(limit_margin) && limit_margin >= 0,
                 "limit_margin must be finite and >= 0, got ", limit_margin);
}

WritingProblem::WritingProblem(const robot::Arm& arm, const WritingCost& cost)
    : arm_(arm), cost_(cost), nq_(arm.nq()), d_(arm.create_data()) {
  cost_.validate();
  q_.setZero(nq_);
  qd_.setZero(nq_);
  tau_.setZero(nq_);
  WJ_.setZero(3, nq_);
  M_.setZero(nq_, nq_);
  D_.setZero(nq_, nq_);
  tmp_.setZero(nq_, nq_);
}

void WritingProblem::set_targets(CRef<RowMatrixXd> targets) {
  ASSOCVAE_CHECK(targets.cols() == 3, "targets: expected shape (T, 3), got (", targets.rows(), ", ",
                 targets.cols(), ")");
  ASSOCVAE_CHECK(targets.rows() >= 2, "targets: need at least 2 points, got ", targets.rows());
  ASSOCVAE_CHECK(targets.allFinite(), "targets contain NaN or Inf");
  targets_ = targets;
}

double WritingProblem::tracking(int t, CRef<Eigen::VectorXd>) {
  e_ = cost_.position_scale *
       (cost_.weights.array() * (d_.position - targets_.row(t).transpose()).array()).matrix();
  return e_.squaredNorm();
}

double WritingProblem::limit_value(CRef<Eigen::VectorXd> q) const {
  if (cost_.limit_weight == 0) return 0.0;
  double b = 0.0;
  const auto& lo = arm_.lower();
  const auto& hi = arm_.upper();
  for (int i = 0; i < nq_; ++i) {
    const double over = q[i] - (hi[i] - cost_.limit_margin);
    const double under = (lo[i] + cost_.limit_margin) - q[i];
    if (over > 0) b += over * over;
    if (under > 0) b += under * under;
  }
  return cost_.limit_weight * b;
}

void WritingProblem::limit_derivatives(CRef<Eigen::VectorXd> q, Eigen::Ref<Eigen::VectorXd> g,
                                       Eigen::Ref<Eigen::MatrixXd> H) const {
  if (cost_.limit_weight == 0) return;
  const auto& lo = arm_.lower();
  const auto& hi = arm_.upper();
  for (int i = 0; i < nq_; ++i) {
    const double over = q[i] - (hi[i] - cost_.limit_margin);
    const double under = (lo[i] + cost_.limit_margin) - q[i];
    if (over > 0) {
      g[i] += 2 * cost_.limit_weight * over;
      H(i, i) += 2 * cost_.limit_weight;
    }
    if (under > 0) {
      g[i] -= 2 * cost_.limit_weight * under;
      H(i, i) += 2 * cost_.limit_weight;
    }
  }
}

// Adds the tracking gradient / GN Hessian (q block) to g, H; needs d_.jacobian.
void WritingProblem::tracking_derivatives(int t, CRef<Eigen::VectorXd> q,
                                          Eigen::Ref<Eigen::VectorXd> g,
                                          Eigen::Ref<Eigen::MatrixXd> H) {
  tracking(t, q);
  for (int a = 0; a < 3; ++a)
    WJ_.row(a) = (cost_.position_scale * cost_.weights[a]) * d_.jacobian.row(a);
  g.noalias() += 2.0 * WJ_.transpose() * e_;
  H.noalias() += 2.0 * WJ_.transpose() * WJ_;
}

double WritingProblem::step(int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
                            Eigen::Ref<Eigen::VectorXd> x_next) {
  const int n = nq_;
  // semi-implicit Euler
  x_next.tail(n) = x.tail(n) + cost_.dt * u;
  x_next.head(n) = x.head(n) + cost_.dt * x_next.tail(n);
  q_ = x.head(n);
  arm_.forward_kinematics(q_, d_);
  double l = tracking(t, q_);
  if (cost_.effort > 0) {
    arm_.mass_times(q_, u, d_);
    l += cost_.effort * d_.tau.squaredNorm();
  }
  return l + limit_value(q_);
}

void WritingProblem::cost_terms(int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
                                double* track, double* effort, double* limits) {
  q_ = x.head(nq_);
  arm_.forward_kinematics(q_, d_);
  *track = tracking(t, q_);
  *effort = 0.0;
  if (u.size() == nq_) {
    arm_.mass_times(q_, u, d_);
    *effort = cost_.effort * d_.tau.squaredNorm();
  }
  *limits = limit_value(q_);
}

double WritingProblem::terminal(CRef<Eigen::VectorXd> x) {
  q_ = x.head(nq_);
  arm_.forward_kinematics(q_, d_);
  return tracking(horizon(), q_) + limit_value(q_);
}

void WritingProblem::step_derivatives(int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
                                      StepDerivatives& d) {
  const int n = nq_;
  const double dt = cost_.dt;
  d.fx.setIdentity();
  d.fx.topRightCorner(n, n).diagonal().setConstant(dt);
  d.fu.setZero();
  d.fu.topRows(n).diagonal().setConstant(dt * dt);
  d.fu.bottomRows(n).diagonal().setConstant(dt);

  d.lx.setZero();
  d.lxx.setZero();
  d.lux.setZero();
  q_ = x.head(n);
  arm_.jacobian(q_, d_);
  auto gq = d.lx.head(n);
  auto Hqq = d.lxx.topLeftCorner(n, n);
  tracking_derivatives(t, q_, gq, Hqq);
  limit_derivatives(q_, gq, Hqq);

  const double R = cost_.effort;
  if (R > 0) {
    arm_.mass_matrix(q_, d_);
    M_ = d_.mass;
    arm_.mass_times_derivative(q_, u, d_);
    tau_ = d_.tau;
    D_ = d_.dtau_dq;
    gq.noalias() += (2.0 * R) * D_.transpose() * tau_;
    Hqq.noalias() += (2.0 * R) * D_.transpose() * D_;
    d.lu.noalias() = (2.0 * R) * M_ * tau_;
    d.luu.noalias() = (2.0 * R) * M_ * M_;
    d.lux.leftCols(n).noalias() = (2.0 * R) * M_ * D_;
  } else {
    d.lu.setZero();
    d.luu.setZero();
  }
}

void WritingProblem::terminal_derivatives(CRef<Eigen::VectorXd> x, Eigen::Ref<Eigen::VectorXd> lx,
                                          Eigen::Ref<Eigen::MatrixXd> lxx) {
  const int n = nq_;
  lx.setZero();
  lxx.setZero();
  q_ = x.head(n);
  arm_.jacobian(q_, d_);
  tracking_derivatives(horizon(), q_, lx.head(n), lxx.topLeftCorner(n, n));
  limit_derivatives(q_, lx.head(n), lxx.topLeftCorner(n, n));
}

void WritingProblem::controls_from_path(CRef<RowMatrixXd> Q, double dt, Eigen::Ref<RowMatrixXd> U) {
  const Eigen::Index T = Q.rows();
  ASSOCVAE_CHECK(T >= 2, "path: need at least 2 points, got ", T);
  ASSOCVAE_CHECK(U.rows() == T - 1 && U.cols() == Q.cols(), "controls: expected shape (", T - 1,
                 ", ", Q.cols(), "), got (", U.rows(), ", ", U.cols(), ")");
  const double inv = 1.0 / (dt * dt);
  U.row(0) = (Q.row(1) - Q.row(0)) * inv;
  for (Eigen::Index t = 1; t + 1 < T; ++t)
    U.row(t) = (Q.row(t + 1) - 2.0 * Q.row(t) + Q.row(t - 1)) * inv;
}

void solve_writing(WritingProblem& problem, Solver& solver, CRef<RowMatrixXd> targets,
                   CRef<RowMatrixXd> q_init, WritingResult& out) {
  const robot::Arm& arm = problem.arm();
  const int n = arm.nq();
  ASSOCVAE_CHECK(q_init.rows() == targets.rows() && q_init.cols() == n, "q_init: expected shape (",
                 targets.rows(), ", ", n, "), got (", q_init.rows(), ", ", q_init.cols(), ")");
  ASSOCVAE_CHECK(q_init.allFinite(), "q_init contains NaN or Inf");
  problem.set_targets(targets);
  const Eigen::Index T = targets.rows();
  const double dt = problem.cost().dt;
  out.u.resize(T - 1, n);
  WritingProblem::controls_from_path(q_init, dt, out.u);
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(2 * n);
  x0.head(n) = q_init.row(0).transpose();
  RowMatrixXd X(T, 2 * n);
  out.report = solver.solve(problem, x0, out.u, X);
  out.initial_cost = out.report.initial_cost;
  out.q = X.leftCols(n);
  out.qd = X.rightCols(n);
  out.path.resize(T, 3);
  robot::ArmData ad = arm.create_data();
  double sum = 0.0, mx = 0.0;
  out.within_limits = true;
  out.tracking_cost = out.effort_cost = out.limit_cost = 0.0;
  Eigen::VectorXd q(n), u(n);
  for (Eigen::Index t = 0; t < T; ++t) {
    q = out.q.row(t).transpose();
    arm.forward_kinematics(q, ad);
    out.path.row(t) = ad.position.transpose();
    const double err = 1000.0 * (ad.position - targets.row(t).transpose()).norm();
    sum += err;
    mx = std::max(mx, err);
    if (!arm.within_limits(q)) out.within_limits = false;
    double a, b, c;
    Eigen::VectorXd xt = X.row(t).transpose();
    if (t + 1 < T) {
      u = out.u.row(t).transpose();
      problem.cost_terms(static_cast<int>(t), xt, u, &a, &b, &c);
    } else {
      problem.cost_terms(static_cast<int>(t), xt, Eigen::VectorXd(), &a, &b, &c);
    }
    out.tracking_cost += a;
    out.effort_cost += b;
    out.limit_cost += c;
  }
  out.mean_error_mm = sum / static_cast<double>(T);
  out.max_error_mm = mx;
}

}  // namespace assocvae::ilqr
