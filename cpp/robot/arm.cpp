#include "robot/arm.hpp"

#include <Eigen/LU>
#include <cmath>
#include <utility>

#include "common/error.hpp"

namespace assocvae::robot {

namespace {

// R I R^T - m c c^T + m |c|^2 1: rotational inertia about the world origin of
// a body with com-inertia I (body frame), rotation R and world com c.
M3<double> world_inertia(const M3<double>& R, const M3<double>& Ic, double m, const V3<double>& c) {
  M3<double> RI = R * Ic;
  M3<double> out;
  const double cc = m * dot(c, c);
  for (int r = 0; r < 3; ++r)
    for (int s = r; s < 3; ++s) {
      const double v = RI.m[r][0] * R.m[s][0] + RI.m[r][1] * R.m[s][1] + RI.m[r][2] * R.m[s][2] -
                       m * c[r] * c[s] + (r == s ? cc : 0.0);
      out.m[r][s] = v;
      out.m[s][r] = v;
    }
  return out;
}

M3<double> to_m3(const Eigen::Matrix3d& a) { return M3<double>::from(a); }
V3<double> to_v3(const Eigen::Vector3d& a) { return V3<double>::from(a); }

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d k;
  k << 0, -v(2), v(1), v(2), 0, -v(0), -v(1), v(0), 0;
  return k;
}

// Accumulates rigid bodies expressed in one frame: mass, first moment and
// rotational inertia about the frame origin.
struct MassAccumulator {
  double m = 0.0;
  Eigen::Vector3d h = Eigen::Vector3d::Zero();
  Eigen::Matrix3d Io = Eigen::Matrix3d::Zero();
  void add(const Inertial& in, const Eigen::Matrix3d& R, const Eigen::Vector3d& p) {
    ASSOCVAE_CHECK(std::isfinite(in.mass) && in.mass >= 0.0,
                   "link mass must be finite and >= 0, got ", in.mass);
    ASSOCVAE_CHECK(in.com.allFinite() && in.inertia.allFinite(), "link inertial must be finite");
    const Eigen::Vector3d c = p + R * in.com;
    m += in.mass;
    h += in.mass * c;
    Io += R * in.inertia * R.transpose() +
          in.mass * (c.squaredNorm() * Eigen::Matrix3d::Identity() - c * c.transpose());
  }
};

}  // namespace

Arm::Arm(const std::vector<Segment>& chain, std::string base_link, std::string tip_link,
         const Eigen::Matrix3d& tip_rotation, const Eigen::Vector3d& tip_translation)
    : base_link_(std::move(base_link)), tip_link_(std::move(tip_link)) {
  ASSOCVAE_CHECK(tip_rotation.allFinite() && tip_translation.allFinite(),
                 "tip offset must be finite");
  ASSOCVAE_CHECK(
      (tip_rotation * tip_rotation.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-6 &&
          tip_rotation.determinant() > 0.0,
      "tip offset rotation must be a rotation matrix");
  Eigen::Matrix3d Racc = Eigen::Matrix3d::Identity();
  Eigen::Vector3d pacc = Eigen::Vector3d::Zero();
  std::vector<MassAccumulator> acc;
  std::vector<double> lo, hi;
  std::vector<Eigen::Matrix3d> R0s;
  std::vector<Eigen::Vector3d> p0s, axes;
  for (const Segment& s : chain) {
    ASSOCVAE_CHECK(s.rotation.allFinite() && s.translation.allFinite(), "joint '", s.name,
                   "': origin must be finite");
    ASSOCVAE_CHECK(
        (s.rotation * s.rotation.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-6,
        "joint '", s.name, "': origin rotation is not orthonormal");
    if (s.type == JointType::Revolute) {
      const double an = s.axis.norm();
      ASSOCVAE_CHECK(std::isfinite(an) && an > 1e-12, "joint '", s.name,
                     "': axis must be non-zero");
      ASSOCVAE_CHECK(!std::isnan(s.lower) && !std::isnan(s.upper) && s.lower <= s.upper, "joint '",
                     s.name, "': limits must satisfy lower <= upper, got [", s.lower, ", ", s.upper,
                     "]");
      R0s.push_back(Racc * s.rotation);
      p0s.push_back(pacc + Racc * s.translation);
      axes.push_back(s.axis / an);
      names_.push_back(s.name);
      lo.push_back(s.lower);
      hi.push_back(s.upper);
      Racc.setIdentity();
      pacc.setZero();
      acc.emplace_back();
      acc.back().add(s.child, Racc, pacc);
    } else {
      pacc = pacc + Racc * s.translation;
      Racc = Racc * s.rotation;
      if (!acc.empty()) acc.back().add(s.child, Racc, pacc);
    }
  }
  ASSOCVAE_CHECK(!acc.empty(), "chain '", base_link_, "' -> '", tip_link_,
                 "' has no revolute joint");
  const int n = static_cast<int>(acc.size());
  bodies_.resize(n);
  lower_.resize(n);
  upper_.resize(n);
  for (int i = 0; i < n; ++i) {
    Body& b = bodies_[i];
    b.R0 = to_m3(R0s[i]);
    b.p0 = to_v3(p0s[i]);
    b.axis = to_v3(axes[i]);
    const Eigen::Matrix3d K = skew(axes[i]);
    b.K = to_m3(K);
    b.K2 = to_m3(K * K);
    if (axes[i](0) == 0.0 && axes[i](1) == 0.0) b.zsign = axes[i](2) > 0 ? 1 : -1;
    const MassAccumulator& a = acc[i];
    b.mass = a.m;
    b.h = to_v3(a.h);
    b.Io = to_m3(a.Io);
    const Eigen::Vector3d c = a.m > 0 ? Eigen::Vector3d(a.h / a.m) : Eigen::Vector3d::Zero();
    b.com = to_v3(c);
    b.Ic = to_m3(a.Io - a.m * (c.squaredNorm() * Eigen::Matrix3d::Identity() - c * c.transpose()));
    lower_(i) = lo[i];
    upper_(i) = hi[i];
  }
  Rtip_ = to_m3(Racc * tip_rotation);
  ptip_ = to_v3(pacc + Racc * tip_translation);
}

double Arm::moving_mass() const {
  double m = 0.0;
  for (const Body& b : bodies_) m += b.mass;
  return m;
}

Inertial Arm::body_inertial(int i) const {
  ASSOCVAE_CHECK(i >= 0 && i < nq(), "body index ", i, " out of range [0, ", nq(), ")");
  const Body& b = bodies_[i];
  Inertial in;
  in.mass = b.mass;
  for (int r = 0; r < 3; ++r) {
    in.com(r) = b.com[r];
    for (int c = 0; c < 3; ++c) in.inertia(r, c) = b.Ic(r, c);
  }
  return in;
}

ArmData Arm::create_data() const {
  const int n = nq();
  ArmData d;
  d.jacobian = Eigen::MatrixXd::Zero(6, n);
  d.djacobian = RowMatrixXd::Zero(3 * n, n);
  d.mass = Eigen::MatrixXd::Zero(n, n);
  d.tau = Eigen::VectorXd::Zero(n);
  d.dtau_dq = Eigen::MatrixXd::Zero(n, n);
  d.dtau_dqd = Eigen::MatrixXd::Zero(n, n);
  d.wd.resize(n);
  d.wx.resize(n);
  d.cm.resize(n + 1);
  d.ch.resize(n + 1);
  d.cI.resize(n + 1);
  for (auto* v : {&d.sv, &d.aw, &d.av, &d.fn, &d.ff, &d.hn, &d.hf}) v->resize(n + 1);
  return d;
}

void Arm::check_vector(CRef<VectorXd> v, const char* name) const {
  ASSOCVAE_CHECK(v.size() == nq(), name, ": expected ", nq(), " joint values, got ", v.size());
  ASSOCVAE_CHECK(v.allFinite(), name, ": contains NaN or Inf");
}

bool Arm::within_limits(CRef<VectorXd> q, double tol) const {
  check_vector(q, "q");
  for (int i = 0; i < nq(); ++i)
    if (q(i) < lower_(i) - tol || q(i) > upper_(i) + tol) return false;
  return true;
}

template <class S>
M3<S> Arm::joint_rotation(const Body& b, const S& q) const {
  using std::cos;
  using std::sin;
  const S s = sin(q);
  const S omc = 1.0 - cos(q);
  M3<S> r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      r.m[i][j] = s * b.K.m[i][j] + omc * b.K2.m[i][j];
      if (i == j) r.m[i][j] = r.m[i][j] + 1.0;
    }
  return r;
}

template <class S>
M3<S> Arm::joint_frame(const Body& b, const S& q) const {
  if (b.zsign == 0) return b.R0 * joint_rotation(b, q);
  using std::cos;
  using std::sin;
  const S c = cos(q);
  const S s = b.zsign > 0 ? sin(q) : -sin(q);
  // R0 * [[c, -s, 0], [s, c, 0], [0, 0, 1]]
  M3<S> r;
  for (int i = 0; i < 3; ++i) {
    r.m[i][0] = c * b.R0.m[i][0] + s * b.R0.m[i][1];
    r.m[i][1] = c * b.R0.m[i][1] - s * b.R0.m[i][0];
    r.m[i][2] = S(b.R0.m[i][2]);
  }
  return r;
}

template <class S>
void Arm::kinematics(ArmWork<S>& w) const {
  const int n = nq();
  for (int i = 0; i < n; ++i) {
    const Body& b = bodies_[i];
    w.Rrel[i] = joint_frame(b, w.q[i]);
    if (i == 0) {
      w.o[i] = V3<S>(b.p0);
      w.R[i] = w.Rrel[i];
      w.z[i] = V3<S>(b.R0 * b.axis);
    } else {
      w.o[i] = w.o[i - 1] + w.R[i - 1] * b.p0;
      w.z[i] = w.R[i - 1] * (b.R0 * b.axis);
      w.R[i] = w.R[i - 1] * w.Rrel[i];
    }
  }
  w.Rtip = w.R[n - 1] * Rtip_;
  w.ptip = w.o[n - 1] + w.R[n - 1] * ptip_;
}

template <class S>
void Arm::rnea(ArmWork<S>& w, bool velocity, bool gravity) const {
  const int n = nq();
  V3<S> wp, dwp, ap;
  if (gravity) ap.z = S(kGravity);  // base accelerates upwards <=> gravity downwards
  for (int i = 0; i < n; ++i) {
    const Body& b = bodies_[i];
    const M3<S> Rr = joint_frame(b, w.q[i]);
    w.Rrel[i] = Rr;
    const V3<S> ai = velocity ? tmul(Rr, ap + cross(dwp, b.p0) + cross(wp, cross(wp, b.p0)))
                              : tmul(Rr, ap + cross(dwp, b.p0));
    V3<S> wi, dwi;
    if (velocity) {
      const V3<S> wpi = tmul(Rr, wp);
      const V3<S> spin = w.qd[i] * b.axis;
      wi = wpi + spin;
      dwi = tmul(Rr, dwp) + cross(wpi, spin) + w.qdd[i] * b.axis;
      w.f[i] = b.mass * ai + cross(dwi, b.h) + cross(wi, cross(wi, b.h));
      w.n[i] = b.Io * dwi + cross(wi, b.Io * wi) + cross(b.h, ai);
    } else {
      dwi = tmul(Rr, dwp) + w.qdd[i] * b.axis;
      w.f[i] = b.mass * ai + cross(dwi, b.h);
      w.n[i] = b.Io * dwi + cross(b.h, ai);
    }
    wp = wi;
    dwp = dwi;
    ap = ai;
  }
  for (int i = n - 1; i >= 0; --i) {
    if (i + 1 < n) {
      const V3<S> fc = w.Rrel[i + 1] * w.f[i + 1];
      w.f[i] += fc;
      w.n[i] += w.Rrel[i + 1] * w.n[i + 1] + cross(bodies_[i + 1].p0, fc);
    }
    w.tau[i] = dot(w.n[i], bodies_[i].axis);
  }
}

template void Arm::kinematics<double>(ArmWork<double>&) const;
template void Arm::kinematics<DualL>(ArmWork<DualL>&) const;
template void Arm::rnea<double>(ArmWork<double>&, bool, bool) const;
template void Arm::rnea<DualL>(ArmWork<DualL>&, bool, bool) const;

void Arm::forward_kinematics(CRef<VectorXd> q, ArmData& d) const {
  check_vector(q, "q");
  ArmWork<double>& w = d.wd;
  for (int i = 0; i < nq(); ++i) w.q[i] = q(i);
  kinematics(w);
  for (int r = 0; r < 3; ++r) {
    d.position(r) = w.ptip[r];
    for (int c = 0; c < 3; ++c) d.rotation(r, c) = w.Rtip(r, c);
  }
}

void Arm::jacobian(CRef<VectorXd> q, ArmData& d) const {
  forward_kinematics(q, d);
  const ArmWork<double>& w = d.wd;
  for (int i = 0; i < nq(); ++i) {
    const V3<double> jv = cross(w.z[i], w.ptip - w.o[i]);
    for (int r = 0; r < 3; ++r) {
      d.jacobian(r, i) = jv[r];
      d.jacobian(3 + r, i) = w.z[i][r];
    }
  }
}

void Arm::position_jacobian_derivative(CRef<VectorXd> q, ArmData& d) const {
  jacobian(q, d);
  const int n = nq();
  ArmWork<DualL>& w = d.wx;
  for (int c0 = 0; c0 < n; c0 += kLanes) {
    for (int i = 0; i < n; ++i) w.q[i] = DualL::variable(q(i), i - c0);
    kinematics(w);
    for (int k = 0; k < n; ++k) {
      const V3<DualL> jv = cross(w.z[k], w.ptip - w.o[k]);
      for (int a = 0; a < 3; ++a)
        for (int l = 0; l < kLanes && c0 + l < n; ++l) d.djacobian(a * n + k, c0 + l) = jv[a].d[l];
    }
  }
}

void Arm::composite_pass(ArmData& d, const double* u) const {
  const int n = nq();
  const ArmWork<double>& w = d.wd;
  // Forward: joint twists S_j = (z_j, o_j x z_j) and, with u, the spatial
  // accelerations a_j = sum_{k<=j} S_k u_k (world frame, about the origin).
  V3<double> aw, av;
  for (int j = 0; j < n; ++j) {
    d.sv[j] = cross(w.o[j], w.z[j]);
    if (u) {
      aw = aw + u[j] * w.z[j];
      av = av + u[j] * d.sv[j];
      d.aw[j] = aw;
      d.av[j] = av;
    }
  }
  // Backward: composite inertias of bodies j..n-1 (mass, first moment,
  // rotational inertia about the world origin) and, with u, F_j = sum I_m a_m.
  d.cm[n] = 0.0;
  d.ch[n] = V3<double>();
  d.cI[n] = M3<double>();
  d.fn[n] = V3<double>();
  d.ff[n] = V3<double>();
  for (int j = n - 1; j >= 0; --j) {
    const Body& b = bodies_[j];
    const V3<double> c = w.o[j] + w.R[j] * b.com;
    const M3<double> I = world_inertia(w.R[j], b.Ic, b.mass, c);
    const V3<double> h = b.mass * c;
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) d.cI[j](r, k) = I(r, k) + d.cI[j + 1](r, k);
    d.cm[j] = d.cm[j + 1] + b.mass;
    d.ch[j] = d.ch[j + 1] + h;
    if (u) {
      d.fn[j] = d.fn[j + 1] + I * d.aw[j] + cross(h, d.av[j]);
      d.ff[j] = d.ff[j + 1] + b.mass * d.av[j] + cross(d.aw[j], h);
    }
  }
  // IC_i S_i (a force): the columns of the composite-rigid-body algorithm.
  for (int i = 0; i < n; ++i) {
    d.hn[i] = d.cI[i] * w.z[i] + cross(d.ch[i], d.sv[i]);
    d.hf[i] = d.cm[i] * d.sv[i] + cross(w.z[i], d.ch[i]);
  }
}

void Arm::fill_mass(ArmData& d) const {
  const int n = nq();
  const ArmWork<double>& w = d.wd;
  // M_ij = S_i . (IC_j S_j) for i <= j.
  for (int j = 0; j < n; ++j)
    for (int i = 0; i <= j; ++i) {
      const double mij = dot(w.z[i], d.hn[j]) + dot(d.sv[i], d.hf[j]);
      d.mass(i, j) = mij;
      d.mass(j, i) = mij;
    }
}

void Arm::fill_effort_derivative(ArmData& d) const {
  const int n = nq();
  const ArmWork<double>& w = d.wd;
  for (int j = 0; j < n; ++j) {
    const V3<double>& z = w.z[j];
    const V3<double>& v = d.sv[j];
    // psi = S_j x a_j (motion cross product)
    const V3<double> pw = cross(z, d.aw[j]);
    const V3<double> pv = cross(z, d.av[j]) + cross(v, d.aw[j]);
    // G = S_j x* F_j - IC_j psi (a force)
    const V3<double> Gn =
        cross(z, d.fn[j]) + cross(v, d.ff[j]) - (d.cI[j] * pw + cross(d.ch[j], pv));
    const V3<double> Gf = cross(z, d.ff[j]) - (d.cm[j] * pv + cross(pw, d.ch[j]));
    for (int i = 0; i <= j; ++i) d.dtau_dq(i, j) = dot(w.z[i], Gn) + dot(d.sv[i], Gf);
    for (int i = j + 1; i < n; ++i) d.dtau_dq(i, j) = -(dot(d.hn[i], pw) + dot(d.hf[i], pv));
  }
  for (int i = 0; i < n; ++i) d.tau(i) = dot(w.z[i], d.fn[i]) + dot(d.sv[i], d.ff[i]);
}

void Arm::mass_matrix(CRef<VectorXd> q, ArmData& d) const {
  check_vector(q, "q");
  ArmWork<double>& w = d.wd;
  for (int i = 0; i < nq(); ++i) w.q[i] = q(i);
  kinematics(w);
  composite_pass(d, nullptr);
  fill_mass(d);
}

void Arm::inverse_dynamics(CRef<VectorXd> q, CRef<VectorXd> qd, CRef<VectorXd> qdd, bool gravity,
                           ArmData& d) const {
  check_vector(q, "q");
  check_vector(qd, "qd");
  check_vector(qdd, "qdd");
  ArmWork<double>& w = d.wd;
  for (int i = 0; i < nq(); ++i) {
    w.q[i] = q(i);
    w.qd[i] = qd(i);
    w.qdd[i] = qdd(i);
  }
  rnea(w, true, gravity);
  for (int i = 0; i < nq(); ++i) d.tau(i) = w.tau[i];
}

void Arm::mass_times(CRef<VectorXd> q, CRef<VectorXd> u, ArmData& d) const {
  check_vector(q, "q");
  check_vector(u, "u");
  ArmWork<double>& w = d.wd;
  for (int i = 0; i < nq(); ++i) {
    w.q[i] = q(i);
    w.qdd[i] = u(i);
  }
  rnea(w, false, false);
  for (int i = 0; i < nq(); ++i) d.tau(i) = w.tau[i];
}

void Arm::mass_times_derivative(CRef<VectorXd> q, CRef<VectorXd> u, ArmData& d) const {
  check_vector(q, "q");
  check_vector(u, "u");
  ArmWork<double>& w = d.wd;
  for (int i = 0; i < nq(); ++i) w.q[i] = q(i);
  kinematics(w);
  composite_pass(d, u.data());
  fill_effort_derivative(d);
}

void Arm::effort_terms(CRef<VectorXd> q, CRef<VectorXd> u, ArmData& d) const {
  jacobian(q, d);  // checks q; kinematics into d.wd
  check_vector(u, "u");
  composite_pass(d, u.data());
  fill_mass(d);
  fill_effort_derivative(d);
}

void Arm::mass_times_derivative_dual(CRef<VectorXd> q, CRef<VectorXd> u, ArmData& d) const {
  check_vector(q, "q");
  check_vector(u, "u");
  const int n = nq();
  ArmWork<DualL>& w = d.wx;
  for (int i = 0; i < n; ++i) w.qdd[i] = DualL(u(i));
  for (int c0 = 0; c0 < n; c0 += kLanes) {
    for (int i = 0; i < n; ++i) w.q[i] = DualL::variable(q(i), i - c0);
    rnea(w, false, false);
    for (int i = 0; i < n; ++i) {
      if (c0 == 0) d.tau(i) = w.tau[i].v;
      for (int l = 0; l < kLanes && c0 + l < n; ++l) d.dtau_dq(i, c0 + l) = w.tau[i].d[l];
    }
  }
}

void Arm::inverse_dynamics_derivatives(CRef<VectorXd> q, CRef<VectorXd> qd, CRef<VectorXd> qdd,
                                       bool gravity, ArmData& d) const {
  check_vector(q, "q");
  check_vector(qd, "qd");
  check_vector(qdd, "qdd");
  const int n = nq();
  ArmWork<DualL>& w = d.wx;
  for (int i = 0; i < n; ++i) w.qdd[i] = DualL(qdd(i));
  // Directions 0..n-1 are q, n..2n-1 are qd.
  for (int c0 = 0; c0 < 2 * n; c0 += kLanes) {
    for (int i = 0; i < n; ++i) {
      w.q[i] = DualL::variable(q(i), i - c0);
      w.qd[i] = DualL::variable(qd(i), n + i - c0);
    }
    rnea(w, true, gravity);
    for (int i = 0; i < n; ++i) {
      if (c0 == 0) d.tau(i) = w.tau[i].v;
      for (int l = 0; l < kLanes && c0 + l < 2 * n; ++l) {
        const int dir = c0 + l;
        if (dir < n)
          d.dtau_dq(i, dir) = w.tau[i].d[l];
        else
          d.dtau_dqd(i, dir - n) = w.tau[i].d[l];
      }
    }
  }
}

}  // namespace assocvae::robot
