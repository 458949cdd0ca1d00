"""The whole diag fit of bench_gmm.py's case (N 70,000, D 931, K 350, 3 EM iterations after the
fit's own k-means), for a sampling profile; prints the machine header first.
  PYTHONPATH=python perf record -e cpu-clock -F 300 -o /tmp/perf_gmm.data .venv/bin/python <this file>
  perf report -i /tmp/perf_gmm.data --no-children --sort symbol     # its first lines: profile_fit.txt
"""

import sys
import time

sys.path.insert(0, "benchmarks")
import bench_gmm
import machine
from assocvae.gmm import GaussianMixture

print(machine.header((1, 2)))
X, K = bench_gmm.make_case("diag", False, 0)
t = time.perf_counter()
GaussianMixture(K, covariance_type="diag", tol=1e-3, reg_covar=1e-6, max_iter=3, random_state=0).fit(X)
print(f"fit {time.perf_counter() - t:.1f} s, X {X.shape}, K {K}")
print(machine.load_line())
