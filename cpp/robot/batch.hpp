// Batches over many arm configurations or paths on the engine's shared
// thread pool (the drivers behind assocvae.robot's batched calls).
//
// The batch is split into contiguous blocks, one per thread, each with its
// own ArmData / IK workspace; every item is computed independently, so the
// numbers do not depend on the thread count (common/parallel.hpp).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "common/parallel.hpp"
#include "robot/arm.hpp"
#include "robot/ik.hpp"

namespace assocvae::robot {

/// Run fn(data, i) for i in [0, n): with `cache` on the calling thread when
/// n == 1 (no allocation), otherwise over ThreadPool::shared(threads) with
/// one ArmData per block.
template <class F>
void for_each_configuration(const Arm& arm, std::ptrdiff_t n, int threads, F&& fn,
                            ArmData* cache = nullptr) {
  if (n == 1 && cache) {
    fn(*cache, 0);
    return;
  }
  ThreadPool::shared(threads).parallel_for(n, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    ArmData d = arm.create_data();
    for (std::ptrdiff_t i = b; i < e; ++i) fn(d, i);
  });
}

/// Path IK for N paths of T points: targets (N T x 3, row-major), each path
/// seeded from row i of `seeds` (N x n; or row 0 for every path when
/// one_seed) and holding the tip at *orientation (position only when null).
/// Writes q (N T x n), and per point converged, iterations, position error
/// (m) and orientation error (rad), all row-major. Options are validated
/// before any work.
void ik_paths(const Arm& arm, const double* targets, std::ptrdiff_t N, int T,
              const Eigen::Matrix3d* orientation, const double* seeds, bool one_seed,
              const IkOptions& options, int threads, double* q, bool* converged, int* iterations,
              double* position_error, double* orientation_error);

}  // namespace assocvae::robot
