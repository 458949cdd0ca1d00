"""Five EM iterations of the diagonal GMM (N 20,000, D 931, K 350, the same start) for a profile.

Run from the repository root (old: a checkout of c11a619; new: the commit after it):
  PYTHONPATH=<checkout>/python perf record -e cpu-clock -F 1000 -o perf.data \
      .venv/bin/python benchmarks/results/speed_targets/amd_epyc_zen3/masked_part_before_after/profile_gmm_em.py
  perf report -i perf.data --no-children --sort symbol | grep -E "abt_avx2|estep_row"   # profile_gmm_em_*.txt
"""

import sys
import time

sys.path.insert(0, "benchmarks")
import bench_gmm  # noqa: E402
from assocvae.gmm import GaussianMixture  # noqa: E402

X, K = bench_gmm.make_case("diag", False, 0)
X = X[:20000]
w, mu, cov = bench_gmm.initial_params(X, K, "diag", 1e-6, 0)
t = time.perf_counter()
GaussianMixture(
    K, covariance_type="diag", max_iter=5, tol=0.0, reg_covar=1e-6, weights_init=w, means_init=mu, covariances_init=cov
).fit(X)
print("EM", time.perf_counter() - t, "s")
