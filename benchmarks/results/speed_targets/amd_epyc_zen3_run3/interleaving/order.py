"""Does bench_cem's alternating-block ratio depend on which side runs right after the settle sleep?
The same _paired call with ours first (as bench_cem: ours right after each sleep) and with the
peer first, 12 blocks of 10 calls each, on 1 and 2 threads, twice.
  PYTHONPATH=python .venv-peers/bin/python <this file>        # order.txt
"""

import sys

import numpy as np

sys.path.insert(0, "benchmarks")
import machine
import torch
from assocvae import cem
from assocvae.vae import AssociativeVAE
from bench_cem import TorchCompletion, _paired, _test_images

print(machine.header((1, 2)))
model = AssociativeVAE(seed=0, threads=1)
occ, masks, _ = cem.occlude(_test_images(4, seed=1), rng=0)
one, mone = occ[0], masks[0]
peer = TorchCompletion(model, torch)
for _ in range(2):
    for nt in (1, 2):

        def peer_call(nt=nt):
            torch.set_num_threads(nt)
            return peer.complete(one, mone)

        def ours(nt=nt):
            return cem.complete(model, one, mone, threads=nt)

        a, b = _paired(ours, peer_call, 120, 10, 0.3)
        b2, a2 = _paired(peer_call, ours, 120, 10, 0.3)
        print(
            f"{nt} thread(s): ours first: ours {np.median(a) * 1e3:.2f} ms, PyTorch {np.median(b) * 1e3:.2f} ms, "
            f"ratio {np.median(b / a):.3f} | PyTorch first: ours {np.median(a2) * 1e3:.2f} ms, "
            f"PyTorch {np.median(b2) * 1e3:.2f} ms, ratio {np.median(b2 / a2):.3f}",
            flush=True,
        )
print(machine.load_line())
