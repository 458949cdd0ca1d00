"""CPU time that PyTorch's worker threads use while our 2-thread completions run right after a
PyTorch block and a settle sleep (as in bench_cem's alternating blocks), read from the per-thread
counters in /proc/self/task; and our block times after the same sleep with no PyTorch call.
  PYTHONPATH=python .venv-peers/bin/python <this file>        # peer_threads.txt
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, "benchmarks")
import machine
from assocvae import cem
from assocvae.vae import AssociativeVAE
from bench_cem import TorchCompletion, _test_images

print(machine.header((1, 2)))
model = AssociativeVAE(seed=0, threads=1)
occ, masks, _ = cem.occlude(_test_images(4, seed=1), rng=0)
one, mone = occ[0], masks[0]
tick = os.sysconf("SC_CLK_TCK")


def ours():
    return cem.complete(model, one, mone, threads=2)


def cpu_seconds(tids):
    total = 0
    for t in tids:
        try:
            fields = open(f"/proc/self/task/{t}/stat").read().rsplit(")", 1)[1].split()
        except FileNotFoundError:
            continue
        total += int(fields[11]) + int(fields[12])  # utime, stime
    return total / tick


for _ in range(5):
    ours()
before = set(os.listdir("/proc/self/task"))
import torch  # noqa: E402

peer = TorchCompletion(model, torch)
torch.set_num_threads(2)
peer.complete(one, mone)
torch_threads = set(os.listdir("/proc/self/task")) - before
print(f"threads before torch: {len(before)}; started by torch: {len(torch_threads)}")


def block(fn, n=10):
    fn()
    ts = []
    c0, t0 = cpu_seconds(torch_threads), time.perf_counter()
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)) * 1e3, (cpu_seconds(torch_threads) - c0) / (time.perf_counter() - t0)


for settle in (0.3, 1.0):
    for nt in (2, 1):
        res = []
        for _ in range(6):
            torch.set_num_threads(nt)
            block(lambda: peer.complete(one, mone))
            time.sleep(settle)
            res.append(block(ours))
        print(
            f"after a {nt}-thread PyTorch block and {settle} s: ours {[round(a, 2) for a, _ in res]} ms; "
            f"torch threads' CPU share meanwhile {[round(b, 2) for _, b in res]}"
        )
res = []
for _ in range(6):
    time.sleep(0.3)
    res.append(block(ours))
print(f"no PyTorch, 0.3 s sleep: ours {[round(a, 2) for a, _ in res]} ms")
print(machine.load_line())
