// Batches of writing solves (IK -> iLQR -> basis weights) on the engine's
// shared thread pool.
//
// Letters are taken from a shared counter by one worker per thread, each
// worker with its own problem, solver and IK workspaces; a letter's result
// depends only on its inputs, never on which worker solved it or on the
// number of threads (the determinism contract of common/parallel.hpp).
// Per-letter failures (an engine error, a non-finite rollout) are recorded
// in `ok` / `errors` and do not stop the batch.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "common/eigen.hpp"
#include "ilqr/ilqr.hpp"
#include "ilqr/writing.hpp"
#include "motion/basis.hpp"
#include "robot/arm.hpp"
#include "robot/ik.hpp"

namespace assocvae::ilqr {

/// IK along the targets as the initial joint paths: every letter starts
/// from `seed` and holds the tip at `orientation`.
struct BatchIk {
  Eigen::Matrix3d orientation = Eigen::Matrix3d::Identity();
  Eigen::VectorXd seed;
  robot::IkOptions options;
};

/// Results for B letters of T points on an n-joint arm. Matrices stack the
/// letters: letter s holds rows [s T, (s + 1) T) of q (and (T - 1) rows of u).
/// Errors are in millimetres. A failed letter keeps NaN costs and errors,
/// reason -1, ok false and its message in `errors`.
struct WritingBatch {
  int letters = 0, points = 0, joints = 0;
  RowMatrixXd q, qd;   ///< (B T, n)
  RowMatrixXd u;       ///< (B (T - 1), n)
  RowMatrixXd path;    ///< (B T, 3): FK(q_t)
  RowMatrixXd q_init;  ///< (B T, n): the initial joint paths (IK or given)
  Eigen::VectorXi iterations, reason;
  Eigen::Array<bool, Eigen::Dynamic, 1> converged, within_limits, ok;
  Eigen::VectorXd cost, initial_cost, tracking_cost, effort_cost, limit_cost;
  Eigen::VectorXd mean_error_mm, max_error_mm;
  Eigen::Array<bool, Eigen::Dynamic, 1>
      ik_converged;                 ///< every IK point converged (true without IK)
  Eigen::VectorXd ik_max_error_mm;  ///< worst IK position error (0 without IK)
  Eigen::VectorXi ik_worst_point;   ///< its point (-1 without IK)
  RowMatrixXd xm;  ///< (B, n (n_basis + 1)): basis weights of q (write_letters only)
  std::vector<std::string> errors;
};

/// Optimise B letters from given joint paths: targets (B T, 3) metres in the
/// base frame, q_init (B T, n). Settings are validated before any work.
void solve_writing_batch(const robot::Arm& arm, CRef<RowMatrixXd> targets, CRef<RowMatrixXd> q_init,
                         int points, const WritingOptions& options, int threads, WritingBatch& out);

/// IK along the targets (B T, 3), then the writing iLQR from the IK paths,
/// then the basis weights of the optimised joint paths (features.fit).
void write_letters(const robot::Arm& arm, CRef<RowMatrixXd> targets, int points, const BatchIk& ik,
                   const WritingOptions& options, const motion::BasisFeatures& features,
                   int threads, WritingBatch& out);

}  // namespace assocvae::ilqr
