// Iterative LQR (iLQR) for discrete-time optimal control.
//
// Problem (horizon N control steps, states x_0 .. x_N, x_0 fixed):
//
//   minimise   J(U) = \sum_{t=0}^{N-1} l(x_t, u_t, t) + l_N(x_N)
//   subject to x_{t+1} = f(x_t, u_t, t).
//
// Each iteration linearises the dynamics (f_x, f_u) and takes a quadratic
// model of the costs (l_x, l_u, l_xx, l_uu, l_ux) around the current
// trajectory, then
//
//   backward pass   V'_x = l^N_x, V'_xx = l^N_xx at t = N, and for t = N-1 .. 0
//                   Q_x  = l_x  + f_x^T V'_x        Q_u  = l_u  + f_u^T V'_x
//                   Q_xx = l_xx + f_x^T V'_xx f_x   Q_uu = l_uu + f_u^T V'_xx f_u
//                   Q_ux = l_ux + f_u^T V'_xx f_x
//                   regularised  ~Q_uu = Q_uu + mu I            (control regularisation)
//                            or  ~Q_uu = Q_uu + mu f_u^T f_u,
//                                ~Q_ux = Q_ux + mu f_u^T f_x     (state regularisation,
//                                                                 Tassa et al. 2012)
//                   k = -~Q_uu^{-1} Q_u,  K = -~Q_uu^{-1} ~Q_ux
//                   V_x  = Q_x  + K^T Q_uu k + K^T Q_u + Q_ux^T k
//                   V_xx = Q_xx + K^T Q_uu K + K^T Q_ux + Q_ux^T K   (symmetrised)
//                   If ~Q_uu is not positive definite (Cholesky fails), mu is
//                   increased and the pass restarts.
//   forward pass    x^_0 = x_0,  u^_t = u_t + alpha k_t + K_t (x^_t - x_t),
//                   x^_{t+1} = f(x^_t, u^_t), for alpha in a decreasing
//                   sequence; a step is accepted when the actual reduction
//                   J - J^ is at least `accept_ratio` times the expected one
//                   dJ(alpha) = -(alpha \sum k^T Q_u + alpha^2/2 \sum k^T Q_uu k).
//   schedule        Levenberg-Marquardt style: mu grows by a factor that
//                   itself grows (delta <- max(d0, delta d0), mu <- max(mu_min,
//                   mu delta)) after a failed pass, a rejected step or a step
//                   accepted only with alpha <= step_increase (the model
//                   overreached), and shrinks the same way after a step with
//                   alpha >= step_decrease (mu drops to 0 below mu_min).
//                   Regularisation::Both adds mu to Q_uu and to V'_xx.
//   convergence     relative cost change |J - J^| / max(|J|, eps) < cost_tol,
//                   or the feed-forward gradient measure
//                   max_t |k_t|_inf / (|u_t|_inf + 1) < grad_tol, or the
//                   expected reduction below cost_tol * |J|.
//
// All buffers are allocated once, when the solver is sized for a problem;
// iterations do not allocate. A Solver is not thread-safe: use one per thread.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <string>
#include <vector>

#include "common/eigen.hpp"

namespace assocvae::ilqr {

/// Derivatives of one running step, written by Problem::step_derivatives.
struct StepDerivatives {
  Eigen::MatrixXd fx, fu;         ///< n x n, n x m
  Eigen::VectorXd lx, lu;         ///< n, m
  Eigen::MatrixXd lxx, luu, lux;  ///< n x n, m x m, m x n
  void resize(int n, int m);
};

/// The problem interface. Implementations may keep scratch buffers (methods
/// are not const); one instance is used by one thread at a time.
class Problem {
 public:
  virtual ~Problem() = default;
  virtual int state_dim() const = 0;
  virtual int control_dim() const = 0;
  /// Number of control steps N (states x_0 .. x_N).
  virtual int horizon() const = 0;

  /// x_next = f(x, u, t); returns the running cost l(x, u, t).
  virtual double step(int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
                      Eigen::Ref<Eigen::VectorXd> x_next) = 0;
  /// Terminal cost l_N(x).
  virtual double terminal(CRef<Eigen::VectorXd> x) = 0;

  /// Fill d.fx, d.fu, d.lx, d.lu, d.lxx, d.luu, d.lux at (x, u, t). The
  /// matrices are already sized; implementations overwrite every entry.
  virtual void step_derivatives(int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
                                StepDerivatives& d) = 0;
  /// Terminal gradient and Hessian.
  virtual void terminal_derivatives(CRef<Eigen::VectorXd> x, Eigen::Ref<Eigen::VectorXd> lx,
                                    Eigen::Ref<Eigen::MatrixXd> lxx) = 0;

  /// Optional structure hint. Return dt > 0 when the dynamics are exactly
  /// the semi-implicit double integrator on x = (q, qd), n = 2m:
  ///   f_x = [[I, dt I], [0, I]],  f_u = [[dt^2 I], [dt I]]
  /// (the fx/fu written by step_derivatives are then not read); the backward
  /// pass uses block formulas instead of dense products. 0: no structure.
  virtual double double_integrator_dt() const { return 0.0; }
};

enum class Regularisation { Control = 0, State = 1, Both = 2 };
/// "control" | "state" | "both" (InvalidArgument naming `regularisation` otherwise).
Regularisation parse_regularisation(const std::string& name);
const char* to_string(Regularisation r);

/// Solver settings: the one definition of every default (the Python layer
/// reads them from the bound struct). The defaults are those of the writing
/// problem: the paper's 25 iterations, and regularisation of the value
/// Hessian (V_xx + mu I, started at mu = 1 and scheduled with factor 1.2),
/// which keeps the feedback gains tame in the arm's null space where only
/// the effort term curves the cost.
struct Options {
  int max_iterations = 25;
  double cost_tol = 1e-7;      ///< relative cost change for convergence
  double grad_tol = 1e-6;      ///< feed-forward gradient measure for convergence
  double accept_ratio = 1e-4;  ///< actual / expected reduction needed to accept a step
  int line_search_steps = 10;  ///< alpha = alpha_decay^j, j = 0 .. steps-1
  double alpha_decay = 0.5;
  double mu_init = 1.0;  ///< initial regularisation
  double mu_min = 1e-8;
  double mu_max = 1e10;
  double mu_factor = 1.2;       ///< delta_0 of the schedule
  double step_increase = 0.99;  ///< accepted alpha <= this: raise mu (the model overreached)
  double step_decrease = 1.0;   ///< accepted alpha >= this: lower mu (the model held)
  Regularisation regularisation = Regularisation::State;
  /// Throw InvalidArgument naming the first bad setting.
  void validate() const;
};

enum class StopReason {
  CostChange = 0,           ///< relative cost change below cost_tol
  Gradient = 1,             ///< feed-forward gradient below grad_tol
  SmallReduction = 2,       ///< expected reduction negligible
  IterationLimit = 3,       ///< max_iterations reached
  RegularisationLimit = 4,  ///< mu exceeded mu_max (no descent found)
  NonFinite = 5,            ///< the initial rollout produced NaN/Inf
};
const char* to_string(StopReason r);
inline bool is_converged(StopReason r) {
  return r == StopReason::CostChange || r == StopReason::Gradient ||
         r == StopReason::SmallReduction;
}

struct Report {
  int iterations = 0;  ///< accepted + rejected iterations performed
  double initial_cost = 0.0;
  double cost = 0.0;  ///< final cost
  bool converged = false;
  StopReason reason = StopReason::IterationLimit;
  double mu = 0.0;                   ///< final regularisation
  double gradient = 0.0;             ///< last gradient measure
  int backward_passes = 0;           ///< including those restarted for a non-PD Q_uu
  int forward_passes = 0;            ///< line-search rollouts
  std::vector<double> cost_history;  ///< cost after each iteration (index 0: initial)
};

/// iLQR solver with workspaces sized for (n, m, N); resizes itself when a
/// problem of other dimensions is given (the only place it allocates).
class Solver {
 public:
  explicit Solver(Options options = {});
  const Options& options() const { return opt_; }
  void set_options(const Options& o) {
    o.validate();
    opt_ = o;
  }

  /// Optimise from x0 and the initial controls U (N x m, row t = u_t).
  /// On return U holds the optimal controls and X (N+1 x n) the states.
  Report solve(Problem& p, CRef<Eigen::VectorXd> x0, Eigen::Ref<RowMatrixXd> U,
               Eigen::Ref<RowMatrixXd> X);

  /// Feedback gains of the last backward pass (row-major m x n per step).
  const std::vector<Eigen::MatrixXd>& gains() const { return K_; }

 private:
  void resize(int n, int m, int N);
  double rollout(Problem& p, CRef<Eigen::VectorXd> x0, const RowMatrixXd& U, RowMatrixXd& X);
  void linearise(Problem& p);
  bool backward(double mu);
  void expand_double_integrator(const StepDerivatives& d, double dt);
  double forward(Problem& p, double alpha);

  Options opt_;
  int n_ = -1, m_ = -1, N_ = -1;
  RowMatrixXd X_, U_, Xn_, Un_;
  std::vector<StepDerivatives> d_;
  Eigen::VectorXd lNx_;
  Eigen::MatrixXd lNxx_;
  std::vector<Eigen::VectorXd> k_;
  std::vector<Eigen::MatrixXd> K_;
  Eigen::VectorXd Vx_, Qx_, Qu_, dx_, xt_, ut_, xn_;
  Eigen::MatrixXd Vxx_, Qxx_, Quu_, Qux_, Quur_, Quxr_, VxxFx_, VxxFu_, tmp_nn_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
  double dv1_ = 0.0, dv2_ = 0.0;
  double problem_dt_ = 0.0;
};

}  // namespace assocvae::ilqr
