// assocvae._core.ilqr: the writing problem and its batched solver.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <pybind11/stl.h>

#include "common/parallel.hpp"
#include "ilqr/ilqr.hpp"
#include "ilqr/numdiff.hpp"
#include "ilqr/writing.hpp"
#include "arm_from_arrays.hpp"
#include "registry.hpp"
#include "motion/basis.hpp"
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
  return ArmHandle{bind::make_arm(names, revolute, rotations, translations, axes, lower, upper, masses,
                                  coms, inertias, base, tip, tip_rotation, tip_translation)};
}


// IK (when q_init is null) and the writing iLQR for B letters of T points,
// in parallel over samples (GIL released by the caller).
struct BatchIk {
  const Eigen::Matrix3d* R = nullptr;
  Eigen::VectorXd seed;
  robot::IkOptions opt;
};

py::dict run_batch(const robot::Arm& arm, const double* tp, py::ssize_t B, py::ssize_t T,
                   const double* qp, const BatchIk* ik, const WritingCost& c, const Options& o,
                   int threads) {
  const int n = arm.nq();
  CArray<double> q({B, T, (py::ssize_t)n}), qd({B, T, (py::ssize_t)n}),
      u({B, T - 1, (py::ssize_t)n}), path({B, T, (py::ssize_t)3}), q_ik({B, T, (py::ssize_t)n});
  CArray<int> iterations(B), reason(B), ik_worst(B);
  CArray<bool> converged(B), within(B), ok(B), ik_ok(B);
  CArray<double> fcost(B), icost(B), mean_err(B), max_err(B), tcost(B), ecost(B), lcost(B),
      ik_err(B);
  std::vector<std::string> errors(B);
  double *q_o = q.mutable_data(), *qd_o = qd.mutable_data(), *u_o = u.mutable_data(),
         *p_o = path.mutable_data(), *qik_o = q_ik.mutable_data();
  int *it_o = iterations.mutable_data(), *rs_o = reason.mutable_data(), *iw_o = ik_worst.mutable_data();
  bool *cv_o = converged.mutable_data(), *wl_o = within.mutable_data(), *ok_o = ok.mutable_data(),
       *iok_o = ik_ok.mutable_data();
  double *fc = fcost.mutable_data(), *ic = icost.mutable_data(), *me = mean_err.mutable_data(),
         *mx = max_err.mutable_data(), *tc = tcost.mutable_data(), *ec = ecost.mutable_data(),
         *lc = lcost.mutable_data(), *ie = ik_err.mutable_data();
  {
    py::gil_scoped_release release;
    ThreadPool& pool = ThreadPool::shared(threads);
    const int nt = static_cast<int>(std::min<py::ssize_t>(pool.num_threads(), std::max<py::ssize_t>(B, 1)));
    // Samples are taken from a shared counter by one worker per thread, each
    // with its own problem, solver and IK workspaces; a sample's result does
    // not depend on which worker solved it.
    std::atomic<std::ptrdiff_t> next{0};
    pool.parallel_for(nt, [&](std::ptrdiff_t, std::ptrdiff_t, int) {
      WritingProblem problem(arm, c);
      Solver solver(o);
      WritingResult r;
      std::unique_ptr<robot::IkSolver> iks;
      std::vector<robot::IkResult> ikr;
      if (ik) iks = std::make_unique<robot::IkSolver>(arm);
      for (std::ptrdiff_t s; (s = next.fetch_add(1)) < B;) {
        ok_o[s] = false;
        iok_o[s] = true;
        ie[s] = 0.0;
        iw_o[s] = -1;
        it_o[s] = 0;
        rs_o[s] = -1;
        cv_o[s] = false;
        wl_o[s] = false;
        fc[s] = ic[s] = me[s] = mx[s] = tc[s] = ec[s] = lc[s] = std::nan("");
        try {
          const double* targets = tp + s * T * 3;
          const double* qinit;
          if (ik) {
            iks->solve_path(targets, static_cast<int>(T), ik->R, ik->seed, qik_o + s * T * n, ikr, ik->opt);
            double worst = 0.0;
            for (py::ssize_t t = 0; t < T; ++t) {
              if (!ikr[t].converged) iok_o[s] = false;
              if (ikr[t].position_error > worst) {
                worst = ikr[t].position_error;
                iw_o[s] = static_cast<int>(t);
              }
            }
            ie[s] = worst * 1000.0;
            qinit = qik_o + s * T * n;
          } else {
            qinit = qp + s * T * n;
            std::copy(qinit, qinit + T * n, qik_o + s * T * n);
          }
          solve_writing(problem, solver, mat(targets, T, 3), mat(qinit, T, n), r);
          Eigen::Map<RowMatrixXd>(q_o + s * T * n, T, n) = r.q;
          Eigen::Map<RowMatrixXd>(qd_o + s * T * n, T, n) = r.qd;
          Eigen::Map<RowMatrixXd>(u_o + s * (T - 1) * n, T - 1, n) = r.u;
          Eigen::Map<RowMatrixXd>(p_o + s * T * 3, T, 3) = r.path;
          it_o[s] = r.report.iterations;
          rs_o[s] = static_cast<int>(r.report.reason);
          cv_o[s] = r.report.converged;
          wl_o[s] = r.within_limits;
          fc[s] = r.report.cost;
          ic[s] = r.initial_cost;
          me[s] = r.mean_error_mm;
          mx[s] = r.max_error_mm;
          tc[s] = r.tracking_cost;
          ec[s] = r.effort_cost;
          lc[s] = r.limit_cost;
          ok_o[s] = std::isfinite(r.report.cost) && r.report.reason != StopReason::NonFinite;
          if (!ok_o[s]) errors[s] = std::string("ilqr: ") + to_string(r.report.reason);
        } catch (const Error& ex) {
          errors[s] = ex.message();
        } catch (const std::exception& ex) {
          errors[s] = ex.what();
        }
      }
    });
  }
  py::dict out;
  out["q"] = q;
  out["qd"] = qd;
  out["u"] = u;
  out["path"] = path;
  out["q_init"] = q_ik;
  out["iterations"] = iterations;
  out["reason"] = reason;
  out["converged"] = converged;
  out["within_limits"] = within;
  out["ok"] = ok;
  out["cost"] = fcost;
  out["initial_cost"] = icost;
  out["mean_error_mm"] = mean_err;
  out["max_error_mm"] = max_err;
  out["tracking_cost"] = tcost;
  out["effort_cost"] = ecost;
  out["limit_cost"] = lcost;
  out["ik_converged"] = ik_ok;
  out["ik_max_error_mm"] = ik_err;
  out["ik_worst_point"] = ik_worst;
  out["errors"] = errors;
  return out;
}

}  // namespace

ASSOCVAE_BIND(ilqr, m) {
  m.doc() = "iLQR for the letter-writing problem (see assocvae.ilqr)";

  bind::settings_class(py::class_<Options>(m, "Options",
                      "iLQR settings (cpp/ilqr/ilqr.hpp): the engine's defaults, read/write fields, "
                      "validate() raises ValueError naming the first bad setting.")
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
          "regularisation", [](const Options& o) { return std::string(to_string(o.regularisation)); },
          [](Options& o, const std::string& s) { o.regularisation = parse_regularisation(s); },
          "'state' (V_xx + mu I), 'control' (Q_uu + mu I) or 'both'.")
  );

  bind::settings_class(py::class_<WritingCost>(m, "WritingCost",
                          "Weights of the writing cost (cpp/ilqr/writing.hpp): the engine's defaults, "
                          "read/write fields, validate() raises ValueError naming the first bad setting.")
      .def_property(
          "weights",
          [](const WritingCost& c) { return std::vector<double>{c.weights[0], c.weights[1], c.weights[2]}; },
          [](WritingCost& c, const std::vector<double>& w) {
            ASSOCVAE_CHECK(w.size() == 3, "weights: expected 3 values, got ", w.size());
            c.weights = Eigen::Vector3d(w[0], w[1], w[2]);
          },
          "Diagonal of W on (x, y, z) of the base frame.")
      .def_readwrite("effort", &WritingCost::effort)
      .def_readwrite("position_scale", &WritingCost::position_scale)
      .def_readwrite("dt", &WritingCost::dt)
      .def_readwrite("limit_weight", &WritingCost::limit_weight)
      .def_readwrite("limit_margin", &WritingCost::limit_margin)
  );

  py::class_<ArmHandle>(m, "WritingArm", "Compiled arm for the writing solvers (see assocvae.ilqr).")
      .def(py::init(&make_handle), py::arg("names"), py::arg("revolute"), py::arg("rotations"),
           py::arg("translations"), py::arg("axes"), py::arg("lower"), py::arg("upper"),
           py::arg("masses"), py::arg("coms"), py::arg("inertias"), py::arg("base_link"),
           py::arg("tip_link"), py::arg("tip_rotation"), py::arg("tip_translation"))
      .def_property_readonly("nq", [](const ArmHandle& h) { return h.arm->nq(); });

  m.def(
      "solve_writing",
      [](const ArmHandle& handle, CArray<double> targets, CArray<double> q_init, const WritingCost& c,
         const Options& o, int threads) {
        const robot::Arm& arm = *handle.arm;
        bind::check_ndim(targets, 3, "targets");
        bind::check_ndim(q_init, 3, "q_init");
        bind::check_dim(targets, 2, 3, "targets");
        bind::check_dim(q_init, 0, targets.shape(0), "q_init");
        bind::check_dim(q_init, 1, targets.shape(1), "q_init");
        bind::check_dim(q_init, 2, arm.nq(), "q_init");
        if (targets.shape(1) < 2) throw py::value_error("targets: need at least 2 points per sample");
        c.validate();
        o.validate();
        return run_batch(arm, targets.data(), targets.shape(0), targets.shape(1), q_init.data(),
                         nullptr, c, o, threads);
      },
      py::arg("arm"), py::arg("targets"), py::arg("q_init"), py::arg("cost"), py::arg("solver"),
      py::arg("threads") = 0,
      "Batched writing iLQR: targets (B, T, 3), q_init (B, T, n) -> dict of results.");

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
        ik_options.validate();
        c.validate();
        o.validate();
        BatchIk ik;
        Eigen::Matrix3d R;
        for (int r = 0; r < 3; ++r)
          for (int cc = 0; cc < 3; ++cc) R(r, cc) = orientation.at(r, cc);
        ik.R = &R;
        ik.seed = Eigen::Map<const Eigen::VectorXd>(q_seed.data(), n);
        ik.opt = ik_options;
        motion::BasisKind kind;
        if (basis == "sigmoid")
          kind = motion::BasisKind::Sigmoid;
        else if (basis == "gaussian")
          kind = motion::BasisKind::Gaussian;
        else
          throw py::value_error("basis: must be 'sigmoid' or 'gaussian'");
        if (n_basis < 1) throw py::value_error("n_basis: must be >= 1");
        motion::BasisFeatures features(kind, n_basis, static_cast<int>(T));
        py::dict out = run_batch(arm, targets.data(), B, T, nullptr, &ik, c, o, threads);
        CArray<double> q = out["q"].cast<CArray<double>>();
        CArray<double> w({B, (py::ssize_t)(n * (n_basis + 1))});
        {
          py::gil_scoped_release release;
          features.fit(q.data(), B, n, w.mutable_data(), threads);
        }
        out["xm"] = w;
        return out;
      },
      py::arg("arm"), py::arg("targets"), py::arg("orientation"), py::arg("q_seed"),
      py::arg("ik_options"), py::arg("cost"), py::arg("solver"), py::arg("basis") = "sigmoid",
      py::arg("n_basis") = 20, py::arg("threads") = 0,
      "IK + writing iLQR + basis-weight fit for B letters: targets (B, T, 3) -> dict of results"
      " (as solve_writing, plus q_init from IK, its errors and xm (B, n (n_basis + 1))).");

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

  m.def("stop_reasons", [] {
    std::vector<std::string> r;
    for (int i = 0; i <= static_cast<int>(StopReason::NonFinite); ++i)
      r.push_back(to_string(static_cast<StopReason>(i)));
    return r;
  }, "Descriptions of the solver's stop reasons, indexed by the 'reason' codes.");
}
