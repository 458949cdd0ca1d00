#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "common/error.hpp"
#include "common/random.hpp"
#include "harness.hpp"
#include "robot/arm.hpp"
#include "robot/batch.hpp"
#include "robot/ik.hpp"

using namespace assocvae;
using namespace assocvae::robot;

namespace {

Eigen::Matrix3d random_rotation(Rng& rng) {
  Eigen::Vector3d a(rng.normal(), rng.normal(), rng.normal());
  return Eigen::AngleAxisd(rng.uniform(-3, 3), a.normalized()).toRotationMatrix();
}

Inertial random_inertial(Rng& rng) {
  Inertial in;
  in.mass = rng.uniform(0.5, 3.0);
  in.com = Eigen::Vector3d(rng.uniform(-.1, .1), rng.uniform(-.1, .1), rng.uniform(0, .2));
  Eigen::Vector3d d(rng.uniform(.01, .05), rng.uniform(.01, .05), rng.uniform(.01, .05));
  Eigen::Matrix3d R = random_rotation(rng);
  in.inertia = R * d.asDiagonal() * R.transpose();
  return in;
}

// A 5-joint arm with general (and +-z) axes and fixed segments between the joints.
Arm test_arm() {
  Rng rng(42);
  std::vector<Segment> chain;
  for (int i = 0; i < 5; ++i) {
    Segment f;
    f.name = "fixed" + std::to_string(i);
    f.type = JointType::Fixed;
    f.rotation = random_rotation(rng);
    f.translation =
        Eigen::Vector3d(rng.uniform(-.1, .1), rng.uniform(-.1, .1), rng.uniform(0.05, .3));
    f.child = random_inertial(rng);
    chain.push_back(f);
    Segment s;
    s.name = "j" + std::to_string(i);
    s.type = JointType::Revolute;
    s.rotation = random_rotation(rng);
    s.translation = Eigen::Vector3d(rng.uniform(-.1, .1), 0.0, rng.uniform(0.05, .3));
    s.axis = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    if (i == 1) s.axis = Eigen::Vector3d(0, 0, -2);  // the z-axis fast paths, both signs
    if (i == 2) s.axis = Eigen::Vector3d(0, 0, 1);
    s.lower = -2.5;
    s.upper = 2.5;
    s.child = random_inertial(rng);
    chain.push_back(s);
  }
  return Arm(chain, "base", "tip", random_rotation(rng), Eigen::Vector3d(0.02, 0.0, 0.05));
}

Eigen::VectorXd random_vector(Rng& rng, int n, double scale = 1.0) {
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) v(i) = scale * rng.normal();
  return v;
}

}  // namespace

ASSOCVAE_TEST(robot_jacobian_matches_finite_differences) {
  const Arm arm = test_arm();
  ArmData d = arm.create_data(), e = arm.create_data();
  Rng rng(1);
  const double h = 1e-6;
  for (int trial = 0; trial < 3; ++trial) {
    Eigen::VectorXd q = random_vector(rng, arm.nq());
    arm.position_jacobian_derivative(q, d);
    const Eigen::Matrix3d R = d.rotation;
    for (int j = 0; j < arm.nq(); ++j) {
      Eigen::VectorXd qp = q, qm = q;
      qp(j) += h;
      qm(j) -= h;
      arm.jacobian(qp, e);
      const Eigen::Vector3d pp = e.position;
      const Eigen::Matrix3d Rp = e.rotation;
      const Eigen::MatrixXd Jp = e.jacobian;
      arm.jacobian(qm, e);
      const Eigen::Vector3d dp = (pp - e.position) / (2 * h);
      const Eigen::Matrix3d W = (Rp - e.rotation) / (2 * h) * R.transpose();
      const Eigen::MatrixXd dJ = (Jp - e.jacobian) / (2 * h);
      for (int a = 0; a < 3; ++a) CHECK_NEAR(d.jacobian(a, j), dp(a), 1e-8);
      CHECK_NEAR(d.jacobian(3, j), W(2, 1), 1e-8);
      CHECK_NEAR(d.jacobian(4, j), W(0, 2), 1e-8);
      CHECK_NEAR(d.jacobian(5, j), W(1, 0), 1e-8);
      for (int a = 0; a < 3; ++a)
        for (int k = 0; k < arm.nq(); ++k)
          CHECK_NEAR(d.djacobian(a * arm.nq() + k, j), dJ(a, k), 1e-7);
    }
  }
}

ASSOCVAE_TEST(robot_mass_matrix_matches_newton_euler) {
  const Arm arm = test_arm();
  const int n = arm.nq();
  ArmData d = arm.create_data(), e = arm.create_data();
  Rng rng(2);
  Eigen::VectorXd q = random_vector(rng, n), qd = random_vector(rng, n),
                  qdd = random_vector(rng, n);
  arm.mass_matrix(q, d);
  CHECK((d.mass - d.mass.transpose()).norm() == 0.0);
  CHECK(Eigen::LLT<Eigen::MatrixXd>(d.mass).info() == Eigen::Success);
  for (int j = 0; j < n; ++j) {
    arm.mass_times(q, Eigen::VectorXd::Unit(n, j), e);
    for (int i = 0; i < n; ++i) CHECK_NEAR(e.tau(i), d.mass(i, j), 1e-12);
  }
  // tau(q, qd, qdd) - tau(q, qd, 0) = M qdd, with and without gravity.
  for (bool g : {true, false}) {
    arm.inverse_dynamics(q, qd, qdd, g, e);
    const Eigen::VectorXd t1 = e.tau;
    arm.inverse_dynamics(q, qd, Eigen::VectorXd::Zero(n), g, e);
    const Eigen::VectorXd diff = t1 - e.tau - d.mass * qdd;
    CHECK(diff.norm() < 1e-12);
  }
  // Energy: qd . (M qdd + C qd) = d/dt (qd' M qd / 2) when qdd = 0 ... check the
  // skew-symmetry consequence qd' (Mdot - 2C) qd = 0 via finite differences of M.
  const double h = 1e-6;
  arm.mass_matrix(q + h * qd, e);
  Eigen::MatrixXd Mp = e.mass;
  arm.mass_matrix(q - h * qd, e);
  const Eigen::MatrixXd Mdot = (Mp - e.mass) / (2 * h);
  arm.inverse_dynamics(q, qd, Eigen::VectorXd::Zero(n), false, e);  // = C qd
  CHECK_NEAR(qd.dot(Mdot * qd), 2.0 * qd.dot(e.tau), 1e-7);
}

ASSOCVAE_TEST(robot_mass_times_derivative_analytic_dual_and_fd_agree) {
  const Arm arm = test_arm();
  const int n = arm.nq();
  ArmData a = arm.create_data(), b = arm.create_data(), e = arm.create_data();
  Rng rng(3);
  const double h = 1e-6;
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd q = random_vector(rng, n), u = random_vector(rng, n);
    arm.mass_times_derivative(q, u, a);
    arm.mass_times_derivative_dual(q, u, b);
    arm.mass_matrix(q, e);
    CHECK((a.tau - e.mass * u).norm() < 1e-12);
    CHECK((a.tau - b.tau).norm() < 1e-12);
    CHECK((a.dtau_dq - b.dtau_dq).norm() < 1e-11);
    for (int j = 0; j < n; ++j) {
      Eigen::VectorXd qp = q, qm = q;
      qp(j) += h;
      qm(j) -= h;
      arm.mass_times(qp, u, e);
      const Eigen::VectorXd tp = e.tau;
      arm.mass_times(qm, u, e);
      for (int i = 0; i < n; ++i) CHECK_NEAR(a.dtau_dq(i, j), (tp(i) - e.tau(i)) / (2 * h), 1e-7);
    }
  }
}

ASSOCVAE_TEST(robot_effort_terms_equal_separate_calls) {
  const Arm arm = test_arm();
  const int n = arm.nq();
  ArmData a = arm.create_data(), b = arm.create_data();
  Rng rng(8);
  Eigen::VectorXd q = random_vector(rng, n), u = random_vector(rng, n);
  arm.effort_terms(q, u, a);
  arm.jacobian(q, b);
  CHECK((a.jacobian - b.jacobian).norm() < 1e-15);
  CHECK((a.position - b.position).norm() < 1e-15);
  arm.mass_matrix(q, b);
  CHECK((a.mass - b.mass).norm() < 1e-14);
  arm.mass_times_derivative_dual(q, u, b);
  CHECK((a.tau - b.tau).norm() < 1e-12);
  CHECK((a.dtau_dq - b.dtau_dq).norm() < 1e-11);
}

ASSOCVAE_TEST(robot_inverse_dynamics_derivatives_match_fd) {
  const Arm arm = test_arm();
  const int n = arm.nq();
  ArmData a = arm.create_data(), e = arm.create_data();
  Rng rng(4);
  const double h = 1e-6;
  Eigen::VectorXd q = random_vector(rng, n), qd = random_vector(rng, n),
                  qdd = random_vector(rng, n);
  arm.inverse_dynamics_derivatives(q, qd, qdd, true, a);
  for (int j = 0; j < n; ++j) {
    Eigen::VectorXd p = q, m = q;
    p(j) += h;
    m(j) -= h;
    arm.inverse_dynamics(p, qd, qdd, true, e);
    Eigen::VectorXd tp = e.tau;
    arm.inverse_dynamics(m, qd, qdd, true, e);
    for (int i = 0; i < n; ++i) CHECK_NEAR(a.dtau_dq(i, j), (tp(i) - e.tau(i)) / (2 * h), 1e-6);
    p = qd;
    m = qd;
    p(j) += h;
    m(j) -= h;
    arm.inverse_dynamics(q, p, qdd, true, e);
    tp = e.tau;
    arm.inverse_dynamics(q, m, qdd, true, e);
    for (int i = 0; i < n; ++i) CHECK_NEAR(a.dtau_dqd(i, j), (tp(i) - e.tau(i)) / (2 * h), 1e-6);
  }
}

ASSOCVAE_TEST(robot_ik_reaches_a_reachable_pose_within_limits) {
  const Arm arm = test_arm();
  const int n = arm.nq();
  ArmData d = arm.create_data();
  Rng rng(5);
  IkSolver ik(arm);
  IkOptions opt;
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd qt(n);
    for (int i = 0; i < n; ++i) qt(i) = rng.uniform(-2.0, 2.0);
    arm.forward_kinematics(qt, d);
    const Eigen::Vector3d p = d.position;
    const Eigen::Matrix3d R = d.rotation;
    Eigen::VectorXd q = qt + 0.2 * random_vector(rng, n);
    IkResult r = ik.solve(p, &R, q, opt);
    CHECK(r.converged);
    CHECK(arm.within_limits(q));
    arm.forward_kinematics(q, d);
    CHECK((d.position - p).norm() < 1e-6);
  }
  // Far away: not converged, error reported, limits held.
  Eigen::VectorXd q = Eigen::VectorXd::Zero(n);
  IkResult r = ik.solve(Eigen::Vector3d(10, 0, 0), nullptr, q, opt);
  CHECK(!r.converged);
  CHECK(r.position_error > 8.0);
  CHECK(arm.within_limits(q));
  CHECK_THROWS(ik.solve(Eigen::Vector3d(NAN, 0, 0), nullptr, q, opt), InvalidArgument);
}

ASSOCVAE_TEST(robot_rotation_log_inverts_exp) {
  Rng rng(6);
  for (double angle : {1e-10, 1e-3, 1.0, 3.0, M_PI - 1e-6, M_PI}) {
    Eigen::Vector3d axis = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
    const Eigen::Vector3d w = rotation_log(R);
    const Eigen::Matrix3d R2 = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    CHECK((R - R2).norm() < 1e-7);
    CHECK_NEAR(w.norm(), angle, 1e-7);
  }
}

ASSOCVAE_TEST(robot_bad_input_throws) {
  const Arm arm = test_arm();
  ArmData d = arm.create_data();
  CHECK_THROWS(arm.forward_kinematics(Eigen::VectorXd::Zero(4), d), InvalidArgument);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(arm.nq());
  q(2) = NAN;
  CHECK_THROWS(arm.mass_matrix(q, d), InvalidArgument);
  CHECK_THROWS(arm.mass_times_derivative(Eigen::VectorXd::Zero(5), q, d), InvalidArgument);
  std::vector<Segment> fixed_only(2);
  CHECK_THROWS(Arm(fixed_only, "a", "b"), InvalidArgument);
  std::vector<Segment> zero_axis(1);
  zero_axis[0].type = JointType::Revolute;
  zero_axis[0].axis.setZero();
  CHECK_THROWS(Arm(zero_axis, "a", "b"), InvalidArgument);
  std::vector<Segment> bad_limits(1);
  bad_limits[0].type = JointType::Revolute;
  bad_limits[0].lower = 1.0;
  bad_limits[0].upper = -1.0;
  CHECK_THROWS(Arm(bad_limits, "a", "b"), InvalidArgument);
  std::vector<Segment> neg_mass(1);
  neg_mass[0].type = JointType::Revolute;
  neg_mass[0].child.mass = -1.0;
  CHECK_THROWS(Arm(neg_mass, "a", "b"), InvalidArgument);
}

ASSOCVAE_TEST(robot_batch_drivers_do_not_depend_on_threads) {
  const Arm arm = test_arm();
  const int n = arm.nq();
  Rng rng(9);
  const int N = 23;
  std::vector<Eigen::VectorXd> qs;
  for (int i = 0; i < N; ++i) qs.push_back(random_vector(rng, n));
  auto fk = [&](int threads) {
    std::vector<double> pos(3 * N);
    for_each_configuration(arm, N, threads, [&](ArmData& d, std::ptrdiff_t i) {
      arm.forward_kinematics(qs[i], d);
      for (int k = 0; k < 3; ++k) pos[3 * i + k] = d.position[k];
    });
    return pos;
  };
  const auto p1 = fk(1);
  CHECK(fk(2) == p1 && fk(5) == p1);
  ArmData cache = arm.create_data();
  int calls = 0;
  for_each_configuration(
      arm, 1, 4, [&](ArmData& d, std::ptrdiff_t) { calls += &d == &cache; }, &cache);
  CHECK(calls == 1);  // one configuration runs on the caller with the cached data
  // Path IK: the same paths for 1 and 3 threads, and as solve_path alone.
  const int P = 5, T = 6;
  std::vector<double> targets(P * T * 3), seeds(P * n);
  ArmData d = arm.create_data();
  for (int i = 0; i < P; ++i) {
    Eigen::VectorXd q0 = random_vector(rng, n, 0.5);
    for (int j = 0; j < n; ++j) seeds[i * n + j] = q0[j];
    for (int t = 0; t < T; ++t) {
      Eigen::VectorXd q = q0 + 0.02 * t * Eigen::VectorXd::Ones(n);
      arm.forward_kinematics(q, d);
      for (int k = 0; k < 3; ++k) targets[(i * T + t) * 3 + k] = d.position[k];
    }
  }
  IkOptions opt;
  auto run = [&](int threads, std::vector<double>& q, std::vector<int>& it) {
    q.assign(P * T * n, 0.0);
    it.assign(P * T, 0);
    std::unique_ptr<bool[]> conv(new bool[P * T]);
    std::vector<double> pe(P * T), re(P * T);
    ik_paths(arm, targets.data(), P, T, nullptr, seeds.data(), false, opt, threads, q.data(),
             conv.get(), it.data(), pe.data(), re.data());
    for (int k = 0; k < P * T; ++k) CHECK(conv[k] && pe[k] < 1e-6);
  };
  std::vector<double> q1, q3;
  std::vector<int> it1, it3;
  run(1, q1, it1);
  run(3, q3, it3);
  CHECK(q1 == q3 && it1 == it3);
  IkSolver solver(arm);
  std::vector<IkResult> res;
  std::vector<double> alone(T * n);
  solver.solve_path(targets.data() + 2 * T * 3, T, nullptr,
                    Eigen::Map<const Eigen::VectorXd>(seeds.data() + 2 * n, n), alone.data(), res,
                    opt);
  CHECK(std::equal(alone.begin(), alone.end(), q1.begin() + 2 * T * n));
  IkOptions bad;
  bad.max_step = 0;
  CHECK_THROWS(ik_paths(arm, targets.data(), P, T, nullptr, seeds.data(), false, bad, 1, q1.data(),
                        nullptr, it1.data(), nullptr, nullptr),
               InvalidArgument);
}
