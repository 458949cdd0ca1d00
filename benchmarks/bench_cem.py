"""Latency and throughput of the CEM completion of occluded images (eq. 8).

Measures, for the paper's architecture (784-500-500-4 image VAE) and budget
(20 iterations x 20 samples):

* the latency of one completion through the public API (``assocvae.cem.complete``)
  and through the bare engine call, on 1 thread and on all threads;
* the throughput of the batched form (``complete_batch``) over many images;
* for scale, 20 calls of the model's full decoder (20 rows, all 784 pixels) through the
  Python binding;
* the same completion written in PyTorch (CPU) with the same weights and the same
  algorithm, the implementation a user would otherwise write, side by side, with
  the ratio. (Skipped when torch is not installed.)

Timings do not depend on what the weights are, so by default the model is freshly
initialised; ``--model PATH`` loads a trained one. Usage::

    PYTHONPATH=python python benchmarks/bench_cem.py [--repeats 30] [--batch 64]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import machine  # benchmarks/machine.py: processor, load, ISA path, BLAS peaks
import numpy as np
from assocvae import _core, cem
from assocvae.vae import AssociativeVAE

_CPU: dict[int, np.ndarray] = {}


def _times(fn, repeats: int, warmup: int = 3) -> np.ndarray:
    """Wall-clock seconds per call; the process CPU seconds per call are kept in _CPU (on a
    shared machine the CPU time is the steadier figure for single-thread runs)."""
    for _ in range(warmup):
        fn()
    out, cpu = [], []
    for _ in range(repeats):
        c = time.process_time()
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    arr = np.array(out)
    _CPU[id(arr)] = np.array(cpu)
    return arr


def _paired(
    ours_fn, peer_fn, repeats: int, block: int = 1, settle: float = 0.0, alternate: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Wall-clock seconds of ours_fn and peer_fn called in alternating blocks of `block` calls
    (the first call of each block untimed), so that the machine's drifting speed (other jobs,
    a host that throttles) slows both alike: the median of the per-block ratios is a steadier
    figure than the ratio of two medians taken minutes apart. `settle` seconds of sleep after
    each pair of blocks let the peer's OpenMP threads, which spin for a while after a call, go to
    sleep before the next block (with several threads they would take our second core). The
    side that runs first after the sleep alternates from pair to pair: on a host that at times
    runs slower for a while after an idle pause, a fixed order would charge that to one side
    (measured on the AMD EPYC, benchmarks/results/speed_targets/amd_epyc_zen3_run3/interleaving/:
    in two runs of four comparisons each, the ratio was lower with ours first in all eight, by
    0.3-22 %). With alternate=False ours_fn always runs first (for measuring that)."""
    a, b = [], []
    for r in range(max(1, repeats // block)):
        order = ((ours_fn, a), (peer_fn, b)) if r % 2 == 0 or not alternate else ((peer_fn, b), (ours_fn, a))
        for fn, out in order:
            fn()
            ts = []
            for _ in range(block):
                t = time.perf_counter()
                fn()
                ts.append(time.perf_counter() - t)
            out.append(np.median(ts))
        time.sleep(settle)
    return np.array(a), np.array(b)


def _fmt(ts: np.ndarray) -> str:
    cpu = _CPU.get(id(ts))
    extra = f"  | CPU median {np.median(cpu) * 1e3:7.2f} ms" if cpu is not None else ""
    return f"wall min {ts.min() * 1e3:7.2f} ms  median {np.median(ts) * 1e3:7.2f} ms{extra}"


def _test_images(n: int, seed: int) -> np.ndarray:
    """Letter-like thumbnails: thick random polylines (the timing does not depend on content)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:28, 0:28].astype(np.float64)
    out = np.zeros((n, 28, 28), np.float32)
    for i in range(n):
        pts = rng.uniform(4, 24, (5, 2))
        img = np.zeros((28, 28))
        for a, b in zip(pts[:-1], pts[1:]):
            t = np.clip(
                ((xx - a[0]) * (b[0] - a[0]) + (yy - a[1]) * (b[1] - a[1])) / max(1e-9, ((b - a) ** 2).sum()), 0, 1
            )
            d = np.hypot(xx - a[0] - t * (b[0] - a[0]), yy - a[1] - t * (b[1] - a[1]))
            img = np.maximum(img, np.clip(2.0 - d, 0, 1))
        out[i] = img
    return out.reshape(n, 784)


def occluded_case(n: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The benchmark's n occluded test images and their masks (image 0 is the one-completion case)."""
    occ, masks, _ = cem.occlude(_test_images(n, seed=1), rng=0)
    return occ, masks


class TorchCompletion:
    """eq. (8) by the cross-entropy method in PyTorch: the same decoder weights, the same
    elite refit (top-k mean and diagonal variance, floor), the same cost and budget, and the
    same outputs (best latent, recovered image, decoded proposal mean of every iteration)."""

    def __init__(self, model: AssociativeVAE, torch):
        self.torch = torch
        p = model.core.get_params()
        self.layers = []
        k = 0
        while f"image_decoder.{k}.weight" in p:
            self.layers.append(
                (torch.from_numpy(p[f"image_decoder.{k}.weight"]), torch.from_numpy(p[f"image_decoder.{k}.bias"]))
            )
            k += 1
        self.enc = []
        k = 0
        while f"image_encoder.{k}.weight" in p:
            self.enc.append(
                (torch.from_numpy(p[f"image_encoder.{k}.weight"]), torch.from_numpy(p[f"image_encoder.{k}.bias"]))
            )
            k += 1
        self.d = model.latent_dim

    def _mlp(self, layers, h):
        for i, (w, b) in enumerate(layers):
            h = torch_addmm(self.torch, b, h, w)
            if i + 1 < len(layers):
                h = self.torch.relu(h)
        return h

    def decode(self, z):
        return self.torch.sigmoid(self._mlp(self.layers, z))

    def complete(
        self, image, mask, iterations=20, samples=20, elite=5, eta=cem.DEFAULT_ETA, initial_std=1.0, floor=1e-6, seed=0
    ):
        torch = self.torch
        with torch.no_grad():
            x = torch.from_numpy(image * mask)
            vis = torch.from_numpy(mask) > 0
            mean = self._mlp(self.enc, x[None])[0, : self.d]
            var = torch.full((self.d,), initial_std**2)
            gen = torch.Generator().manual_seed(seed)
            xo = x[vis]

            def cost(z):
                y = self.decode(z)[:, vis]
                return 0.5 * (z * z).sum(1) + eta * torch.linalg.vector_norm(y - xo, dim=1)

            best = mean.clone()
            best_c = float(cost(mean[None])[0])
            means = torch.empty((iterations, self.d))
            for t in range(iterations):
                z = mean + var.sqrt() * torch.randn((samples, self.d), generator=gen)
                c = cost(z)
                i = int(torch.argmin(c))
                if float(c[i]) < best_c:
                    best_c, best = float(c[i]), z[i].clone()
                e = z[torch.topk(c, elite, largest=False).indices]
                mean = e.mean(0)
                var = torch.clamp(((e - mean) ** 2).mean(0), min=floor)
                means[t] = mean
            snapshots = self.decode(means)  # the image at every iteration, as ours returns
            img = self.decode(best[None])[0]
            return best.numpy(), torch.where(vis, x, img).numpy(), best_c, snapshots.numpy()


def torch_addmm(torch, b, h, w):
    return torch.addmm(b, h, w)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", help="a saved AssociativeVAE (default: freshly initialised, paper architecture)")
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--batch", type=int, default=64, help="images for the throughput of complete_batch")
    ap.add_argument("--threads", type=int, default=0, help="threads for the multi-thread figures (0 = all)")
    ap.add_argument("--json", default=None, help="also write the figures here (seconds)")
    args = ap.parse_args(argv)

    model = AssociativeVAE.load(args.model) if args.model else AssociativeVAE(seed=0, threads=1)
    threads = args.threads or _core.hardware_threads()
    info = machine.collect((1, threads))
    print(machine.header((1, threads), info))
    res: dict = {"machine": info, "threads": threads, "median_s": {}, "alternating": {}}
    print(f"model: {model.core.param_shapes()['image_decoder.1.weight']} hidden")
    occ, masks = occluded_case(max(args.batch, 1))
    one, mone = occ[0], masks[0]
    opts = _core.cem.CompletionOptions()  # the engine's defaults: 20 x 20, elite 5, eta 30, seed 0

    rows = []
    ts = _times(lambda: _core.cem.complete_vae(model.core, None, one[None], mone[None], opts, 1), args.repeats)
    rows.append(("engine call, 1 thread", ts))
    ts = _times(lambda: cem.complete(model, one, mone, threads=1), args.repeats)
    rows.append(("cem.complete, 1 thread", ts))
    ts_all = _times(lambda: cem.complete(model, one, mone, threads=threads), args.repeats)
    rows.append((f"cem.complete, {threads} threads", ts_all))
    z = np.random.default_rng(0).standard_normal((20, model.latent_dim)).astype(np.float32)
    ts = _times(lambda: [model.core.decode("image", z, 1) for _ in range(20)], args.repeats)
    rows.append(("for scale: 20 x Model.decode(20 rows), 1 thread", ts))

    peer = None
    try:
        import torch  # noqa: PLC0415

        peer = TorchCompletion(model, torch)
    except ImportError:
        print("torch not installed: PyTorch peer skipped")
    if peer is not None:
        torch.set_num_threads(1)
        ours = cem.complete(model, one, mone, threads=1)
        zb, _, cb, _ = peer.complete(one, mone)
        # Same objective: our cost function at the peer's optimum vs the peer's value.
        ours_at_peer = cem.complete(model, one, mone, iterations=1, samples=2, start=zb, motion=False).start_cost
        print(
            f"peer check: peer cost {cb:.4f}, our cost at the peer's latent {ours_at_peer:.4f}, "
            f"our best cost {ours.cost:.4f}"
        )
        tp1 = _times(lambda: peer.complete(one, mone), args.repeats)
        rows.append(("PyTorch peer, 1 thread", tp1))
        torch.set_num_threads(threads)
        tpn = _times(lambda: peer.complete(one, mone), args.repeats)
        rows.append((f"PyTorch peer, {threads} threads", tpn))

    print("\nOne completion, 20 iterations x 20 samples (target <= 5 ms):")
    for name, ts in rows:
        print(f"  {name:48s} {_fmt(ts)}")
        res["median_s"][name] = float(np.median(ts))
    if peer is not None:
        ours1 = dict(rows)["cem.complete, 1 thread"]
        print(f"  ratio PyTorch / ours, 1 thread (median): {np.median(tp1) / np.median(ours1):.2f}x")
        print(f"  ratio PyTorch / ours, {threads} threads (median): {np.median(tpn) / np.median(ts_all):.2f}x")
        print("Alternating blocks (median of per-block ratios; 0.3 s sleep after each pair; first side alternates):")
        for nt in sorted({1, threads}):

            def peer_call(nt=nt):
                torch.set_num_threads(nt)
                return peer.complete(one, mone)

            a, b = _paired(
                lambda nt=nt: cem.complete(model, one, mone, threads=nt), peer_call, args.repeats * 4, 10, 0.3
            )
            res["alternating"][str(nt)] = {
                "ours_s": float(np.median(a)),
                "torch_s": float(np.median(b)),
                "ratio": float(np.median(b / a)),
                "ratio_min": float(np.min(b / a)),
                "ratio_max": float(np.max(b / a)),
            }
            print(
                f"  {nt} thread(s), {len(a)} blocks of 10: ours {np.median(a) * 1e3:7.2f} ms, "
                f"PyTorch {np.median(b) * 1e3:7.2f} ms, ratio {np.median(b / a):.2f}x "
                f"(blocks {np.min(b / a):.2f}-{np.max(b / a):.2f}x)"
            )

    n = args.batch
    reps = max(3, args.repeats // 10)
    tb = _times(lambda: cem.complete_batch(model, occ[:n], masks[:n], threads=threads), reps, warmup=1)
    tb1 = _times(lambda: cem.complete_batch(model, occ[:n], masks[:n], threads=1), reps, warmup=1)
    print(f"\nBatched form, {n} images:")
    print(f"  complete_batch, 1 thread:  {n / np.median(tb1):8.1f} images/s")
    print(f"  complete_batch, {threads} threads: {n / np.median(tb):8.1f} images/s")
    res["batch_images_per_s"] = {"1": n / float(np.median(tb1)), str(threads): n / float(np.median(tb))}
    if peer is not None:
        torch.set_num_threads(threads)
        tpb = _times(lambda: [peer.complete(occ[i], masks[i]) for i in range(n)], reps, warmup=1)
        print(
            f"  PyTorch peer loop, {threads} threads: {n / np.median(tpb):8.1f} images/s  "
            f"(ratio ours / peer {np.median(tpb) / np.median(tb):.2f}x)"
        )
        res["batch_torch_loop_images_per_s"] = n / float(np.median(tpb))
    print(machine.load_line())
    res["load_after"] = list(os.getloadavg())
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
