// Serial-chain robot arm: kinematics and rigid-body dynamics in float64.
//
// An Arm is a fixed-base chain of revolute joints (fixed joints in between are
// folded into the neighbouring bodies). Body i is rigidly attached to the
// child side of joint i; its frame is
//     T_i = T_{i-1} * (R0_i, p0_i) * Rot(a_i, q_i),
// where (R0_i, p0_i) is the constant joint origin in the frame of body i-1
// (or of the base link for i = 0) and a_i is the unit joint axis. The tip
// frame is T_tip = T_{n-1} * (R_tip, p_tip). Every quantity is expressed in
// the base-link frame unless said otherwise.
//
// Provided (each templated internally on the scalar type, so that dual
// numbers give exact derivatives, see dual.hpp):
//   * forward kinematics  p(q) in R^3, R(q) in SO(3) of the tip;
//   * geometric Jacobian  J(q) = [J_v; J_w] (6 x n, linear rows first), with
//       J_v[:, i] = z_i x (p - o_i),  J_w[:, i] = z_i   (z_i = world axis of
//       joint i, o_i its origin), so [pdot; omega] = J(q) qdot;
//   * dJ_v/dq  (the derivative of the position Jacobian, 3 x n x n);
//   * joint-space inertia M(q) (composite rigid bodies, world frame);
//   * inverse dynamics tau = M(q) qdd + C(q, qd) qd + g(q) (recursive
//     Newton-Euler; gravity (0, 0, -9.81) m/s^2 in the base frame, or off);
//   * M(q) u and its exact derivative d(M(q) u)/dq (= dRNEA(q, 0, u)/dq with
//     gravity off), and dtau/dq, dtau/dqd of the full inverse dynamics.
// Friction, damping and rotor inertia are not modelled.
//
// Usage follows the model/data split: an Arm is immutable and shareable
// between threads; every call writes into an ArmData made by create_data(),
// whose buffers are sized once, so repeated calls do not allocate.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <string>
#include <vector>

#include "common/eigen.hpp"
#include "robot/dual.hpp"
#include "robot/vec3.hpp"

namespace assocvae::robot {

/// Number of tangent lanes used for dual-number derivatives (joints are
/// processed in chunks of this many directions).
constexpr int kLanes = 8;
using DualL = Dual<kLanes>;

/// Standard gravity used by inverse_dynamics (m/s^2, along -z of the base).
constexpr double kGravity = 9.81;

/// Mass properties of a rigid body in its own frame.
struct Inertial {
  double mass = 0.0;
  Eigen::Vector3d com = Eigen::Vector3d::Zero();      ///< centre of mass
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();  ///< rotational inertia about the com
};

enum class JointType { Fixed, Revolute };

/// One joint of the chain, from the base outwards, as read from a URDF: the
/// joint origin (child joint frame in the parent link frame), its type, axis
/// and limits, and the mass properties of its child link (already including
/// whatever hangs rigidly off that link outside the chain).
struct Segment {
  std::string name;
  JointType type = JointType::Fixed;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();
  Inertial child;
};

/// Preallocated per-body work arrays for one scalar type.
template <class S>
struct ArmWork {
  std::vector<M3<S>> R;  // world rotation of body i
  std::vector<V3<S>> o;  // world origin of body i
  std::vector<V3<S>> z;  // world joint axis of body i
  std::vector<S> q, qd, qdd, tau;
  std::vector<V3<S>> w, dw, a;  // body-frame angular velocity, acceleration, origin acceleration
  std::vector<V3<S>> f, n;      // body-frame force, moment about the body origin
  std::vector<M3<S>> Rrel;      // rotation of body i in body i-1
  M3<S> Rtip;
  V3<S> ptip;
  void resize(int nq) {
    R.resize(nq);
    o.resize(nq);
    z.resize(nq);
    q.resize(nq);
    qd.resize(nq);
    qdd.resize(nq);
    tau.resize(nq);
    w.resize(nq);
    dw.resize(nq);
    a.resize(nq);
    f.resize(nq);
    n.resize(nq);
    Rrel.resize(nq);
  }
};

/// Results and workspaces of the Arm calls (create with Arm::create_data()).
struct ArmData {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      ///< tip position p(q)
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< tip rotation R(q)
  Eigen::MatrixXd jacobian;                                ///< 6 x n geometric Jacobian [J_v; J_w]
  RowMatrixXd djacobian;     ///< 3n x n: row a*n + k, column j = d J_v[a, k] / d q_j
  Eigen::MatrixXd mass;      ///< n x n joint-space inertia M(q)
  Eigen::VectorXd tau;       ///< inverse dynamics or M(q) u
  Eigen::MatrixXd dtau_dq;   ///< n x n  d tau / d q  (or d(M u)/dq)
  Eigen::MatrixXd dtau_dqd;  ///< n x n  d tau / d qd
  ArmWork<double> wd;
  ArmWork<DualL> wx;
  // composite inertia scratch for the mass matrix (world frame)
  std::vector<double> cm;
  std::vector<V3<double>> ch;
  std::vector<M3<double>> cI;
  // world-frame spatial scratch for the analytic d(M u)/dq
  std::vector<V3<double>> sv, aw, av, fn, ff, hn, hf;
};

/// A fixed-base serial chain of revolute joints.
class Arm {
 public:
  /// Build from the joints from base to tip; fixed segments are folded into
  /// neighbouring bodies, inertias of links before the first movable joint
  /// (attached to the base) are dropped. tip_rotation/tip_translation is an
  /// extra constant offset of the tip frame in the tip link frame.
  Arm(const std::vector<Segment>& chain, std::string base_link, std::string tip_link,
      const Eigen::Matrix3d& tip_rotation = Eigen::Matrix3d::Identity(),
      const Eigen::Vector3d& tip_translation = Eigen::Vector3d::Zero());

  int nq() const { return static_cast<int>(bodies_.size()); }
  const std::vector<std::string>& joint_names() const { return names_; }
  const Eigen::VectorXd& lower() const { return lower_; }
  const Eigen::VectorXd& upper() const { return upper_; }
  const std::string& base_link() const { return base_link_; }
  const std::string& tip_link() const { return tip_link_; }
  /// Total mass of the moving bodies.
  double moving_mass() const;
  /// Mass properties of body i (in its own frame, joint origin as frame origin).
  Inertial body_inertial(int i) const;

  ArmData create_data() const;

  /// Tip pose into d.position, d.rotation.
  void forward_kinematics(CRef<VectorXd> q, ArmData& d) const;
  /// Tip pose and the 6 x n geometric Jacobian into d.jacobian.
  void jacobian(CRef<VectorXd> q, ArmData& d) const;
  /// Tip pose, Jacobian and d.djacobian = dJ_v/dq (exact, dual numbers).
  void position_jacobian_derivative(CRef<VectorXd> q, ArmData& d) const;
  /// Joint-space inertia matrix into d.mass (symmetric positive definite).
  void mass_matrix(CRef<VectorXd> q, ArmData& d) const;
  /// tau = M(q) qdd + C(q, qd) qd + g(q) into d.tau (g = 0 when !gravity).
  void inverse_dynamics(CRef<VectorXd> q, CRef<VectorXd> qd, CRef<VectorXd> qdd, bool gravity,
                        ArmData& d) const;
  /// d.tau = M(q) u (no velocity, no gravity: O(n) Newton-Euler pass).
  void mass_times(CRef<VectorXd> q, CRef<VectorXd> u, ArmData& d) const;
  /// d.tau = M(q) u and d.dtau_dq = d(M(q) u)/dq, analytic, O(n^2).
  ///
  /// With world-frame joint twists S_k = (z_k, o_k x z_k), accelerations
  /// a_j = sum_{k<=j} S_k u_k, body forces f_m = I_m a_m, F_j = sum_{m>=j} f_m
  /// and composite inertias IC_j = sum_{m>=j} I_m (so (M u)_i = S_i . F_i):
  ///     d(M u)_i/dq_j = -(IC_i S_i) . (S_j x a_j)                 for j < i,
  ///     d(M u)_i/dq_j =  S_i . (S_j x* F_j - IC_j (S_j x a_j))    for j >= i,
  /// using dS_k/dq_j = S_j x S_k (k > j), dI_m/dq_j = S_j x* I_m - I_m S_j x
  /// (m >= j) and (v x* f) . s = -f . (v x s).
  void mass_times_derivative(CRef<VectorXd> q, CRef<VectorXd> u, ArmData& d) const;
  /// Everything the torque-effort cost needs from one kinematics pass: tip
  /// pose, d.jacobian, d.mass = M(q), d.tau = M(q) u, d.dtau_dq = d(M(q) u)/dq
  /// (same values as the separate calls, about half their total cost).
  void effort_terms(CRef<VectorXd> q, CRef<VectorXd> u, ArmData& d) const;
  /// The same by forward-mode dual numbers through the Newton-Euler pass
  /// (independent implementation, kept as a cross-check).
  void mass_times_derivative_dual(CRef<VectorXd> q, CRef<VectorXd> u, ArmData& d) const;
  /// d.tau = inverse dynamics, d.dtau_dq and d.dtau_dqd its exact partial
  /// derivatives (dtau/dqdd is M(q)).
  void inverse_dynamics_derivatives(CRef<VectorXd> q, CRef<VectorXd> qd, CRef<VectorXd> qdd,
                                    bool gravity, ArmData& d) const;

  /// Throw InvalidArgument unless v has nq() finite entries.
  void check_vector(CRef<VectorXd> v, const char* name) const;
  /// Whether every q_i lies in [lower_i - tol, upper_i + tol].
  bool within_limits(CRef<VectorXd> q, double tol = 0.0) const;

  // Generic-scalar building blocks (used by the solvers built on the arm).
  /// World pose of every body and of the tip into w (w.q must hold q).
  template <class S>
  void kinematics(ArmWork<S>& w) const;
  /// Newton-Euler pass on w.q, w.qd, w.qdd -> w.tau.
  template <class S>
  void rnea(ArmWork<S>& w, bool velocity, bool gravity) const;

 private:
  struct Body {
    M3<double> R0;
    V3<double> p0;
    V3<double> axis;
    M3<double> K, K2;  // [axis]x and its square (Rodrigues)
    int zsign = 0;     // +1 / -1 when the axis is +z / -z (fast path), else 0
    double mass = 0.0;
    V3<double> h;   // first moment mass * com (body frame)
    M3<double> Io;  // rotational inertia about the body origin (body frame)
    V3<double> com;
    M3<double> Ic;  // about the com
  };
  template <class S>
  M3<S> joint_rotation(const Body& b, const S& q) const;
  // World-frame passes on d.wd (kinematics done): twists, accelerations for u
  // (if given), composite inertias and forces; then M(q) or d(M u)/dq from them.
  void composite_pass(ArmData& d, const double* u) const;
  void fill_mass(ArmData& d) const;
  void fill_effort_derivative(ArmData& d) const;
  /// R0_b * Rot(axis_b, q), with a fast path for z axes.
  template <class S>
  M3<S> joint_frame(const Body& b, const S& q) const;

  std::vector<Body> bodies_;
  std::vector<std::string> names_;
  Eigen::VectorXd lower_, upper_;
  M3<double> Rtip_;
  V3<double> ptip_;
  std::string base_link_, tip_link_;
};

}  // namespace assocvae::robot
