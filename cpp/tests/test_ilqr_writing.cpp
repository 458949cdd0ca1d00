// The writing problem: every derivative against finite differences, the
// path-reproducing initial controls, and a solve on a synthetic 7-joint arm.
#include <Eigen/Geometry>
#include <atomic>
#include <cmath>

#include "alloc_counter.hpp"
#include "common/error.hpp"
#include "harness.hpp"
#include "ilqr/batch.hpp"
#include "ilqr/numdiff.hpp"
#include "ilqr/writing.hpp"
#include "robot/arm.hpp"

using namespace assocvae;
using namespace assocvae::ilqr;

namespace {

robot::Arm synthetic_arm() {
  std::vector<robot::Segment> chain;
  const Eigen::Vector3d axes[7] = {Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY(),
                                   Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                   Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                   Eigen::Vector3d::UnitX()};
  for (int i = 0; i < 7; ++i) {
    robot::Segment s;
    s.name = "j" + std::to_string(i);
    s.type = robot::JointType::Revolute;
    s.translation =
        i == 0 ? Eigen::Vector3d(0, 0, 0.3) : Eigen::Vector3d(0.25 - 0.02 * i, 0.01 * i, 0.02);
    s.rotation =
        Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
    s.axis = axes[i];
    s.lower = -2.5 + 0.1 * i;
    s.upper = 2.5 - 0.1 * i;
    s.child.mass = 3.0 - 0.3 * i;
    s.child.com = Eigen::Vector3d(0.1, 0.01 * i, -0.01);
    s.child.inertia = Eigen::Vector3d(0.02, 0.03 + 0.001 * i, 0.025).asDiagonal();
    chain.push_back(s);
  }
  robot::Segment tip;
  tip.name = "tip";
  tip.translation = Eigen::Vector3d(0.1, 0, 0);
  tip.child.mass = 0.2;
  chain.push_back(tip);
  return robot::Arm(chain, "base", "tip");
}

Eigen::VectorXd q_nominal() {
  Eigen::VectorXd q(7);
  q << 0.1, -0.6, 0.4, 1.2, -0.3, 0.5, 0.2;
  return q;
}

// A smooth joint path and the tip positions it passes through.
void reference_path(const robot::Arm& arm, int T, RowMatrixXd& Q, RowMatrixXd& P) {
  Q.resize(T, 7);
  P.resize(T, 3);
  robot::ArmData d = arm.create_data();
  for (int t = 0; t < T; ++t) {
    const double s = static_cast<double>(t) / (T - 1);
    Eigen::VectorXd q = q_nominal();
    for (int i = 0; i < 7; ++i) q[i] += 0.15 * std::sin(2 * M_PI * s + i) * s;
    Q.row(t) = q.transpose();
    arm.forward_kinematics(q, d);
    P.row(t) = d.position.transpose();
  }
}

double max_rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

}  // namespace

ASSOCVAE_TEST(writing_derivatives_match_finite_differences) {
  robot::Arm arm = synthetic_arm();
  RowMatrixXd Q, P;
  reference_path(arm, 12, Q, P);
  P.array() += 0.003;  // off the path, so the tracking residual is not zero
  for (double scale : {1.0, 1000.0}) {
    WritingCost c;
    c.position_scale = scale;
    WritingProblem p(arm, c);
    p.set_targets(P);
    Eigen::VectorXd x(14), u(7);
    x.head(7) = Q.row(5).transpose();
    for (int i = 0; i < 7; ++i) x[7 + i] = 0.3 * std::cos(i), u[i] = 2.0 * std::sin(1.0 + i);
    StepDerivatives a, f;
    a.resize(14, 7);
    p.step_derivatives(5, x, u, a);
    numdiff_step(p, 5, x, u, 1e-6, f);
    CHECK(max_rel(a.fx, f.fx) < 1e-8);
    CHECK(max_rel(a.fu, f.fu) < 1e-8);
    // gradients are exact
    CHECK(max_rel(a.lx, f.lx) < 1e-6);
    CHECK(max_rel(a.lu, f.lu) < 1e-6);
    // the cost is quadratic in u: l_uu is exact
    CHECK(max_rel(a.luu, f.luu) < 1e-6);
    // Gauss-Newton blocks against their definitions, with the residual
    // Jacobians taken by finite differences of p(q) and M(q) u.
    robot::ArmData d = arm.create_data();
    Eigen::MatrixXd Jfd(3, 7), Dfd(7, 7);
    const double h = 1e-6;
    for (int i = 0; i < 7; ++i) {
      Eigen::VectorXd qp = x.head(7), qm = x.head(7);
      qp[i] += h;
      qm[i] -= h;
      arm.forward_kinematics(qp, d);
      Eigen::Vector3d pp = d.position;
      arm.mass_times(qp, u, d);
      Eigen::VectorXd tp = d.tau;
      arm.forward_kinematics(qm, d);
      Eigen::Vector3d pm = d.position;
      arm.mass_times(qm, u, d);
      Eigen::VectorXd tm = d.tau;
      Jfd.col(i) = (pp - pm) / (2 * h);
      Dfd.col(i) = (tp - tm) / (2 * h);
    }
    arm.mass_matrix(x.head(7), d);
    Eigen::MatrixXd M = d.mass;
    Eigen::MatrixXd WJ = (scale * c.weights).asDiagonal() * Jfd;
    Eigen::MatrixXd Hqq = 2 * WJ.transpose() * WJ + 2 * c.effort * Dfd.transpose() * Dfd;
    CHECK(max_rel(a.lxx.topLeftCorner(7, 7), Hqq) < 1e-6);
    CHECK(a.lxx.bottomRows(7).cwiseAbs().maxCoeff() == 0.0);
    CHECK(max_rel(a.lux.leftCols(7), 2 * c.effort * M * Dfd) < 1e-6);
    CHECK(a.lux.rightCols(7).cwiseAbs().maxCoeff() == 0.0);
    // terminal
    Eigen::VectorXd g(14), gf(14);
    Eigen::MatrixXd H(14, 14), Hf(14, 14);
    p.terminal_derivatives(x, g, H);
    numdiff_terminal(p, x, 1e-6, gf, Hf);
    CHECK(max_rel(g, gf) < 1e-6);
  }
}

ASSOCVAE_TEST(writing_limit_guard_derivatives) {
  robot::Arm arm = synthetic_arm();
  RowMatrixXd Q, P;
  reference_path(arm, 5, Q, P);
  WritingCost c;
  c.limit_margin = 0.05;
  WritingProblem p(arm, c);
  p.set_targets(P);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(14), u = Eigen::VectorXd::Zero(7);
  x.head(7) = q_nominal();
  x[0] = arm.upper()[0] - 0.01;  // inside the limit, inside the margin
  x[3] = arm.lower()[3] - 0.02;  // beyond the lower limit
  StepDerivatives a, f;
  a.resize(14, 7);
  p.step_derivatives(1, x, u, a);
  numdiff_step(p, 1, x, u, 1e-7, f);
  CHECK(max_rel(a.lx, f.lx) < 1e-5);
  double tr, ef, lim;
  p.cost_terms(1, x, u, &tr, &ef, &lim);
  CHECK_NEAR(lim, c.limit_weight * (0.04 * 0.04 + 0.07 * 0.07), 1e-6 * lim);
  CHECK(ef == 0.0);
}

ASSOCVAE_TEST(writing_controls_from_path_reproduce_path) {
  robot::Arm arm = synthetic_arm();
  RowMatrixXd Q, P;
  reference_path(arm, 30, Q, P);
  WritingProblem p(arm, WritingCost{});
  p.set_targets(P);
  RowMatrixXd U(29, 7);
  WritingProblem::controls_from_path(Q, 0.01, U);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(14), xn(14);
  x.head(7) = Q.row(0).transpose();
  for (int t = 0; t < 29; ++t) {
    p.step(t, x, U.row(t).transpose(), xn);
    x = xn;
    CHECK((x.head(7) - Q.row(t + 1).transpose()).cwiseAbs().maxCoeff() < 1e-10);
  }
}

ASSOCVAE_TEST(writing_solve_tracks_reachable_path) {
  robot::Arm arm = synthetic_arm();
  RowMatrixXd Q, P;
  reference_path(arm, 100, Q, P);
  RowMatrixXd Qinit = Q;
  for (int t = 1; t < 100; ++t) Qinit.row(t).array() += 0.002 * std::sin(0.7 * t);
  WritingOptions o;
  WritingProblem p(arm, o.cost);
  Solver s(o.solver);
  WritingResult r;
  solve_writing(p, s, P, Qinit, r);
  CHECK(r.report.cost < r.report.initial_cost);
  CHECK(r.report.iterations >= 1 && r.report.iterations <= 25);
  CHECK(r.mean_error_mm < 1.0);
  CHECK(r.max_error_mm < 3.0);
  CHECK(r.within_limits);
  CHECK(r.q.rows() == 100 && r.u.rows() == 99 && r.path.rows() == 100);
  CHECK_NEAR(r.tracking_cost + r.effort_cost + r.limit_cost, r.report.cost, 1e-9 * r.report.cost);
  // deterministic
  WritingResult r2;
  solve_writing(p, s, P, Qinit, r2);
  CHECK((r.q - r2.q).cwiseAbs().maxCoeff() == 0.0);
}

ASSOCVAE_TEST(writing_rejects_bad_input) {
  robot::Arm arm = synthetic_arm();
  RowMatrixXd Q, P;
  reference_path(arm, 10, Q, P);
  WritingProblem p(arm, WritingCost{});
  Solver s;
  WritingResult r;
  RowMatrixXd Pn = P;
  Pn(3, 1) = std::nan("");
  CHECK_THROWS(solve_writing(p, s, Pn, Q, r), InvalidArgument);
  RowMatrixXd Qshort = Q.leftCols(6);
  CHECK_THROWS(solve_writing(p, s, P, Qshort, r), InvalidArgument);
  RowMatrixXd P2 = P.leftCols(2);
  CHECK_THROWS(p.set_targets(P2), InvalidArgument);
  WritingCost bad;
  bad.dt = -1;
  CHECK_THROWS(WritingProblem(arm, bad), InvalidArgument);
}

ASSOCVAE_TEST(writing_iterations_do_not_allocate) {
  robot::Arm arm = synthetic_arm();
  RowMatrixXd Q, P;
  reference_path(arm, 100, Q, P);
  WritingProblem p(arm, WritingCost{});
  p.set_targets(P);
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(14);
  x0.head(7) = Q.row(0).transpose();
  RowMatrixXd U(99, 7), X(100, 14);
  long counts[2];
  const int iters[2] = {2, 10};
  Solver s;
  for (int k = 0; k < 2; ++k) {
    Options o = WritingOptions().solver;
    o.max_iterations = iters[k];
    o.cost_tol = 0;
    o.grad_tol = 0;
    s.set_options(o);
    WritingProblem::controls_from_path(Q, 0.01, U);
    s.solve(p, x0, U, X);  // sizes the workspaces
    WritingProblem::controls_from_path(Q, 0.01, U);
    long before = assocvae::test::allocations.load();
    s.solve(p, x0, U, X);
    counts[k] = assocvae::test::allocations.load() - before;
  }
  CHECK(counts[0] == counts[1]);
}

ASSOCVAE_TEST(writing_double_integrator_structure_matches_dense_products) {
  robot::Arm arm = synthetic_arm();
  RowMatrixXd Q, P;
  reference_path(arm, 100, Q, P);
  for (auto reg : {Regularisation::State, Regularisation::Control, Regularisation::Both}) {
    WritingOptions o;
    o.solver.regularisation = reg;
    WritingProblem dense(arm, o.cost), fast(arm, o.cost);
    dense.set_use_structure(false);
    CHECK(dense.double_integrator_dt() == 0.0 && fast.double_integrator_dt() == o.cost.dt);
    Solver s1(o.solver), s2(o.solver);
    WritingResult a, b;
    RowMatrixXd Qinit = Q;
    for (int t = 1; t < 100; ++t) Qinit.row(t).array() += 0.003 * std::sin(0.3 * t);
    solve_writing(dense, s1, P, Qinit, a);
    solve_writing(fast, s2, P, Qinit, b);
    // Same algorithm, different rounding (block formulas vs dense products):
    // the iterates agree to rounding amplified over 25 iterations.
    CHECK(a.report.iterations == b.report.iterations);
    CHECK_NEAR(a.report.cost, b.report.cost, 1e-6 * a.report.cost);
    CHECK((a.q - b.q).cwiseAbs().maxCoeff() < 1e-6);
    // One backward pass from the same expansion agrees to rounding.
    Options one = o.solver;
    one.max_iterations = 1;
    s1.set_options(one);
    s2.set_options(one);
    solve_writing(dense, s1, P, Qinit, a);
    solve_writing(fast, s2, P, Qinit, b);
    // (the cost is very sensitive to q: s W = 5e4 per metre of tracking error)
    CHECK_NEAR(a.report.cost, b.report.cost, 1e-7 * a.report.cost);
    CHECK((a.q - b.q).cwiseAbs().maxCoeff() < 1e-8);
  }
}

namespace {
// B letters: the reference path shifted a little per letter, and IK-like
// perturbed joint paths to start from.
void letters(const robot::Arm& arm, int B, int T, RowMatrixXd& targets, RowMatrixXd& qinit) {
  RowMatrixXd Q, P;
  reference_path(arm, T, Q, P);
  targets.resize(Eigen::Index(B) * T, 3);
  qinit.resize(Eigen::Index(B) * T, 7);
  for (int b = 0; b < B; ++b) {
    targets.middleRows(Eigen::Index(b) * T, T) =
        P.rowwise() + Eigen::RowVector3d(0.002 * b, -0.001 * b, 0.0);
    RowMatrixXd Qb = Q;
    for (int t = 1; t < T; ++t) Qb.row(t).array() += 0.002 * std::sin(0.7 * t + b);
    qinit.middleRows(Eigen::Index(b) * T, T) = Qb;
  }
}

bool same(const WritingBatch& a, const WritingBatch& b) {
  auto eq = [](const auto& x, const auto& y) {
    return x.rows() == y.rows() && x.cols() == y.cols() &&
           (x.array() == y.array() || (x.array() != x.array() && y.array() != y.array())).all();
  };
  return eq(a.q, b.q) && eq(a.qd, b.qd) && eq(a.u, b.u) && eq(a.path, b.path) &&
         eq(a.q_init, b.q_init) && eq(a.cost, b.cost) && eq(a.iterations, b.iterations) &&
         eq(a.mean_error_mm, b.mean_error_mm) && eq(a.ik_max_error_mm, b.ik_max_error_mm) &&
         eq(a.xm, b.xm) && (a.ok == b.ok).all() && a.errors == b.errors;
}
}  // namespace

ASSOCVAE_TEST(writing_batch_matches_single_solves_for_any_thread_count) {
  robot::Arm arm = synthetic_arm();
  const int B = 5, T = 40;
  RowMatrixXd targets, qinit;
  letters(arm, B, T, targets, qinit);
  WritingOptions o;
  o.solver.max_iterations = 6;
  WritingBatch one, two, three;
  solve_writing_batch(arm, targets, qinit, T, o, 1, one);
  solve_writing_batch(arm, targets, qinit, T, o, 2, two);
  solve_writing_batch(arm, targets, qinit, T, o, 3, three);
  CHECK(one.letters == B && one.points == T && one.joints == 7);
  CHECK(same(one, two) && same(one, three));  // the determinism contract
  WritingProblem p(arm, o.cost);
  Solver s(o.solver);
  for (int b = 0; b < B; ++b) {
    WritingResult r;
    solve_writing(p, s, targets.middleRows(b * T, T), qinit.middleRows(b * T, T), r);
    CHECK(one.ok[b] && one.errors[b].empty());
    CHECK((one.q.middleRows(b * T, T) - r.q).cwiseAbs().maxCoeff() == 0.0);
    CHECK(one.cost[b] == r.report.cost && one.iterations[b] == r.report.iterations);
    CHECK(one.max_error_mm[b] == r.max_error_mm);
    CHECK(one.ik_worst_point[b] == -1 && one.ik_max_error_mm[b] == 0.0);
  }
}

ASSOCVAE_TEST(writing_batch_ik_and_basis_weights_do_not_depend_on_threads) {
  robot::Arm arm = synthetic_arm();
  const int B = 4, T = 30;
  RowMatrixXd targets, qinit;
  letters(arm, B, T, targets, qinit);
  BatchIk ik;
  ik.seed = qinit.row(0).transpose();
  robot::ArmData d = arm.create_data();
  arm.forward_kinematics(ik.seed, d);
  ik.orientation = d.rotation;
  WritingOptions o;
  o.solver.max_iterations = 4;
  motion::BasisFeatures features(motion::BasisKind::Sigmoid, 5, T);
  WritingBatch a, b;
  write_letters(arm, targets, T, ik, o, features, 1, a);
  write_letters(arm, targets, T, ik, o, features, 2, b);
  CHECK(same(a, b));
  CHECK(a.xm.rows() == B && a.xm.cols() == 7 * 6);
  CHECK(a.xm.allFinite());
  for (int s = 0; s < B; ++s) CHECK(a.ik_worst_point[s] >= 0 && a.ik_max_error_mm[s] >= 0.0);
  // a letter that cannot be solved fails alone, with a message
  RowMatrixXd bad = targets;
  bad(T + 3, 1) = std::nan("");
  WritingBatch c;
  write_letters(arm, bad, T, ik, o, features, 2, c);
  CHECK(!c.ok[1] && !c.errors[1].empty() && std::isnan(c.cost[1]) && c.reason[1] == -1);
  CHECK(c.ok[0] && c.ok[2] && c.ok[3]);
  CHECK((c.q.middleRows(2 * T, T) - a.q.middleRows(2 * T, T)).cwiseAbs().maxCoeff() == 0.0);
  // settings are checked before any work
  WritingOptions wrong = o;
  wrong.solver.mu_factor = 1.0;
  CHECK_THROWS(write_letters(arm, targets, T, ik, wrong, features, 1, c), InvalidArgument);
  CHECK_THROWS(solve_writing_batch(arm, targets, qinit.leftCols(6), T, o, 1, c), InvalidArgument);
}
