// assocvae._core.robot: the serial-chain arm (kinematics, dynamics, IK).
// Batched entry points take (N, n) arrays, release the GIL and split the
// batch over the engine's thread pool; a one-row call runs on the calling
// thread with a cached workspace (no allocation beyond the result).
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <memory>
#include <optional>

#include "arm_from_arrays.hpp"
#include "registry.hpp"
#include "robot/arm.hpp"
#include "robot/batch.hpp"
#include "robot/ik.hpp"

namespace py = pybind11;
using assocvae::bind::CArray;
using assocvae::bind::check_dim;
using assocvae::bind::check_ndim;
using assocvae::bind::make_arm;
using namespace assocvae::robot;

namespace {

struct PyArm {
  std::shared_ptr<const Arm> arm;
  ArmData cache;
  explicit PyArm(std::shared_ptr<const Arm> a) : arm(std::move(a)), cache(arm->create_data()) {}
};

using MapV = Eigen::Map<const Eigen::VectorXd>;

// fn(data, i) for i in [0, N) through the engine's driver: on the calling
// thread with the cached data when N == 1, otherwise without the GIL.
template <class F>
void run_batch(PyArm& self, py::ssize_t N, int threads, F&& fn) {
  if (N == 1) {
    for_each_configuration(*self.arm, 1, threads, fn, &self.cache);
    return;
  }
  py::gil_scoped_release release;
  for_each_configuration(*self.arm, N, threads, fn);
}

CArray<double> q_array(const CArray<double>& q, int n, const char* name) {
  check_ndim(q, 2, name);
  check_dim(q, 1, n, name);
  return q;
}

void same_rows(const CArray<double>& a, const CArray<double>& b, const char* name) {
  if (a.shape(0) != b.shape(0))
    throw py::value_error(std::string(name) + ": expected " + std::to_string(a.shape(0)) +
                          " rows like q, got " + std::to_string(b.shape(0)));
}

// q, qd, qdd checked as (N, n) batches of the same N; returns N
py::ssize_t state_rows(int n, CArray<double>& q, CArray<double>& qd, CArray<double>& qdd) {
  q = q_array(q, n, "q");
  qd = q_array(qd, n, "qd");
  qdd = q_array(qdd, n, "qdd");
  same_rows(q, qd, "qd");
  same_rows(q, qdd, "qdd");
  return q.shape(0);
}

template <class M>
void copy_out(const M& src, double* dst) {  // row-major copy of an Eigen matrix
  for (Eigen::Index r = 0; r < src.rows(); ++r)
    for (Eigen::Index c = 0; c < src.cols(); ++c) *dst++ = src(r, c);
}

// M(q) u and its q-derivative over a batch, through either Arm method
// (analytic or dual numbers): (N, n) q and u -> ((N, n), (N, n, n)).
using MassTimesDerivative = void (Arm::*)(assocvae::CRef<Eigen::VectorXd>,
                                          assocvae::CRef<Eigen::VectorXd>, ArmData&) const;

auto mass_times_derivative_binding(MassTimesDerivative method) {
  return [method](PyArm& self, CArray<double> q, CArray<double> u, int threads) {
    const int n = self.arm->nq();
    q = q_array(q, n, "q");
    u = q_array(u, n, "u");
    same_rows(q, u, "u");
    const py::ssize_t N = q.shape(0);
    CArray<double> out({N, py::ssize_t(n)}), D({N, py::ssize_t(n), py::ssize_t(n)});
    const double *qp = q.data(), *up = u.data();
    double *op = out.mutable_data(), *dp = D.mutable_data();
    run_batch(self, N, threads, [&](ArmData& d, std::ptrdiff_t i) {
      ((*self.arm).*method)(MapV(qp + i * n, n), MapV(up + i * n, n), d);
      copy_out(d.tau, op + n * i);
      copy_out(d.dtau_dq, dp + n * n * i);
    });
    return py::make_tuple(out, D);
  };
}

}  // namespace

ASSOCVAE_BIND(robot, m) {
  m.doc() = "Serial-chain arm: forward kinematics, Jacobians, inverse dynamics, IK (float64).";

  assocvae::bind::settings_class(
      py::class_<IkOptions>(m, "IkOptions",
                            "IK settings (cpp/robot/ik.hpp), in metres and radians: the engine's "
                            "defaults, read/write fields, validate() raises ValueError naming the "
                            "first bad setting.")
          .def_readwrite("max_iterations", &IkOptions::max_iterations)
          .def_readwrite("position_tolerance", &IkOptions::position_tolerance)
          .def_readwrite("orientation_tolerance", &IkOptions::orientation_tolerance)
          .def_readwrite("orientation_weight", &IkOptions::orientation_weight)
          .def_readwrite("damping", &IkOptions::damping)
          .def_readwrite("max_step", &IkOptions::max_step));

  py::class_<PyArm, std::shared_ptr<PyArm>>(m, "ArmModel",
                                            "Compiled serial-chain arm (see assocvae.robot.Arm).")
      .def(py::init([](const std::vector<std::string>& names, const std::vector<bool>& revolute,
                       CArray<double> rotations, CArray<double> translations, CArray<double> axes,
                       CArray<double> lower, CArray<double> upper, CArray<double> masses,
                       CArray<double> coms, CArray<double> inertias, const std::string& base,
                       const std::string& tip, CArray<double> tip_rotation,
                       CArray<double> tip_translation) {
             return std::make_shared<PyArm>(make_arm(names, revolute, rotations, translations, axes,
                                                     lower, upper, masses, coms, inertias, base,
                                                     tip, tip_rotation, tip_translation));
           }),
           py::arg("names"), py::arg("revolute"), py::arg("rotations"), py::arg("translations"),
           py::arg("axes"), py::arg("lower"), py::arg("upper"), py::arg("masses"), py::arg("coms"),
           py::arg("inertias"), py::arg("base_link"), py::arg("tip_link"), py::arg("tip_rotation"),
           py::arg("tip_translation"),
           "Build from the joints base -> tip (fixed joints folded into the bodies).")
      .def_property_readonly("nq", [](const PyArm& a) { return a.arm->nq(); })
      .def_property_readonly("joint_names", [](const PyArm& a) { return a.arm->joint_names(); })
      .def_property_readonly("lower",
                             [](const PyArm& a) { return Eigen::VectorXd(a.arm->lower()); })
      .def_property_readonly("upper",
                             [](const PyArm& a) { return Eigen::VectorXd(a.arm->upper()); })
      .def_property_readonly("moving_mass", [](const PyArm& a) { return a.arm->moving_mass(); })
      .def(
          "body_inertial",
          [](const PyArm& a, int i) {
            Inertial in = a.arm->body_inertial(i);
            return py::make_tuple(in.mass, Eigen::Vector3d(in.com), Eigen::Matrix3d(in.inertia));
          },
          py::arg("i"), "(mass, com (3,), inertia about com (3,3)) of moving body i, own frame.")
      .def(
          "fk",
          [](PyArm& self, CArray<double> q, int threads) {
            const int n = self.arm->nq();
            q = q_array(q, n, "q");
            const py::ssize_t N = q.shape(0);
            CArray<double> pos({N, py::ssize_t(3)}), rot({N, py::ssize_t(3), py::ssize_t(3)});
            const double* qp = q.data();
            double* pp = pos.mutable_data();
            double* rp = rot.mutable_data();
            run_batch(self, N, threads, [&](ArmData& d, std::ptrdiff_t i) {
              self.arm->forward_kinematics(MapV(qp + i * n, n), d);
              copy_out(d.position, pp + 3 * i);
              copy_out(d.rotation, rp + 9 * i);
            });
            return py::make_tuple(pos, rot);
          },
          py::arg("q"), py::arg("threads") = 0,
          "q (N, n) -> (position (N, 3), rotation (N, 3, 3)).")
      .def(
          "jacobian",
          [](PyArm& self, CArray<double> q, int threads) {
            const int n = self.arm->nq();
            q = q_array(q, n, "q");
            const py::ssize_t N = q.shape(0);
            CArray<double> J({N, py::ssize_t(6), py::ssize_t(n)});
            const double* qp = q.data();
            double* jp = J.mutable_data();
            run_batch(self, N, threads, [&](ArmData& d, std::ptrdiff_t i) {
              self.arm->jacobian(MapV(qp + i * n, n), d);
              copy_out(d.jacobian, jp + 6 * n * i);
            });
            return J;
          },
          py::arg("q"), py::arg("threads") = 0, "q (N, n) -> geometric Jacobian (N, 6, n).")
      .def(
          "position_jacobian_derivative",
          [](PyArm& self, CArray<double> q, int threads) {
            const int n = self.arm->nq();
            q = q_array(q, n, "q");
            const py::ssize_t N = q.shape(0);
            CArray<double> D({N, py::ssize_t(3), py::ssize_t(n), py::ssize_t(n)});
            const double* qp = q.data();
            double* dp = D.mutable_data();
            run_batch(self, N, threads, [&](ArmData& d, std::ptrdiff_t i) {
              self.arm->position_jacobian_derivative(MapV(qp + i * n, n), d);
              copy_out(d.djacobian, dp + 3 * n * n * i);
            });
            return D;
          },
          py::arg("q"), py::arg("threads") = 0,
          "q (N, n) -> dJ (N, 3, n, n) with dJ[:, a, k, j] = d J_v[a, k] / d q_j.")
      .def(
          "mass_matrix",
          [](PyArm& self, CArray<double> q, int threads) {
            const int n = self.arm->nq();
            q = q_array(q, n, "q");
            const py::ssize_t N = q.shape(0);
            CArray<double> M({N, py::ssize_t(n), py::ssize_t(n)});
            const double* qp = q.data();
            double* mp = M.mutable_data();
            run_batch(self, N, threads, [&](ArmData& d, std::ptrdiff_t i) {
              self.arm->mass_matrix(MapV(qp + i * n, n), d);
              copy_out(d.mass, mp + n * n * i);
            });
            return M;
          },
          py::arg("q"), py::arg("threads") = 0, "q (N, n) -> joint-space inertia M(q) (N, n, n).")
      .def(
          "inverse_dynamics",
          [](PyArm& self, CArray<double> q, CArray<double> qd, CArray<double> qdd, bool gravity,
             int threads) {
            const int n = self.arm->nq();
            const py::ssize_t N = state_rows(n, q, qd, qdd);
            CArray<double> tau({N, py::ssize_t(n)});
            const double *qp = q.data(), *vp = qd.data(), *ap = qdd.data();
            double* tp = tau.mutable_data();
            run_batch(self, N, threads, [&](ArmData& d, std::ptrdiff_t i) {
              self.arm->inverse_dynamics(MapV(qp + i * n, n), MapV(vp + i * n, n),
                                         MapV(ap + i * n, n), gravity, d);
              copy_out(d.tau, tp + n * i);
            });
            return tau;
          },
          py::arg("q"), py::arg("qd"), py::arg("qdd"), py::arg("gravity") = true,
          py::arg("threads") = 0, "Recursive Newton-Euler: (N, n) each -> tau (N, n).")
      .def(
          "inverse_dynamics_derivatives",
          [](PyArm& self, CArray<double> q, CArray<double> qd, CArray<double> qdd, bool gravity,
             int threads) {
            const int n = self.arm->nq();
            const py::ssize_t N = state_rows(n, q, qd, qdd);
            CArray<double> tau({N, py::ssize_t(n)}), dq({N, py::ssize_t(n), py::ssize_t(n)}),
                dqd({N, py::ssize_t(n), py::ssize_t(n)});
            const double *qp = q.data(), *vp = qd.data(), *ap = qdd.data();
            double *tp = tau.mutable_data(), *dp = dq.mutable_data(), *ep = dqd.mutable_data();
            run_batch(self, N, threads, [&](ArmData& d, std::ptrdiff_t i) {
              self.arm->inverse_dynamics_derivatives(MapV(qp + i * n, n), MapV(vp + i * n, n),
                                                     MapV(ap + i * n, n), gravity, d);
              copy_out(d.tau, tp + n * i);
              copy_out(d.dtau_dq, dp + n * n * i);
              copy_out(d.dtau_dqd, ep + n * n * i);
            });
            return py::make_tuple(tau, dq, dqd);
          },
          py::arg("q"), py::arg("qd"), py::arg("qdd"), py::arg("gravity") = true,
          py::arg("threads") = 0, "-> (tau (N, n), dtau/dq (N, n, n), dtau/dqd (N, n, n)).")
      .def(
          "mass_times",
          [](PyArm& self, CArray<double> q, CArray<double> u, int threads) {
            const int n = self.arm->nq();
            q = q_array(q, n, "q");
            u = q_array(u, n, "u");
            same_rows(q, u, "u");
            const py::ssize_t N = q.shape(0);
            CArray<double> out({N, py::ssize_t(n)});
            const double *qp = q.data(), *up = u.data();
            double* op = out.mutable_data();
            run_batch(self, N, threads, [&](ArmData& d, std::ptrdiff_t i) {
              self.arm->mass_times(MapV(qp + i * n, n), MapV(up + i * n, n), d);
              copy_out(d.tau, op + n * i);
            });
            return out;
          },
          py::arg("q"), py::arg("u"), py::arg("threads") = 0, "(N, n) each -> M(q) u (N, n).")
      .def("mass_times_derivative", mass_times_derivative_binding(&Arm::mass_times_derivative),
           py::arg("q"), py::arg("u"), py::arg("threads") = 0,
           "(N, n) each -> (M(q) u (N, n), d(M(q) u)/dq (N, n, n)), analytic.")
      .def("mass_times_derivative_dual",
           mass_times_derivative_binding(&Arm::mass_times_derivative_dual), py::arg("q"),
           py::arg("u"), py::arg("threads") = 0,
           "Same as mass_times_derivative, by dual numbers through Newton-Euler (cross-check).")
      .def(
          "effort_terms",
          [](PyArm& self, CArray<double> q, CArray<double> u, int threads) {
            const int n = self.arm->nq();
            q = q_array(q, n, "q");
            u = q_array(u, n, "u");
            same_rows(q, u, "u");
            const py::ssize_t N = q.shape(0);
            CArray<double> pos({N, py::ssize_t(3)}), J({N, py::ssize_t(6), py::ssize_t(n)}),
                M({N, py::ssize_t(n), py::ssize_t(n)}), Mu({N, py::ssize_t(n)}),
                D({N, py::ssize_t(n), py::ssize_t(n)});
            const double *qp = q.data(), *up = u.data();
            double *pp = pos.mutable_data(), *jp = J.mutable_data(), *mp = M.mutable_data(),
                   *op = Mu.mutable_data(), *dp = D.mutable_data();
            run_batch(self, N, threads, [&](ArmData& d, std::ptrdiff_t i) {
              self.arm->effort_terms(MapV(qp + i * n, n), MapV(up + i * n, n), d);
              copy_out(d.position, pp + 3 * i);
              copy_out(d.jacobian, jp + 6 * n * i);
              copy_out(d.mass, mp + n * n * i);
              copy_out(d.tau, op + n * i);
              copy_out(d.dtau_dq, dp + n * n * i);
            });
            return py::make_tuple(pos, J, M, Mu, D);
          },
          py::arg("q"), py::arg("u"), py::arg("threads") = 0,
          "One pass: (position (N, 3), Jacobian (N, 6, n), M (N, n, n), M u (N, n),"
          " d(M u)/dq (N, n, n)).")
      .def(
          "ik_paths",
          [](PyArm& self, CArray<double> targets, std::optional<CArray<double>> orientation,
             CArray<double> q_seed, const IkOptions& opt, int threads) {
            const int n = self.arm->nq();
            check_ndim(targets, 3, "targets");
            check_dim(targets, 2, 3, "targets");
            q_seed = q_array(q_seed, n, "q_seed");
            const py::ssize_t N = targets.shape(0), T = targets.shape(1);
            if (T < 1) throw py::value_error("targets: need at least one point per path");
            if (q_seed.shape(0) != N && q_seed.shape(0) != 1)
              throw py::value_error("q_seed: expected 1 or " + std::to_string(N) + " rows");
            Eigen::Matrix3d R;
            const Eigen::Matrix3d* Rp = nullptr;
            if (orientation) {
              check_ndim(*orientation, 2, "orientation");
              check_dim(*orientation, 0, 3, "orientation");
              check_dim(*orientation, 1, 3, "orientation");
              for (int r = 0; r < 3; ++r)
                for (int c = 0; c < 3; ++c) R(r, c) = orientation->at(r, c);
              Rp = &R;
            }
            CArray<double> qout({N, T, py::ssize_t(n)}), perr({N, T}), rerr({N, T});
            py::array_t<bool> conv({N, T});
            py::array_t<int> iters({N, T});
            {
              py::gil_scoped_release release;
              ik_paths(*self.arm, targets.data(), N, static_cast<int>(T), Rp, q_seed.data(),
                       q_seed.shape(0) == 1, opt, threads, qout.mutable_data(), conv.mutable_data(),
                       iters.mutable_data(), perr.mutable_data(), rerr.mutable_data());
            }
            return py::make_tuple(qout, conv, iters, perr, rerr);
          },
          py::arg("targets"), py::arg("orientation"), py::arg("q_seed"),
          py::arg("options") = IkOptions(), py::arg("threads") = 0,
          "Path IK for N paths: targets (N, T, 3), orientation (3, 3) or None, q_seed (1 or N, n)"
          " -> (q (N, T, n), converged (N, T), iterations (N, T), position error (N, T) m,"
          " orientation error (N, T) rad).");

  m.def(
      "rotation_log",
      [](CArray<double> R) {
        check_ndim(R, 2, "R");
        check_dim(R, 0, 3, "R");
        check_dim(R, 1, 3, "R");
        Eigen::Matrix3d M;
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) M(r, c) = R.at(r, c);
        return Eigen::Vector3d(rotation_log(M));
      },
      py::arg("R"), "Rotation vector w with exp([w]x) = R.");
  m.attr("GRAVITY") = kGravity;
  m.attr("DUAL_LANES") = kLanes;
}
