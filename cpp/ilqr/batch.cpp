#include "ilqr/batch.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <memory>

#include "common/error.hpp"
#include "common/parallel.hpp"

namespace assocvae::ilqr {

namespace {

void size_batch(WritingBatch& o, int B, int T, int n) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  o.letters = B;
  o.points = T;
  o.joints = n;
  o.q.setConstant(Eigen::Index(B) * T, n, nan);
  o.qd.setConstant(Eigen::Index(B) * T, n, nan);
  o.u.setConstant(Eigen::Index(B) * (T - 1), n, nan);
  o.path.setConstant(Eigen::Index(B) * T, 3, nan);
  o.q_init.setConstant(Eigen::Index(B) * T, n, nan);
  o.iterations.setZero(B);
  o.reason.setConstant(B, -1);
  o.converged.setConstant(B, false);
  o.within_limits.setConstant(B, false);
  o.ok.setConstant(B, false);
  for (Eigen::VectorXd* v : {&o.cost, &o.initial_cost, &o.tracking_cost, &o.effort_cost,
                             &o.limit_cost, &o.mean_error_mm, &o.max_error_mm})
    v->setConstant(B, nan);
  o.ik_converged.setConstant(B, true);
  o.ik_max_error_mm.setZero(B);
  o.ik_worst_point.setConstant(B, -1);
  o.xm.resize(0, 0);
  o.errors.assign(B, std::string());
}

void check_batch(const robot::Arm& arm, CRef<RowMatrixXd> targets, int T,
                 const WritingOptions& options) {
  ASSOCVAE_CHECK(T >= 2, "targets: need at least 2 points per letter, got ", T);
  ASSOCVAE_CHECK(targets.cols() == 3, "targets: expected 3 columns, got ", targets.cols());
  ASSOCVAE_CHECK(targets.rows() % T == 0, "targets: ", targets.rows(), " rows are not letters of ",
                 T, " points");
  (void)arm;
  options.cost.validate();
  options.solver.validate();
}

// The work queue: IK (when ik is given) and the writing iLQR, letter by letter.
void run(const robot::Arm& arm, CRef<RowMatrixXd> targets, const RowMatrixXd* q_given, int T,
         const BatchIk* ik, const WritingOptions& options, int threads, WritingBatch& o) {
  const int n = arm.nq();
  const int B = static_cast<int>(targets.rows() / T);
  size_batch(o, B, T, n);
  if (B == 0) return;
  ThreadPool& pool = ThreadPool::shared(threads);
  const int workers = std::min(pool.num_threads(), B);
  std::atomic<int> next{0};
  pool.parallel_for(workers, [&](std::ptrdiff_t, std::ptrdiff_t, int) {
    WritingProblem problem(arm, options.cost);
    Solver solver(options.solver);
    WritingResult r;
    std::unique_ptr<robot::IkSolver> iks;
    std::vector<robot::IkResult> ikr;
    if (ik) iks = std::make_unique<robot::IkSolver>(arm);
    for (int s; (s = next.fetch_add(1)) < B;) {
      const Eigen::Index row = Eigen::Index(s) * T;
      try {
        if (ik) {
          // solve_path writes the T x n path row-major into q_init's rows of this letter
          iks->solve_path(targets.data() + row * 3, T, &ik->orientation, ik->seed,
                          o.q_init.data() + row * n, ikr, ik->options);
          double worst = 0.0;
          for (int t = 0; t < T; ++t) {
            if (!ikr[t].converged) o.ik_converged[s] = false;
            if (ikr[t].position_error > worst) {
              worst = ikr[t].position_error;
              o.ik_worst_point[s] = t;
            }
          }
          o.ik_max_error_mm[s] = worst * 1000.0;
        } else {
          o.q_init.middleRows(row, T) = q_given->middleRows(row, T);
        }
        solve_writing(problem, solver, targets.middleRows(row, T), o.q_init.middleRows(row, T), r);
        o.q.middleRows(row, T) = r.q;
        o.qd.middleRows(row, T) = r.qd;
        o.u.middleRows(Eigen::Index(s) * (T - 1), T - 1) = r.u;
        o.path.middleRows(row, T) = r.path;
        o.iterations[s] = r.report.iterations;
        o.reason[s] = static_cast<int>(r.report.reason);
        o.converged[s] = r.report.converged;
        o.within_limits[s] = r.within_limits;
        o.cost[s] = r.report.cost;
        o.initial_cost[s] = r.initial_cost;
        o.mean_error_mm[s] = r.mean_error_mm;
        o.max_error_mm[s] = r.max_error_mm;
        o.tracking_cost[s] = r.tracking_cost;
        o.effort_cost[s] = r.effort_cost;
        o.limit_cost[s] = r.limit_cost;
        o.ok[s] = std::isfinite(r.report.cost) && r.report.reason != StopReason::NonFinite;
        if (!o.ok[s]) o.errors[s] = std::string("ilqr: ") + to_string(r.report.reason);
      } catch (const Error& ex) {
        o.errors[s] = ex.message();
      } catch (const std::exception& ex) {
        o.errors[s] = ex.what();
      }
    }
  });
}

}  // namespace

void solve_writing_batch(const robot::Arm& arm, CRef<RowMatrixXd> targets, CRef<RowMatrixXd> q_init,
                         int points, const WritingOptions& options, int threads,
                         WritingBatch& out) {
  check_batch(arm, targets, points, options);
  ASSOCVAE_CHECK(q_init.rows() == targets.rows() && q_init.cols() == arm.nq(), "q_init: expected (",
                 targets.rows(), ", ", arm.nq(), "), got (", q_init.rows(), ", ", q_init.cols(),
                 ")");
  const RowMatrixXd given = q_init;
  run(arm, targets, &given, points, nullptr, options, threads, out);
}

void write_letters(const robot::Arm& arm, CRef<RowMatrixXd> targets, int points, const BatchIk& ik,
                   const WritingOptions& options, const motion::BasisFeatures& features,
                   int threads, WritingBatch& out) {
  check_batch(arm, targets, points, options);
  ik.options.validate();
  ASSOCVAE_CHECK(ik.seed.size() == arm.nq(), "q_seed: expected ", arm.nq(), " values, got ",
                 ik.seed.size());
  ASSOCVAE_CHECK(features.n_steps() == points, "features: built for ", features.n_steps(),
                 " points, the letters have ", points);
  run(arm, targets, nullptr, points, &ik, options, threads, out);
  const int n = arm.nq();
  out.xm.resize(out.letters, Eigen::Index(n) * (features.n_basis() + 1));
  features.fit(out.q.data(), out.letters, n, out.xm.data(), threads);
}

}  // namespace assocvae::ilqr
