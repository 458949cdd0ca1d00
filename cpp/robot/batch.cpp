#include "robot/batch.hpp"

#include "common/error.hpp"

namespace assocvae::robot {

void ik_paths(const Arm& arm, const double* targets, std::ptrdiff_t N, int T,
              const Eigen::Matrix3d* orientation, const double* seeds, bool one_seed,
              const IkOptions& options, int threads, double* q, bool* converged, int* iterations,
              double* position_error, double* orientation_error) {
  options.validate();
  ASSOCVAE_CHECK(T >= 1, "targets: need at least one point per path, got ", T);
  ASSOCVAE_CHECK(N >= 0, "targets: negative number of paths");
  const int n = arm.nq();
  ThreadPool::shared(threads).parallel_for(N, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    IkSolver solver(arm);
    std::vector<IkResult> res;
    for (std::ptrdiff_t i = b; i < e; ++i) {
      solver.solve_path(targets + i * T * 3, T, orientation,
                        Eigen::Map<const Eigen::VectorXd>(seeds + (one_seed ? 0 : i * n), n),
                        q + i * T * n, res, options);
      for (int t = 0; t < T; ++t) {
        converged[i * T + t] = res[t].converged;
        iterations[i * T + t] = res[t].iterations;
        position_error[i * T + t] = res[t].position_error;
        orientation_error[i * T + t] = res[t].orientation_error;
      }
    }
  });
}

}  // namespace assocvae::robot
