"""bench_cem's alternating blocks measured two ways, after the machine header:

1. Does the ratio depend on which side runs right after the settle sleep? bench_cem._paired with a
   fixed order (alternate=False), ours first and then the peer first, 12 pairs of blocks of 10
   calls, on 1 and 2 threads, twice; then with the alternating order that bench_cem uses.
2. How much CPU PyTorch's worker threads use while our 2-thread completions run right after a
   PyTorch block and a settle sleep (the per-thread counters in /proc/self/task), and our block
   times after the same sleep with no PyTorch call.

  PYTHONPATH=python .venv-peers/bin/python <this file>        # interleaving.txt
(order_1557.txt and peer_threads_1557.txt: the same two measurements by the first two scripts of
ec1fce8, before they were merged here.)
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, "benchmarks")
import machine
import torch
from assocvae import cem
from assocvae.vae import AssociativeVAE
from bench_cem import TorchCompletion, _paired, occluded_case

print(machine.header((1, 2)))
model = AssociativeVAE(seed=0, threads=1)
occ, masks = occluded_case()
one, mone = occ[0], masks[0]


def ours(nt=2):
    return cem.complete(model, one, mone, threads=nt)


for _ in range(5):
    ours()
before = set(os.listdir("/proc/self/task"))
peer = TorchCompletion(model, torch)


def peer_call(nt=2):
    torch.set_num_threads(nt)
    return peer.complete(one, mone)


peer_call()
torch_threads = set(os.listdir("/proc/self/task")) - before

print("1. the order after the settle sleep (median ms of the blocks; ratio: median of PyTorch / ours per pair)")
for _ in range(2):
    for nt in (1, 2):
        rows = []
        for label, (first, second), swap in (
            ("ours first", (lambda nt=nt: ours(nt), lambda nt=nt: peer_call(nt)), False),
            ("PyTorch first", (lambda nt=nt: peer_call(nt), lambda nt=nt: ours(nt)), True),
        ):
            x, y = _paired(first, second, 120, 10, 0.3, alternate=False)
            a, b = (y, x) if swap else (x, y)
            rows.append(
                f"{label}: ours {np.median(a) * 1e3:.2f}, PyTorch {np.median(b) * 1e3:.2f}, {np.median(b / a):.3f}x"
            )
        a, b = _paired(lambda nt=nt: ours(nt), lambda nt=nt: peer_call(nt), 120, 10, 0.3)
        rows.append(
            f"alternating: ours {np.median(a) * 1e3:.2f}, PyTorch {np.median(b) * 1e3:.2f}, {np.median(b / a):.3f}x"
        )
        print(f"  {nt} thread(s): " + " | ".join(rows), flush=True)

tick = os.sysconf("SC_CLK_TCK")


def cpu_seconds(tids):
    total = 0
    for t in tids:
        try:
            fields = open(f"/proc/self/task/{t}/stat").read().rsplit(")", 1)[1].split()
        except FileNotFoundError:
            continue
        total += int(fields[11]) + int(fields[12])  # utime, stime
    return total / tick


def block(fn, n=10):
    fn()
    ts = []
    c0, t0 = cpu_seconds(torch_threads), time.perf_counter()
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)) * 1e3, (cpu_seconds(torch_threads) - c0) / (time.perf_counter() - t0)


print(
    f"2. PyTorch's threads while ours run (threads before torch: {len(before)}; started by torch: {len(torch_threads)})"
)
for settle in (0.3, 1.0):
    for nt in (2, 1):
        res = []
        for _ in range(6):
            block(lambda nt=nt: peer_call(nt))
            time.sleep(settle)
            res.append(block(ours))
        print(
            f"  after a {nt}-thread PyTorch block and {settle} s: ours {[round(a, 2) for a, _ in res]} ms; "
            f"torch threads' CPU share meanwhile {[round(b, 2) for _, b in res]}"
        )
res = []
for _ in range(6):
    time.sleep(0.3)
    res.append(block(ours))
print(f"  no PyTorch, 0.3 s sleep: ours {[round(a, 2) for a, _ in res]} ms")
print(machine.load_line())
