// The letter-writing optimal control problem (docs/design.md §6).
//
// State x = (q, qd) in R^{2n}, control u = qdd in R^n (n = 7 for Baxter),
// T target points r_0 .. r_{T-1} (T = 100), so N = T - 1 control steps and
// states x_0 .. x_{T-1}: state x_t is the arm at target t. Dynamics are the
// semi-implicit (symplectic) Euler double integrator with step dt:
//
//   qd_{t+1} = qd_t + dt u_t,     q_{t+1} = q_t + dt qd_{t+1}
//   =>  f_x = [[I, dt I], [0, I]],  f_u = [[dt^2 I], [dt I]].
//
// x_0 = (q_ik(0), 0): the IK solution at the first target, at rest.
//
// Costs (s = position_scale, W = diag(w), R = effort):
//
//   l(x_t, u_t)  = ||s W (p(q_t) - r_t)||^2 + R ||M(q_t) u_t||^2 + b(q_t),   t < N
//   l_N(x_N)     = ||s W (p(q_N) - r_N)||^2 + b(q_N)
//   b(q)         = c_lim \sum_i max(0, q_i - (hi_i - m))^2 + max(0, (lo_i + m) - q_i)^2
//
// with p(q) the tip position (metres, base frame), M(q) the joint-space
// inertia, so M(q) u is the joint torque of the motion without gravity and
// Coriolis terms, as in the paper. b is an optional joint-limit guard (zero
// strictly inside the limits shrunk by a margin m; off when c_lim = 0).
//
// Derivatives: with e = s W (p - r), J = dp/dq (3 x n), tau = M u and
// D = d(M(q) u)/dq (exact, dual numbers), the gradients are exact,
//
//   l_q = 2 (s W J)^T e + 2 R D^T tau + b_q,   l_qd = 0,   l_u = 2 R M tau,
//
// and the Hessians are Gauss-Newton (the residuals' second derivatives are
// dropped; b's Hessian is exact):
//
//   l_qq = 2 (s W J)^T (s W J) + 2 R D^T D + b_qq,   l_uu = 2 R M^2,   l_uq = 2 R M D.
//
// Units: W = diag(10, 10, 50) and R = 0.01 are the paper's numbers. With
// positions in metres (s = 1) the effort term outweighs millimetres of
// tracking error (measured: letters miss their targets by several mm); the
// default s = 1000 expresses the tracking residual in millimetres, which
// meets the 1 mm mean / 3 mm max tracking bounds with a wide margin (see
// assocvae/ilqr.py and the README section "iLQR" for the measurements).
#pragma once

#include <string>
#include <vector>

#include "common/eigen.hpp"
#include "ilqr/ilqr.hpp"
#include "robot/arm.hpp"

namespace assocvae::ilqr {

struct WritingCost {
  Eigen::Vector3d weights{10.0, 10.0, 50.0};  ///< W = diag(weights) on (x, y, z) of the base frame
  double effort = 0.01;                       ///< R
  double position_scale = 1000.0;             ///< s: residual units per metre (1000: millimetres)
  double dt = 0.01;                           ///< time step (s)
  double limit_weight = 1e6;                  ///< c_lim (0 disables the guard)
  double limit_margin = 0.01;                 ///< m (rad)
  void validate() const;
};

/// The writing problem for one letter on a given arm. Holds its own arm
/// workspaces; use one instance per thread.
class WritingProblem : public Problem {
 public:
  WritingProblem(const robot::Arm& arm, const WritingCost& cost);

  /// Set the targets (T x 3, metres, base frame); the horizon becomes T - 1.
  void set_targets(CRef<RowMatrixXd> targets);
  const RowMatrixXd& targets() const { return targets_; }
  const WritingCost& cost() const { return cost_; }
  const robot::Arm& arm() const { return arm_; }

  int state_dim() const override { return 2 * nq_; }
  int control_dim() const override { return nq_; }
  int horizon() const override { return static_cast<int>(targets_.rows()) - 1; }

  double step(int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
              Eigen::Ref<Eigen::VectorXd> x_next) override;
  double terminal(CRef<Eigen::VectorXd> x) override;
  void step_derivatives(int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
                        StepDerivatives& d) override;
  void terminal_derivatives(CRef<Eigen::VectorXd> x, Eigen::Ref<Eigen::VectorXd> lx,
                            Eigen::Ref<Eigen::MatrixXd> lxx) override;
  double double_integrator_dt() const override { return use_structure_ ? cost_.dt : 0.0; }
  /// Let the solver use the double-integrator structure (default on; off
  /// for checking it against the dense products).
  void set_use_structure(bool on) { use_structure_ = on; }

  /// The parts of the running cost at (x_t, u_t): tracking, effort, limit guard.
  void cost_terms(int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u, double* tracking,
                  double* effort, double* limits);

  /// Controls (T-1 x n) that reproduce the joint path Q (T x n) exactly
  /// under these dynamics from rest: u_0 = (q_1 - q_0)/dt^2,
  /// u_t = (q_{t+1} - 2 q_t + q_{t-1})/dt^2.
  static void controls_from_path(CRef<RowMatrixXd> Q, double dt, Eigen::Ref<RowMatrixXd> U);

 private:
  double tracking(int t, CRef<Eigen::VectorXd> q);  // uses d_.position
  double limit_value(CRef<Eigen::VectorXd> q) const;
  void limit_derivatives(CRef<Eigen::VectorXd> q, Eigen::Ref<Eigen::VectorXd> g,
                         Eigen::Ref<Eigen::MatrixXd> H) const;
  void tracking_derivatives(int t, CRef<Eigen::VectorXd> q, Eigen::Ref<Eigen::VectorXd> g,
                            Eigen::Ref<Eigen::MatrixXd> H);

  const robot::Arm& arm_;
  WritingCost cost_;
  int nq_;
  RowMatrixXd targets_;
  robot::ArmData d_;
  Eigen::VectorXd q_, qd_, tau_;
  Eigen::MatrixXd WJ_, M_, D_, tmp_;
  Eigen::Vector3d e_;
  bool use_structure_ = true;
};

/// Settings of a full writing solve: the cost and the solver (whose
/// defaults, ilqr::Options, are the writing problem's).
struct WritingOptions {
  WritingCost cost;
  Options solver;
};

/// Result of one writing solve.
struct WritingResult {
  RowMatrixXd q;     ///< T x n joint trajectory
  RowMatrixXd qd;    ///< T x n joint velocities
  RowMatrixXd u;     ///< (T-1) x n accelerations
  RowMatrixXd path;  ///< T x 3 tip positions FK(q_t)
  Report report;
  double initial_cost = 0.0;
  double tracking_cost = 0.0, effort_cost = 0.0, limit_cost = 0.0;  ///< parts of the final cost
  double mean_error_mm = 0.0, max_error_mm = 0.0;                   ///< |FK(q_t) - r_t| statistics
  bool within_limits = true;
};

/// Optimise the motion writing `targets` (T x 3) starting from the joint
/// path `q_init` (T x n, e.g. IK along the targets). Reuses `solver` and
/// `problem` (whose targets it sets), so a thread can solve many letters
/// without reallocating.
void solve_writing(WritingProblem& problem, Solver& solver, CRef<RowMatrixXd> targets,
                   CRef<RowMatrixXd> q_init, WritingResult& out);

}  // namespace assocvae::ilqr
