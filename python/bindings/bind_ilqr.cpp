// assocvae._core.ilqr: the writing problem and its batched solver.
#include <atomic>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "common/parallel.hpp"
#include "ilqr/ilqr.hpp"
#include "ilqr/numdiff.hpp"
#include "ilqr/writing.hpp"
#include "registry.hpp"
#include "robot/arm.hpp"

namespace py = pybind11;
using namespace assocvae;
using namespace assocvae::ilqr;
using assocvae::bind::CArray;

namespace {

template <class T>
T get(const py::dict& d, const char* key, T fallback) {
  return d.contains(key) ? d[key].cast<T>() : fallback;
}

WritingCost to_cost(const py::dict& d) {
  WritingCost c;
  if (d.contains("weights")) {
    auto w = d["weights"].cast<std::vector<double>>();
    if (w.size() != 3) throw py::value_error("cost.weights: expected 3 values");
    c.weights = Eigen::Vector3d(w[0], w[1], w[2]);
  }
  c.effort = get(d, "effort", c.effort);
  c.position_scale = get(d, "position_scale", c.position_scale);
  c.dt = get(d, "dt", c.dt);
  c.limit_weight = get(d, "limit_weight", c.limit_weight);
  c.limit_margin = get(d, "limit_margin", c.limit_margin);
  c.validate();
  return c;
}

Options to_options(const py::dict& d) {
  Options o;
  o.max_iterations = get(d, "max_iterations", 25);
  o.cost_tol = get(d, "cost_tol", o.cost_tol);
  o.grad_tol = get(d, "grad_tol", o.grad_tol);
  o.accept_ratio = get(d, "accept_ratio", o.accept_ratio);
  o.line_search_steps = get(d, "line_search_steps", o.line_search_steps);
  o.alpha_decay = get(d, "alpha_decay", o.alpha_decay);
  o.mu_init = get(d, "mu_init", o.mu_init);
  o.mu_min = get(d, "mu_min", o.mu_min);
  o.mu_max = get(d, "mu_max", o.mu_max);
  o.mu_factor = get(d, "mu_factor", o.mu_factor);
  const std::string reg = get<std::string>(d, "regularisation", "control");
  if (reg == "control")
    o.regularisation = Regularisation::Control;
  else if (reg == "state")
    o.regularisation = Regularisation::State;
  else
    throw py::value_error("solver.regularisation: must be 'control' or 'state'");
  o.validate();
  return o;
}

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

}  // namespace

ASSOCVAE_BIND(ilqr, m) {
  m.doc() = "iLQR for the letter-writing problem (see assocvae.ilqr)";

  m.def(
      "solve_writing",
      [](const robot::Arm& arm, CArray<double> targets, CArray<double> q_init, py::dict cost,
         py::dict solver, int threads) {
        bind::check_ndim(targets, 3, "targets");
        bind::check_ndim(q_init, 3, "q_init");
        bind::check_dim(targets, 2, 3, "targets");
        bind::check_dim(q_init, 0, targets.shape(0), "q_init");
        bind::check_dim(q_init, 1, targets.shape(1), "q_init");
        bind::check_dim(q_init, 2, arm.nq(), "q_init");
        const py::ssize_t B = targets.shape(0), T = targets.shape(1);
        const int n = arm.nq();
        if (T < 2) throw py::value_error("targets: need at least 2 points per sample");
        const WritingCost c = to_cost(cost);
        const Options o = to_options(solver);
        CArray<double> q({B, T, (py::ssize_t)n}), qd({B, T, (py::ssize_t)n}),
            u({B, T - 1, (py::ssize_t)n}), path({B, T, (py::ssize_t)3});
        CArray<int> iterations(B), reason(B);
        CArray<bool> converged(B), within(B), ok(B);
        CArray<double> fcost(B), icost(B), mean_err(B), max_err(B), tcost(B), ecost(B), lcost(B);
        std::vector<std::string> errors(B);
        const double* tp = targets.data();
        const double* qp = q_init.data();
        double *q_o = q.mutable_data(), *qd_o = qd.mutable_data(), *u_o = u.mutable_data(),
               *p_o = path.mutable_data();
        int *it_o = iterations.mutable_data(), *rs_o = reason.mutable_data();
        bool *cv_o = converged.mutable_data(), *wl_o = within.mutable_data(), *ok_o = ok.mutable_data();
        double *fc = fcost.mutable_data(), *ic = icost.mutable_data(), *me = mean_err.mutable_data(),
               *mx = max_err.mutable_data(), *tc = tcost.mutable_data(), *ec = ecost.mutable_data(),
               *lc = lcost.mutable_data();
        {
          py::gil_scoped_release release;
          ThreadPool& pool = ThreadPool::shared(threads);
          const int nt = pool.num_threads();
          std::vector<std::unique_ptr<WritingProblem>> problems(nt);
          std::vector<std::unique_ptr<Solver>> solvers(nt);
          std::vector<WritingResult> results(nt);
          pool.parallel_for(nt, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
            for (auto i = b; i < e; ++i) {
              problems[i] = std::make_unique<WritingProblem>(arm, c);
              solvers[i] = std::make_unique<Solver>(o);
            }
          });
          // Dynamic scheduling over samples: one chunk per thread, each with
          // its own problem/solver, samples taken from a shared counter (the
          // result of a sample does not depend on which thread solved it).
          std::atomic<std::ptrdiff_t> next{0};
          pool.parallel_for(nt, [&](std::ptrdiff_t, std::ptrdiff_t, int slot) {
           for (std::ptrdiff_t s; (s = next.fetch_add(1)) < B;) {
            WritingResult& r = results[slot];
            try {
              solve_writing(*problems[slot], *solvers[slot], mat(tp + s * T * 3, T, 3),
                            mat(qp + s * T * n, T, n), r);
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
              ok_o[s] = std::isfinite(r.report.cost);
              if (!ok_o[s]) errors[s] = to_string(r.report.reason);
            } catch (const std::exception& ex) {
              ok_o[s] = false;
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
        out["errors"] = errors;
        return out;
      },
      py::arg("arm"), py::arg("targets"), py::arg("q_init"), py::arg("cost"), py::arg("solver"),
      py::arg("threads") = 0,
      "Batched writing iLQR: targets (B, T, 3), q_init (B, T, n) -> dict of results.");

  m.def(
      "writing_step",
      [](const robot::Arm& arm, CArray<double> targets, int t, CArray<double> x, CArray<double> u,
         py::dict cost, bool numdiff, double h) {
        bind::check_ndim(targets, 2, "targets");
        bind::check_dim(targets, 1, 3, "targets");
        WritingProblem p(arm, to_cost(cost));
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
