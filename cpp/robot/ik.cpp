#include "robot/ik.hpp"

#include <algorithm>
#include <cmath>

#include "common/error.hpp"

namespace assocvae::robot {

Eigen::Vector3d rotation_log(const Eigen::Matrix3d& R) {
  const double c = std::clamp((R.trace() - 1.0) * 0.5, -1.0, 1.0);
  const double theta = std::acos(c);
  const Eigen::Vector3d v(0.5 * (R(2, 1) - R(1, 2)), 0.5 * (R(0, 2) - R(2, 0)),
                          0.5 * (R(1, 0) - R(0, 1)));  // sin(theta) * axis
  if (theta < 1e-8) return v;
  if (theta < M_PI - 1e-4) return v * (theta / std::sin(theta));
  // Near pi: axis from the symmetric part (R + R^T)/2 = cos(t) I + (1 - cos(t)) a a^T,
  // sign from v.
  Eigen::Matrix3d B = (0.5 * (R + R.transpose()) - c * Eigen::Matrix3d::Identity()) / (1.0 - c);
  int k;
  B.diagonal().maxCoeff(&k);
  Eigen::Vector3d axis = B.col(k) / std::sqrt(std::max(B(k, k), 1e-300));
  axis.normalize();
  if (axis.dot(v) < 0) axis = -axis;
  return theta * axis;
}

IkSolver::IkSolver(const Arm& arm) : arm_(arm), data_(arm.create_data()), ldlt_(6) {
  const int n = arm.nq();
  Jt_.resize(6, n);
  e_.resize(6);
  y_.resize(6);
  dq_.resize(n);
  qtmp_.resize(n);
  A_.resize(6, 6);
  frozen_.resize(n);
}

void IkOptions::validate() const {
  ASSOCVAE_CHECK(max_iterations >= 1, "max_iterations: must be >= 1, got ", max_iterations);
  auto positive = [](double v, const char* name) {
    ASSOCVAE_CHECK(std::isfinite(v) && v > 0, name, ": must be finite and > 0, got ", v);
  };
  positive(position_tolerance, "position_tolerance");
  positive(orientation_tolerance, "orientation_tolerance");
  positive(orientation_weight, "orientation_weight");
  positive(max_step, "max_step");
  ASSOCVAE_CHECK(std::isfinite(damping) && damping >= 0, "damping: must be finite and >= 0, got ",
                 damping);
}

IkResult IkSolver::solve(const Eigen::Vector3d& p_target, const Eigen::Matrix3d* R_target,
                         Eigen::Ref<Eigen::VectorXd> q, const IkOptions& opt) {
  ASSOCVAE_CHECK(p_target.allFinite(), "IK target position contains NaN or Inf");
  ASSOCVAE_CHECK(R_target == nullptr || R_target->allFinite(),
                 "IK target orientation contains NaN or Inf");
  opt.validate();
  arm_.check_vector(q, "q_seed");
  const int n = arm_.nq();
  const int m = R_target ? 6 : 3;
  const Eigen::VectorXd& lo = arm_.lower();
  const Eigen::VectorXd& hi = arm_.upper();
  for (int i = 0; i < n; ++i) q(i) = std::clamp(q(i), lo(i), hi(i));
  IkResult res;
  auto evaluate = [&]() {
    arm_.jacobian(q, data_);
    e_.head<3>() = p_target - data_.position;
    res.position_error = e_.head<3>().norm();
    res.orientation_error = 0.0;
    if (R_target) {
      const Eigen::Vector3d w = rotation_log(*R_target * data_.rotation.transpose());
      res.orientation_error = w.norm();
      e_.tail<3>() = opt.orientation_weight * w;
    }
    return res.position_error <= opt.position_tolerance &&
           (!R_target || res.orientation_error <= opt.orientation_tolerance);
  };
  res.converged = evaluate();
  while (!res.converged && res.iterations < opt.max_iterations) {
    ++res.iterations;
    Jt_.topRows(3) = data_.jacobian.topRows(3);
    if (R_target) Jt_.bottomRows(3) = opt.orientation_weight * data_.jacobian.bottomRows(3);
    auto J = Jt_.topRows(m);
    auto e = e_.head(m);
    const double lambda2 = 0.5 * e.squaredNorm() + opt.damping;
    std::fill(frozen_.begin(), frozen_.end(), 0);
    for (int pass = 0; pass <= n; ++pass) {
      for (int i = 0; i < n; ++i)
        if (frozen_[i]) J.col(i).setZero();
      auto A = A_.topLeftCorner(m, m);
      A.noalias() = J * J.transpose();
      A.diagonal().array() += lambda2;
      ldlt_.compute(A);
      y_.head(m) = ldlt_.solve(e);
      dq_.noalias() = J.transpose() * y_.head(m);
      bool changed = false;
      for (int i = 0; i < n; ++i) {
        if (frozen_[i]) continue;
        if ((q(i) <= lo(i) && dq_(i) < 0) || (q(i) >= hi(i) && dq_(i) > 0)) {
          frozen_[i] = 1;
          changed = true;
        }
      }
      if (!changed) break;
    }
    const double biggest = dq_.cwiseAbs().maxCoeff();
    if (biggest > opt.max_step) dq_ *= opt.max_step / biggest;
    if (!(biggest > 1e-15)) {  // stalled: no admissible descent direction
      break;
    }
    for (int i = 0; i < n; ++i) q(i) = std::clamp(q(i) + dq_(i), lo(i), hi(i));
    res.converged = evaluate();
  }
  return res;
}

void IkSolver::solve_path(const double* targets, int T, const Eigen::Matrix3d* R_target,
                          CRef<VectorXd> q_seed, double* q_out, std::vector<IkResult>& results,
                          const IkOptions& opt) {
  ASSOCVAE_CHECK(T >= 1, "IK path needs at least one target");
  arm_.check_vector(q_seed, "q_seed");
  const int n = arm_.nq();
  results.resize(T);
  qtmp_ = q_seed;
  for (int t = 0; t < T; ++t) {
    const Eigen::Vector3d p(targets[3 * t], targets[3 * t + 1], targets[3 * t + 2]);
    results[t] = solve(p, R_target, qtmp_, opt);
    for (int i = 0; i < n; ++i) q_out[t * n + i] = qtmp_(i);
  }
}

}  // namespace assocvae::robot
