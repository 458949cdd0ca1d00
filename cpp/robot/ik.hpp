// Inverse kinematics by damped least squares (Levenberg-Marquardt).
//
// For a target position p* (and optionally orientation R*), each iteration
// takes the task error
//     e = [p* - p(q);  w_R * log(R* R(q)^T)]        (3 or 6 rows, base frame)
// and the step
//     dq = J^T (J J^T + lambda^2 I)^{-1} e,   lambda^2 = e.e / 2 + damping
// (Sugihara's error-dependent damping: robust far from the target, quadratic
// convergence near it), with J the matching rows of the geometric Jacobian
// (orientation rows scaled by w_R). Joint limits are respected by projection:
// joints sitting on a limit whose step points outwards are frozen and the
// step is recomputed without them; q + dq is then clamped into the limits.
// The step is scaled so that no joint moves more than max_step per iteration.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <vector>

#include "robot/arm.hpp"

namespace assocvae::robot {

/// IK settings: the one definition of every default (write_letters and the
/// Python layer read them from the bound struct).
struct IkOptions {
  int max_iterations = 200;
  double position_tolerance = 1e-7;     ///< m
  double orientation_tolerance = 1e-6;  ///< rad
  double orientation_weight = 0.1;      ///< m per rad in the task error
  double damping = 1e-8;                ///< added to lambda^2 (m^2)
  double max_step = 0.3;                ///< rad per iteration and joint
  /// Throw InvalidArgument naming the first bad setting.
  void validate() const;
};

struct IkResult {
  bool converged = false;
  int iterations = 0;
  double position_error = 0.0;     ///< |p* - p(q)| at the returned q (m)
  double orientation_error = 0.0;  ///< |log(R* R(q)^T)| at the returned q (rad)
};

/// log map of SO(3): the rotation vector w with exp([w]x) = R.
Eigen::Vector3d rotation_log(const Eigen::Matrix3d& R);

/// Preallocated IK solver for one arm (not thread-safe: one per thread).
class IkSolver {
 public:
  explicit IkSolver(const Arm& arm);

  /// Solve in place from the seed in q. R_target == nullptr: position only.
  IkResult solve(const Eigen::Vector3d& p_target, const Eigen::Matrix3d* R_target,
                 Eigen::Ref<Eigen::VectorXd> q, const IkOptions& opt);

  /// Path IK: targets is T x 3 (row-major), q_out T x n; point t is seeded
  /// with the solution of point t-1 (point 0 with q_seed). results gets T entries.
  void solve_path(const double* targets, int T, const Eigen::Matrix3d* R_target,
                  CRef<VectorXd> q_seed, double* q_out, std::vector<IkResult>& results,
                  const IkOptions& opt);

  const Arm& arm() const { return arm_; }

 private:
  const Arm& arm_;
  ArmData data_;
  Eigen::MatrixXd Jt_;
  Eigen::VectorXd e_, dq_, y_, qtmp_;
  Eigen::MatrixXd A_;
  Eigen::LDLT<Eigen::MatrixXd> ldlt_;
  std::vector<char> frozen_;
};

}  // namespace assocvae::robot
