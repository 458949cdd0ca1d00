// General iLQR: linear-quadratic problems against the directly solved QP,
// a nonlinear pendulum swing-up, derivative checks and workspace allocation.
#include <Eigen/Dense>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <string>

#include "alloc_counter.hpp"
#include "common/error.hpp"
#include "harness.hpp"
#include "ilqr/ilqr.hpp"
#include "ilqr/numdiff.hpp"

using namespace assocvae;
using namespace assocvae::ilqr;

// allocations are counted by the test binary (alloc_counter.cpp)
namespace {
std::atomic<long>& g_allocs = assocvae::test::allocations;
}  // namespace

namespace {

// x' = A x + B u;  l = 1/2 (x-r_t)^T Q (x-r_t) + 1/2 u^T R u;  l_N = 1/2 (x-r_N)^T Qf (x-r_N).
struct LQ : Problem {
  Eigen::MatrixXd A, B, Q, R, Qf, Rref;  // Rref: (N+1) x n references
  int N;
  LQ(int n, int m, int N_) : N(N_) {
    A = Eigen::MatrixXd::Identity(n, n);
    for (int i = 0; i + 1 < n; ++i) A(i, i + 1) = 0.1;
    A(n - 1, 0) = -0.05;
    B = Eigen::MatrixXd::Zero(n, m);
    for (int j = 0; j < m; ++j) B(n - 1 - j, j) = 0.1, B(0, j) = 0.02 * (j + 1);
    Q = Eigen::MatrixXd::Identity(n, n);
    Q(0, 1) = Q(1, 0) = 0.3;
    R = 0.1 * Eigen::MatrixXd::Identity(m, m);
    Qf = 10 * Eigen::MatrixXd::Identity(n, n);
    Rref.resize(N + 1, n);
    for (int t = 0; t <= N; ++t)
      for (int i = 0; i < n; ++i) Rref(t, i) = std::sin(0.3 * t + i);
  }
  int state_dim() const override { return static_cast<int>(A.rows()); }
  int control_dim() const override { return static_cast<int>(B.cols()); }
  int horizon() const override { return N; }
  double step(int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
              Eigen::Ref<Eigen::VectorXd> xn) override {
    xn = A * x + B * u;
    Eigen::VectorXd e = x - Rref.row(t).transpose();
    return 0.5 * e.dot(Q * e) + 0.5 * u.dot(R * u);
  }
  double terminal(CRef<Eigen::VectorXd> x) override {
    Eigen::VectorXd e = x - Rref.row(N).transpose();
    return 0.5 * e.dot(Qf * e);
  }
  void step_derivatives(int t, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
                        StepDerivatives& d) override {
    d.fx = A;
    d.fu = B;
    d.lx = Q * (x - Rref.row(t).transpose());
    d.lu = R * u;
    d.lxx = Q;
    d.luu = R;
    d.lux.setZero();
  }
  void terminal_derivatives(CRef<Eigen::VectorXd> x, Eigen::Ref<Eigen::VectorXd> lx,
                            Eigen::Ref<Eigen::MatrixXd> lxx) override {
    lx = Qf * (x - Rref.row(N).transpose());
    lxx = Qf;
  }
  // The optimum by solving the QP in U directly: X = Sx x0 + Su U.
  RowMatrixXd solve_qp(const Eigen::VectorXd& x0, double* cost) {
    const int n = state_dim(), m = control_dim();
    Eigen::MatrixXd Su = Eigen::MatrixXd::Zero((N + 1) * n, N * m);
    Eigen::VectorXd sx((N + 1) * n);
    Eigen::VectorXd x = x0;
    sx.segment(0, n) = x;
    for (int t = 0; t < N; ++t) {
      x = A * x;
      sx.segment((t + 1) * n, n) = x;
      Su.block((t + 1) * n, 0, n, N * m) = A * Su.block(t * n, 0, n, N * m);
      Su.block((t + 1) * n, t * m, n, m) += B;
    }
    Eigen::MatrixXd Qbig = Eigen::MatrixXd::Zero((N + 1) * n, (N + 1) * n);
    Eigen::VectorXd r((N + 1) * n);
    for (int t = 0; t <= N; ++t) {
      Qbig.block(t * n, t * n, n, n) = t < N ? Q : Qf;
      r.segment(t * n, n) = Rref.row(t).transpose();
    }
    Eigen::MatrixXd H = Su.transpose() * Qbig * Su;
    for (int t = 0; t < N; ++t) H.block(t * m, t * m, m, m) += R;
    Eigen::VectorXd g = Su.transpose() * Qbig * (sx - r);
    Eigen::VectorXd Uv = H.ldlt().solve(-g);
    Eigen::VectorXd e = sx + Su * Uv - r;
    *cost = 0.5 * e.dot(Qbig * e);
    RowMatrixXd U(N, m);
    for (int t = 0; t < N; ++t) {
      U.row(t) = Uv.segment(t * m, m).transpose();
      *cost += 0.5 * U.row(t).dot(U.row(t) * R);
    }
    return U;
  }
};

// Pendulum: theta'' = -(g/l) sin theta + u / (m l^2), semi-implicit Euler.
struct Pendulum : Problem {
  double dt = 0.05, g = 9.81, l = 1.0, mass = 1.0, qw = 0.1, rw = 0.01, qf = 100.0;
  double goal = M_PI;
  int N = 60;
  int state_dim() const override { return 2; }
  int control_dim() const override { return 1; }
  int horizon() const override { return N; }
  double acc(double th, double u) const { return -(g / l) * std::sin(th) + u / (mass * l * l); }
  double step(int, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
              Eigen::Ref<Eigen::VectorXd> xn) override {
    const double w = x[1] + dt * acc(x[0], u[0]);
    xn[1] = w;
    xn[0] = x[0] + dt * w;
    const double e = x[0] - goal;
    return 0.5 * qw * (e * e + x[1] * x[1]) + 0.5 * rw * u[0] * u[0];
  }
  double terminal(CRef<Eigen::VectorXd> x) override {
    const double e = x[0] - goal;
    return 0.5 * qf * (e * e + x[1] * x[1]);
  }
  void step_derivatives(int, CRef<Eigen::VectorXd> x, CRef<Eigen::VectorXd> u,
                        StepDerivatives& d) override {
    const double dadth = -(g / l) * std::cos(x[0]), dadu = 1.0 / (mass * l * l);
    d.fx << 1 + dt * dt * dadth, dt, dt * dadth, 1;
    d.fu << dt * dt * dadu, dt * dadu;
    d.lx << qw * (x[0] - goal), qw * x[1];
    d.lu << rw * u[0];
    d.lxx << qw, 0, 0, qw;
    d.luu << rw;
    d.lux.setZero();
  }
  void terminal_derivatives(CRef<Eigen::VectorXd> x, Eigen::Ref<Eigen::VectorXd> lx,
                            Eigen::Ref<Eigen::MatrixXd> lxx) override {
    lx << qf * (x[0] - goal), qf * x[1];
    lxx << qf, 0, 0, qf;
  }
};

}  // namespace

namespace {
// The settings these generic problems were tuned with (the defaults of
// Options are the writing problem's): control regularisation from a small
// mu with the classic 1.6 schedule, and a generous iteration cap.
Options generic_options() {
  Options o;
  o.max_iterations = 100;
  o.mu_init = 1e-6;
  o.mu_factor = 1.6;
  o.regularisation = Regularisation::Control;
  return o;
}
}  // namespace

ASSOCVAE_TEST(ilqr_lq_one_iteration_reaches_qp_optimum) {
  LQ p(4, 2, 25);
  Eigen::VectorXd x0(4);
  x0 << 1.0, -0.5, 0.2, 0.0;
  double qp_cost = 0;
  RowMatrixXd Uqp = p.solve_qp(x0, &qp_cost);
  Options o = generic_options();
  o.mu_init = 0.0;
  o.max_iterations = 1;
  Solver s(o);
  RowMatrixXd U = RowMatrixXd::Zero(25, 2), X(26, 4);
  Report r = s.solve(p, x0, U, X);
  CHECK(r.iterations == 1);
  CHECK_NEAR(r.cost, qp_cost, 1e-9 * std::abs(qp_cost));
  CHECK((U - Uqp).cwiseAbs().maxCoeff() < 1e-8);
  // A second iteration finds nothing left to improve and reports convergence.
  o.max_iterations = 10;
  s.set_options(o);
  Report r2 = s.solve(p, x0, U, X);
  CHECK(r2.converged);
  CHECK(r2.iterations <= 2);
  CHECK_NEAR(r2.cost, qp_cost, 1e-9 * std::abs(qp_cost));
}

ASSOCVAE_TEST(ilqr_lq_state_regularisation_also_optimal) {
  LQ p(3, 1, 15);
  Eigen::VectorXd x0 = Eigen::VectorXd::Constant(3, 0.7);
  double qp_cost = 0;
  RowMatrixXd Uqp = p.solve_qp(x0, &qp_cost);
  Options o = generic_options();
  o.regularisation = Regularisation::State;
  o.max_iterations = 30;
  Solver s(o);
  RowMatrixXd U = RowMatrixXd::Zero(15, 1), X(16, 3);
  Report r = s.solve(p, x0, U, X);
  CHECK(r.converged);
  CHECK_NEAR(r.cost, qp_cost, 1e-7 * std::abs(qp_cost));
  CHECK((U - Uqp).cwiseAbs().maxCoeff() < 1e-4);
}

ASSOCVAE_TEST(ilqr_pendulum_derivatives_match_finite_differences) {
  Pendulum p;
  StepDerivatives a, f;
  a.resize(2, 1);
  Eigen::VectorXd x(2), u(1);
  x << 0.7, -0.3;
  u << 1.3;
  p.step_derivatives(3, x, u, a);
  numdiff_step(p, 3, x, u, 1e-6, f);
  CHECK((a.fx - f.fx).cwiseAbs().maxCoeff() < 1e-8);
  CHECK((a.fu - f.fu).cwiseAbs().maxCoeff() < 1e-8);
  CHECK((a.lx - f.lx).cwiseAbs().maxCoeff() < 1e-7);
  CHECK((a.lu - f.lu).cwiseAbs().maxCoeff() < 1e-7);
  CHECK((a.lxx - f.lxx).cwiseAbs().maxCoeff() < 1e-6);
  CHECK((a.luu - f.luu).cwiseAbs().maxCoeff() < 1e-6);
  Eigen::VectorXd g(2), gf(2);
  Eigen::MatrixXd H(2, 2), Hf(2, 2);
  p.terminal_derivatives(x, g, H);
  numdiff_terminal(p, x, 1e-6, gf, Hf);
  CHECK((g - gf).cwiseAbs().maxCoeff() < 1e-5);
  CHECK((H - Hf).cwiseAbs().maxCoeff() < 1e-4);
}

ASSOCVAE_TEST(ilqr_pendulum_swing_up_decreases_cost_and_converges) {
  Pendulum p;
  Options o = generic_options();
  o.max_iterations = 200;
  Solver s(o);
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(2);
  RowMatrixXd U = RowMatrixXd::Zero(p.N, 1), X(p.N + 1, 2);
  Report r = s.solve(p, x0, U, X);
  CHECK(r.converged);
  CHECK(r.cost < 0.2 * r.initial_cost);
  for (size_t i = 1; i < r.cost_history.size(); ++i)
    CHECK(r.cost_history[i] <= r.cost_history[i - 1] + 1e-12);
  CHECK(std::abs(X(p.N, 0) - M_PI) < 0.1);
  // The returned trajectory is the rollout of the returned controls.
  Eigen::VectorXd x = x0, xn(2);
  double J = 0;
  for (int t = 0; t < p.N; ++t) {
    J += p.step(t, x, U.row(t).transpose(), xn);
    x = xn;
  }
  J += p.terminal(x);
  CHECK_NEAR(J, r.cost, 1e-9 * r.cost);
  CHECK((x - X.row(p.N).transpose()).norm() < 1e-12);
  // Iteration cap is honoured and reported.
  o.max_iterations = 3;
  s.set_options(o);
  U.setZero();
  Report r3 = s.solve(p, x0, U, X);
  CHECK(r3.iterations == 3);
  CHECK(!r3.converged);
  CHECK(r3.reason == StopReason::IterationLimit);
}

ASSOCVAE_TEST(ilqr_iterations_do_not_allocate) {
  Pendulum p;
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(2);
  RowMatrixXd U(p.N, 1), X(p.N + 1, 2);
  long counts[2];
  int iters[2] = {2, 12};
  Solver s(generic_options());
  for (int k = 0; k < 2; ++k) {
    Options o = generic_options();
    o.max_iterations = iters[k];
    o.cost_tol = 0;
    o.grad_tol = 0;
    s.set_options(o);
    U.setZero();
    s.solve(p, x0, U, X);  // sizes the workspaces
    U.setZero();
    long before = g_allocs.load();
    s.solve(p, x0, U, X);
    counts[k] = g_allocs.load() - before;
  }
  CHECK(counts[0] == counts[1]);  // allocations do not grow with iterations
  CHECK(counts[1] <= 2);          // the report's cost history only
}

ASSOCVAE_TEST(ilqr_rejects_bad_arguments) {
  Pendulum p;
  Solver s(generic_options());
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(3);
  RowMatrixXd U = RowMatrixXd::Zero(p.N, 1), X(p.N + 1, 2);
  CHECK_THROWS(s.solve(p, x0, U, X), InvalidArgument);
  Eigen::VectorXd x0ok = Eigen::VectorXd::Zero(2);
  RowMatrixXd Ubad = RowMatrixXd::Zero(p.N - 1, 1);
  CHECK_THROWS(s.solve(p, x0ok, Ubad, X), InvalidArgument);
  U(3, 0) = std::nan("");
  CHECK_THROWS(s.solve(p, x0ok, U, X), InvalidArgument);
  Options o = generic_options();
  o.alpha_decay = 1.5;
  CHECK_THROWS(Solver{o}, InvalidArgument);
}

ASSOCVAE_TEST(ilqr_default_options_are_the_writing_settings) {
  const Options o;
  CHECK(o.max_iterations == 25);  // the paper's
  CHECK(o.regularisation == Regularisation::State);
  CHECK(o.mu_init == 1.0);
  CHECK(o.mu_factor == 1.2);
  o.validate();
  for (auto r : {Regularisation::Control, Regularisation::State, Regularisation::Both})
    CHECK(parse_regularisation(to_string(r)) == r);
  CHECK_THROWS(parse_regularisation("neither"), InvalidArgument);
  // every message names the setting it refuses
  auto refuses = [](Options bad, const char* name) {
    try {
      bad.validate();
    } catch (const InvalidArgument& e) {
      return e.message().rfind(std::string(name) + ":", 0) == 0;
    }
    return false;
  };
  Options b = o;
  b.max_iterations = -1;
  CHECK(refuses(b, "max_iterations"));
  b = o;
  b.cost_tol = std::nan("");
  CHECK(refuses(b, "cost_tol"));
  b = o;
  b.mu_factor = 1.0;
  CHECK(refuses(b, "mu_factor"));
  b = o;
  b.mu_max = std::numeric_limits<double>::infinity();
  CHECK(refuses(b, "mu_max"));
  b = o;
  b.step_decrease = 0.5;
  CHECK(refuses(b, "step_decrease"));
}
