// assocvae._core.ilqr: the writing problem and its batched solver.
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "arm_from_arrays.hpp"
#include "ilqr/batch.hpp"
#include "ilqr/ilqr.hpp"
#include "ilqr/numdiff.hpp"
#include "ilqr/writing.hpp"
#include "motion/basis.hpp"
#include "registry.hpp"
#include "robot/arm.hpp"
#include "robot/ik.hpp"

namespace py = pybind11;
using namespace assocvae;
using namespace assocvae::ilqr;
using assocvae::bind::CArray;

namespace {

Eigen::Map<const RowMatrixXd> mat(const double* p, Eigen::Index r, Eigen::Index c) {
  return Eigen::Map<const RowMatrixXd>(p, r, c);
}

py::dict derivs_to_dict(const StepDerivatives& d) {
  py::dict r;
  auto m = [](const Eigen::MatrixXd& a) {
    CArray<double> o({a.rows(), a.cols()});
    Eigen::Map<RowMatrixXd>(o.mutable_data(), a.rows(), a.cols()) = a;
    return o;
  };
  auto v = [](const Eigen::VectorXd& a) {
    CArray<double> o(a.size());
    std::copy(a.data(), a.data() + a.size(), o.mutable_data());
    return o;
  };
  r["fx"] = m(d.fx);
  r["fu"] = m(d.fu);
  r["lx"] = v(d.lx);
  r["lu"] = v(d.lu);
  r["lxx"] = m(d.lxx);
  r["luu"] = m(d.luu);
  r["lux"] = m(d.lux);
  return r;
}

// The compiled arm the solvers run on, built from the same chain description
// as assocvae.robot.Arm (see assocvae.ilqr._arm_handle).
struct ArmHandle {
  std::shared_ptr<const robot::Arm> arm;
};

ArmHandle make_handle(const std::vector<std::string>& names, const std::vector<bool>& revolute,
                      CArray<double> rotations, CArray<double> translations, CArray<double> axes,
                      CArray<double> lower, CArray<double> upper, CArray<double> masses,
                      CArray<double> coms, CArray<double> inertias, const std::string& base,
                      const std::string& tip, CArray<double> tip_rotation,
                      CArray<double> tip_translation) {
  return ArmHandle{bind::make_arm(names, revolute, rotations, translations, axes, lower, upper,
                                  masses, coms, inertias, base, tip, tip_rotation,
                                  tip_translation)};
}

// The engine's batch result as numpy arrays that view its buffers (no copy):
// every array keeps the result alive through a capsule.
py::dict batch_dict(std::unique_ptr<WritingBatch> owned) {
  std::shared_ptr<WritingBatch> r(std::move(owned));
  py::capsule keep(new std::shared_ptr<WritingBatch>(r),
                   [](void* p) { delete static_cast<std::shared_ptr<WritingBatch>*>(p); });
  const py::ssize_t B = r->letters, T = r->points, n = r->joints;
  auto view = [&](auto* data, std::vector<py::ssize_t> shape) {
    using S = std::remove_cv_t<std::remove_pointer_t<decltype(data)>>;
    return py::array_t<S>(shape, data, keep);
  };
  py::dict out;
  out["q"] = view(r->q.data(), {B, T, n});
  out["qd"] = view(r->qd.data(), {B, T, n});
  out["u"] = view(r->u.data(), {B, T - 1, n});
  out["path"] = view(r->path.data(), {B, T, 3});
  out["q_init"] = view(r->q_init.data(), {B, T, n});
  out["iterations"] = view(r->iterations.data(), {B});
  out["reason"] = view(r->reason.data(), {B});
  out["converged"] = view(r->converged.data(), {B});
  out["within_limits"] = view(r->within_limits.data(), {B});
  out["ok"] = view(r->ok.data(), {B});
  out["cost"] = view(r->cost.data(), {B});
  out["initial_cost"] = view(r->initial_cost.data(), {B});
  out["mean_error_mm"] = view(r->mean_error_mm.data(), {B});
  out["max_error_mm"] = view(r->max_error_mm.data(), {B});
  out["tracking_cost"] = view(r->tracking_cost.data(), {B});
  out["effort_cost"] = view(r->effort_cost.data(), {B});
  out["limit_cost"] = view(r->limit_cost.data(), {B});
  out["ik_converged"] = view(r->ik_converged.data(), {B});
  out["ik_max_error_mm"] = view(r->ik_max_error_mm.data(), {B});
  out["ik_worst_point"] = view(r->ik_worst_point.data(), {B});
  if (r->xm.size()) out["xm"] = view(r->xm.data(), {B, static_cast<py::ssize_t>(r->xm.cols())});
  out["errors"] = r->errors;
  return out;
}

}  // namespace

ASSOCVAE_BIND(ilqr, m) {
  m.doc() = "iLQR for the letter-writing problem (see assocvae.ilqr)";

  bind::settings_class(
      py::class_<Options>(m, "Options",
                          bind::settings_doc("iLQR settings", "cpp/ilqr/ilqr.hpp").c_str())
          .def_readwrite("max_iterations", &Options::max_iterations)
          .def_readwrite("cost_tol", &Options::cost_tol)
          .def_readwrite("grad_tol", &Options::grad_tol)
          .def_readwrite("accept_ratio", &Options::accept_ratio)
          .def_readwrite("line_search_steps", &Options::line_search_steps)
          .def_readwrite("alpha_decay", &Options::alpha_decay)
          .def_readwrite("mu_init", &Options::mu_init)
          .def_readwrite("mu_min", &Options::mu_min)
          .def_readwrite("mu_max", &Options::mu_max)
          .def_readwrite("mu_factor", &Options::mu_factor)
          .def_readwrite("step_increase", &Options::step_increase)
          .def_readwrite("step_decrease", &Options::step_decrease)
          .def_property(
              "regularisation",
              [](const Options& o) { return std::string(to_string(o.regularisation)); },
              [](Options& o, const std::string& s) { o.regularisation = parse_regularisation(s); },
              "'state' (V_xx + mu I), 'control' (Q_uu + mu I) or 'both'."));

  bind::settings_class(
      py::class_<WritingCost>(
          m, "WritingCost",
          "Weights of the writing cost (cpp/ilqr/writing.hpp): the engine's defaults, "
          "read/write fields, validate() raises ValueError naming the first bad setting.")
          .def_property(
              "weights",
              [](const WritingCost& c) {
                return std::vector<double>{c.weights[0], c.weights[1], c.weights[2]};
              },
              [](WritingCost& c, const std::vector<double>& w) {
                ASSOCVAE_CHECK(w.size() == 3, "weights: expected 3 values, got ", w.size());
                c.weights = Eigen::Vector3d(w[0], w[1], w[2]);
              },
              "Diagonal of W on (x, y, z) of the base frame.")
          .def_readwrite("effort", &WritingCost::effort)
          .def_readwrite("position_scale", &WritingCost::position_scale)
          .def_readwrite("dt", &WritingCost::dt)
          .def_readwrite("limit_weight", &WritingCost::limit_weight)
          .def_readwrite("limit_margin", &WritingCost::limit_margin));

  py::class_<ArmHandle>(m, "WritingArm",
                        "Compiled arm for the writing solvers (see assocvae.ilqr).")
      .def(py::init(&make_handle), py::arg("names"), py::arg("revolute"), py::arg("rotations"),
           py::arg("translations"), py::arg("axes"), py::arg("lower"), py::arg("upper"),
           py::arg("masses"), py::arg("coms"), py::arg("inertias"), py::arg("base_link"),
           py::arg("tip_link"), py::arg("tip_rotation"), py::arg("tip_translation"))
      .def_property_readonly("nq", [](const ArmHandle& h) { return h.arm->nq(); });

  m.def(
      "solve_writing",
      [](const ArmHandle& handle, CArray<double> targets, CArray<double> q_init,
         const WritingCost& c, const Options& o, int threads) {
        const robot::Arm& arm = *handle.arm;
        bind::check_ndim(targets, 3, "targets");
        bind::check_ndim(q_init, 3, "q_init");
        bind::check_dim(targets, 2, 3, "targets");
        bind::check_dim(q_init, 0, targets.shape(0), "q_init");
        bind::check_dim(q_init, 1, targets.shape(1), "q_init");
        bind::check_dim(q_init, 2, arm.nq(), "q_init");
        if (targets.shape(1) < 2)
          throw py::value_error("targets: need at least 2 points per sample");
        const py::ssize_t B = targets.shape(0), T = targets.shape(1);
        auto r = std::make_unique<WritingBatch>();
        {
          py::gil_scoped_release release;
          solve_writing_batch(arm, mat(targets.data(), B * T, 3),
                              mat(q_init.data(), B * T, arm.nq()), static_cast<int>(T),
                              WritingOptions{c, o}, threads, *r);
        }
        return batch_dict(std::move(r));
      },
      py::arg("arm"), py::arg("targets"), py::arg("q_init"), py::arg("cost"), py::arg("solver"),
      py::arg("threads") = 0,
      "Batched writing iLQR (ilqr::solve_writing_batch): targets (B, T, 3), q_init (B, T, n) -> "
      "dict of results.");

  m.def(
      "generate",
      [](const ArmHandle& handle, CArray<double> targets, CArray<double> orientation,
         CArray<double> q_seed, const robot::IkOptions& ik_options, const WritingCost& c,
         const Options& o, const std::string& basis, int n_basis, int threads) {
        const robot::Arm& arm = *handle.arm;
        const int n = arm.nq();
        bind::check_ndim(targets, 3, "targets");
        bind::check_dim(targets, 2, 3, "targets");
        bind::check_ndim(orientation, 2, "orientation");
        bind::check_dim(orientation, 0, 3, "orientation");
        bind::check_dim(orientation, 1, 3, "orientation");
        bind::check_ndim(q_seed, 1, "q_seed");
        bind::check_dim(q_seed, 0, n, "q_seed");
        const py::ssize_t B = targets.shape(0), T = targets.shape(1);
        if (T < 2) throw py::value_error("targets: need at least 2 points per sample");
        BatchIk ik;
        ik.orientation = mat(orientation.data(), 3, 3);
        ik.seed = Eigen::Map<const Eigen::VectorXd>(q_seed.data(), n);
        ik.options = ik_options;
        motion::BasisKind kind;
        if (basis == "sigmoid")
          kind = motion::BasisKind::Sigmoid;
        else if (basis == "gaussian")
          kind = motion::BasisKind::Gaussian;
        else
          throw py::value_error("basis: must be 'sigmoid' or 'gaussian'");
        if (n_basis < 1) throw py::value_error("n_basis: must be >= 1");
        motion::BasisFeatures features(kind, n_basis, static_cast<int>(T));
        auto r = std::make_unique<WritingBatch>();
        {
          py::gil_scoped_release release;
          write_letters(arm, mat(targets.data(), B * T, 3), static_cast<int>(T), ik,
                        WritingOptions{c, o}, features, threads, *r);
        }
        return batch_dict(std::move(r));
      },
      py::arg("arm"), py::arg("targets"), py::arg("orientation"), py::arg("q_seed"),
      py::arg("ik_options"), py::arg("cost"), py::arg("solver"), py::arg("basis") = "sigmoid",
      py::arg("n_basis") = 20, py::arg("threads") = 0,
      "IK + writing iLQR + basis-weight fit for B letters (ilqr::write_letters): targets (B, T, 3)"
      " -> dict of results (as solve_writing, plus q_init from IK, its errors and xm"
      " (B, n (n_basis + 1))).");

  m.def(
      "writing_step",
      [](const ArmHandle& handle, CArray<double> targets, int t, CArray<double> x, CArray<double> u,
         const WritingCost& cost, bool numdiff, double h) {
        const robot::Arm& arm = *handle.arm;
        bind::check_ndim(targets, 2, "targets");
        bind::check_dim(targets, 1, 3, "targets");
        WritingProblem p(arm, cost);
        p.set_targets(mat(targets.data(), targets.shape(0), 3));
        const int n = arm.nq();
        if (x.ndim() != 1 || x.shape(0) != 2 * n)
          throw py::value_error("x: expected shape (" + std::to_string(2 * n) + ",)");
        if (u.ndim() != 1 || u.shape(0) != n)
          throw py::value_error("u: expected shape (" + std::to_string(n) + ",)");
        if (t < 0 || t >= p.horizon()) throw py::value_error("t: out of range");
        Eigen::Map<const Eigen::VectorXd> xv(x.data(), 2 * n), uv(u.data(), n);
        Eigen::VectorXd xn(2 * n);
        const double l = p.step(t, xv, uv, xn);
        StepDerivatives d;
        d.resize(2 * n, n);
        if (numdiff)
          numdiff_step(p, t, xv, uv, h, d);
        else
          p.step_derivatives(t, xv, uv, d);
        py::dict r = derivs_to_dict(d);
        r["cost"] = l;
        CArray<double> xo(2 * n);
        std::copy(xn.data(), xn.data() + 2 * n, xo.mutable_data());
        r["x_next"] = xo;
        Eigen::VectorXd gT(2 * n);
        Eigen::MatrixXd HT(2 * n, 2 * n);
        if (numdiff)
          numdiff_terminal(p, xv, h, gT, HT);
        else
          p.terminal_derivatives(xv, gT, HT);
        r["terminal_cost"] = p.terminal(xv);
        CArray<double> go(2 * n);
        std::copy(gT.data(), gT.data() + 2 * n, go.mutable_data());
        r["terminal_lx"] = go;
        return r;
      },
      py::arg("arm"), py::arg("targets"), py::arg("t"), py::arg("x"), py::arg("u"), py::arg("cost"),
      py::arg("numdiff") = false, py::arg("h") = 1e-6,
      "Cost, next state and derivatives of one writing step (analytic or finite differences).");

  m.def(
      "stop_reasons",
      [] {
        std::vector<std::string> r;
        for (int i = 0; i <= static_cast<int>(StopReason::NonFinite); ++i)
          r.push_back(to_string(static_cast<StopReason>(i)));
        return r;
      },
      "Descriptions of the solver's stop reasons, indexed by the 'reason' codes.");
}
