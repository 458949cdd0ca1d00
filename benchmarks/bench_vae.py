"""Associative VAE training and inference speed, side by side with PyTorch.

Both sides train the same network (image 784-500-500-4 / motion 147-200-200-4
encoders, mirrored decoders, ReLU, Xavier-uniform weights, zero biases), the
same loss (w_v = 50, w_m = 1, lambda = 8, symmetric KL association, one
reparameterised draw) and the same optimiser (Adam, lr 1e-3) on the same data
at batch 64. Printed: training steps per second with 1 and 2 threads and the
ratio; the GEMM FLOPs of a step against this machine's measured
single-precision GEMM peak (numpy/OpenBLAS sgemm on large matrices, per thread
count, measured here); inference latency for one image -> motion and the
throughput for 10,000 images.

Run:  PYTHONPATH=python python benchmarks/bench_vae.py [--steps 200] [--repeats 3]
Timings are the best of --repeats runs (the machine may be shared).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import machine  # benchmarks/machine.py: processor, load, ISA path, BLAS peaks
import numpy as np
from assocvae._core import vae as core
from assocvae.vae import AssociativeVAE

IMG, MOT, Z = 784, 147, 4
IMG_H, MOT_H = (500, 500), (200, 200)
B = 64


def layer_dims():
    dims = []
    for D, H in ((IMG, IMG_H), (MOT, MOT_H)):
        enc = [D, *H, 2 * Z]
        dec = [Z, *reversed(H), D]
        dims.append([(a, b) for a, b in zip(enc[:-1], enc[1:])])
        dims.append([(a, b) for a, b in zip(dec[:-1], dec[1:])])
    return dims


def flops_per_step(b=B):
    """GEMM FLOPs of one training step: forward, weight gradients, input gradients
    (none for the first encoder layer, whose input is data)."""
    total = 0
    for k, net in enumerate(layer_dims()):
        for i, (a, c) in enumerate(net):
            total += 2 * b * a * c * (3 if not (k % 2 == 0 and i == 0) else 2)
    return total


def make_data(n, seed=0):
    rng = np.random.default_rng(seed)
    images = (rng.uniform(size=(n, IMG)) < 0.2).astype(np.float32) * rng.uniform(0.5, 1, (n, IMG)).astype(np.float32)
    motions = rng.normal(size=(n, MOT)).astype(np.float32)
    return images, motions


# ------------------------------------------------------------------ PyTorch peer
def torch_peer(images, motions, threads, steps, repeats):
    import torch
    from torch import nn

    torch.set_num_threads(threads)
    torch.manual_seed(0)

    def mlp(dims, heads=False):
        layers = []
        for i, (a, c) in enumerate(zip(dims[:-1], dims[1:])):
            lin = nn.Linear(a, c)
            fan_out = Z if heads and i == len(dims) - 2 else c
            bound = (6.0 / (a + fan_out)) ** 0.5
            nn.init.uniform_(lin.weight, -bound, bound)
            nn.init.zeros_(lin.bias)
            layers.append(lin)
            if i + 2 < len(dims):
                layers.append(nn.ReLU())
        return nn.Sequential(*layers)

    enc_v, dec_v = mlp([IMG, *IMG_H, 2 * Z], True), mlp([Z, *reversed(IMG_H), IMG])
    enc_m, dec_m = mlp([MOT, *MOT_H, 2 * Z], True), mlp([Z, *reversed(MOT_H), MOT])
    params = [p for n in (enc_v, dec_v, enc_m, dec_m) for p in n.parameters()]
    opt = torch.optim.Adam(params, lr=1e-3)
    xv_all, xm_all = torch.from_numpy(images), torch.from_numpy(motions)
    n = len(images)
    bce = nn.functional.binary_cross_entropy_with_logits

    def step(xv, xm):
        b = xv.shape[0]
        ov, om = enc_v(xv), enc_m(xm)
        mv, lvv, mm, lvm = ov[:, :Z], ov[:, Z:], om[:, :Z], om[:, Z:]
        lvv, lvm = 10.0 * torch.tanh(lvv / 10.0), 10.0 * torch.tanh(lvm / 10.0)  # logvar_limit
        zv = mv + torch.exp(0.5 * lvv) * torch.randn_like(mv)
        zm = mm + torch.exp(0.5 * lvm) * torch.randn_like(mm)
        rv = bce(dec_v(zv), xv, reduction="sum") / b
        rm = 0.5 * ((dec_m(zm) - xm) ** 2).sum() / b
        kv = 0.5 * (torch.exp(lvv) + mv**2 - 1 - lvv).sum() / b
        km = 0.5 * (torch.exp(lvm) + mm**2 - 1 - lvm).sum() / b
        ivv, ivm = torch.exp(-lvv), torch.exp(-lvm)
        d2 = (mv - mm) ** 2
        assoc = 0.5 * ((torch.exp(lvv) + d2) * ivm + (torch.exp(lvm) + d2) * ivv - 2).sum() / b
        loss = 50.0 * (rv + kv) + 1.0 * (rm + km) + 8.0 * assoc
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return loss

    def epoch(k):
        perm = torch.randperm(n)
        for s in range(k):
            idx = perm[(s * B) % n : (s * B) % n + B]
            step(xv_all[idx], xm_all[idx])

    epoch(10)  # warm-up
    best = best_cpu = 0.0
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        epoch(steps)
        best = max(best, steps / (time.perf_counter() - t0))
        best_cpu = max(best_cpu, steps / (time.process_time() - c0))
    return best, best_cpu


# ------------------------------------------------------------------ ours
def ours(images, motions, threads, steps, repeats, isa="auto"):
    m = core.Model(seed=0)
    m.isa = isa
    tr = core.Trainer(m, core.TrainOptions(batch_size=B, threads=threads))
    n = steps * B
    xv, xm = images[:n], motions[:n]
    tr.train_epoch(xv[: 10 * B], xm[: 10 * B], 0)  # warm-up
    best = best_cpu = 0.0
    for r in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        tr.train_epoch(xv, xm, r + 1)
        best = max(best, steps / (time.perf_counter() - t0))
        best_cpu = max(best_cpu, steps / (time.process_time() - c0))
    return best, best_cpu


def sgemm_peak(threads, n=3072):
    """numpy's sgemm rate on n^3 (wall, per CPU-second) with ``threads`` threads (benchmarks/machine.py)."""
    r = machine.blas_peak(threads, n=n, repeats=4)
    return r["sgemm"], r["sgemm_cpu"]


def our_gemm_rate(n=1536, isa="auto"):
    a = np.random.rand(n, n).astype(np.float32)
    b = np.random.rand(n, n).astype(np.float32)
    core.gemm(a, b, isa)
    best = 0
    for _ in range(3):
        t = time.perf_counter()
        core.gemm(a, b, isa)
        best = max(best, 2 * n**3 / (time.perf_counter() - t))
    return best


def inference(images, motions):
    m = AssociativeVAE(threads=0)
    m.fit(images[:640], motions[:640], epochs=1, progress=False)
    one = images[:1]
    for _ in range(20):
        m.image_to_motion(one)
    lat = []
    for _ in range(300):
        t = time.perf_counter()
        m.image_to_motion(one)
        lat.append(time.perf_counter() - t)
    core_m = m.core
    lat_core = []
    for _ in range(300):
        t = time.perf_counter()
        core_m.cross("image", "motion", one, 1)  # encode and decode of the latent mean, one call
        lat_core.append(time.perf_counter() - t)
    big = np.ascontiguousarray(np.resize(images, (10000, IMG)))
    m.image_to_motion(big)
    best = 0
    for _ in range(3):
        t = time.perf_counter()
        m.image_to_motion(big)
        best = max(best, 10000 / (time.perf_counter() - t))
    return float(np.median(lat)), float(np.median(lat_core)), best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=150, help="training steps per timed run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-torch", action="store_true")
    ap.add_argument("--json", default=None, help="also write the figures here")
    args = ap.parse_args(argv)

    images, motions = make_data(args.steps * B)
    flops = flops_per_step()
    res = {"flops_per_step": flops, "isa": core.best_isa(), "cpu_threads": os.cpu_count()}
    print(f"GEMM FLOPs per training step (batch {B}): {flops / 1e6:.1f} MFLOP; kernels: {core.best_isa()}")
    res["machine"] = machine.collect((1, 2))
    print(machine.header((1, 2), res["machine"]))
    print(
        f"{'threads':>7} {'ours steps/s':>13} {'torch steps/s':>14} {'ratio':>6} "
        f"{'sgemm peak GF/s':>16} {'ours GF/s':>10} {'% of peak':>9}"
    )
    for t in (1, 2):
        peak, peak_cpu = sgemm_peak(t)
        s_ours, c_ours = ours(images, motions, t, args.steps, args.repeats)
        s_torch, c_torch = (None, None) if args.no_torch else torch_peer(images, motions, t, args.steps, args.repeats)
        gf = s_ours * flops / 1e9
        ratio = "" if s_torch is None else f"{s_ours / s_torch:6.2f}"
        st = "-" if s_torch is None else f"{s_torch:14.1f}"
        print(f"{t:>7} {s_ours:13.1f} {st:>14} {ratio:>6} {peak / 1e9:16.1f} {gf:10.1f} {100 * gf * 1e9 / peak:8.1f}%")
        res[f"threads_{t}"] = dict(
            ours_steps_per_s=s_ours,
            torch_steps_per_s=s_torch,
            sgemm_peak=peak,
            ours_gflops=gf,
            fraction_of_peak=gf * 1e9 / peak,
            ours_steps_per_cpu_s=c_ours,
            torch_steps_per_cpu_s=c_torch,
        )
        if t == 1 and c_torch is not None:
            print(
                f"        per CPU-second (robust to other load): ours {c_ours:.1f}, torch {c_torch:.1f} "
                f"steps, ratio {c_ours / c_torch:.2f}; ours {c_ours * flops / 1e9:.1f} GF/s = "
                f"{100 * c_ours * flops / peak_cpu:.1f}% of the sgemm peak per CPU-second "
                f"({peak_cpu / 1e9:.1f} GF/s)"
            )
        res[f"threads_{t}"]["sgemm_peak_per_cpu_s"] = peak_cpu
    print(machine.load_line())
    res["our_gemm_1536_gflops_1thread"] = our_gemm_rate() / 1e9
    print(f"engine GEMM alone, 1536^3, 1 thread: {res['our_gemm_1536_gflops_1thread']:.1f} GF/s")
    lat, lat_core, thr = inference(images, motions)
    res.update(latency_one_image_s=lat, latency_one_image_core_s=lat_core, throughput_10000_per_s=thr)
    print(f"image -> motion, one image: {lat * 1e6:.0f} us (API, median), {lat_core * 1e6:.0f} us (engine calls)")
    print(f"image -> motion, batch of 10,000: {thr:,.0f} images/s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
