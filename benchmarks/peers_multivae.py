"""The associative VAE against MultiVae's JMVAE, MVAE, MMVAE, MoPoE (and MMVAE+) on the same pairs.

Every model gets the same data (the image/motion pairs of ``assocvae run``: the built-in synthetic
letters by default, UniPen with ``--sets unipen``), the same writer-independent split (per seed),
the same network sizes (image 784-500-500-z, motion 147-200-200-z encoders, mirrored decoders, ReLU,
Xavier-uniform weights, zero biases), the same z, the same optimiser (Adam, the run's learning rate,
batch 64), the same epoch budget and early stopping on the validation loss (patience in epochs; the
best epoch's weights are kept), Bernoulli images (BCE on the grey levels, decoders give logits) and
Gaussian motions (unit variance on the motions standardised per dimension with the training
statistics, as the associative VAE does). MultiVae's models keep their own objectives and defaults
(JMVAE alpha 0.1 and 10 warm-up epochs, MVAE sub-sampled ELBOs and 10 warm-up epochs, MMVAE and
MMVAE+ K = 10 DReG with Laplace posteriors, MoPoE all subsets); early stopping counts from the end
of a model's warm-up. ``--peer-weights ours`` (the default) gives their reconstruction terms the
associative VAE's modality weights (image 50, motion 1) through MultiVae's ``rescale_factors``;
``--peer-weights none`` leaves them at 1.

JMVAE's joint encoder: an image trunk 784-500-500 and a motion trunk 147-200-200, their outputs
concatenated, linear heads to z. MMVAE+ adds private latents of ``--mmvae-plus-private`` dimensions
(its encoders get a second pair of heads; its decoders take z + private).

Printed, per data set, one table (mean ± std over seeds): image -> motion errors (basis space,
Cartesian pen path, shape, image agreement, coherence; ``assocvae.experiments.score_predictions``),
motion -> image mean absolute pixel error, training seconds per epoch (wall, validation pass
included), epochs run, and image -> motion inference: microseconds for one image (median; the
models' public call: ``AssociativeVAE.image_to_motion``, MultiVae's ``predict`` with
``return_mean=True``, numpy in and out, motions back in their units) and per image in a batch of
the test set. Every figure is measured with one thread on each side (``torch.set_num_threads(1)``,
the engine's ``threads=1``); the processor, the load average before and after each data set and
numpy's 1-thread float32 matmul rate (``benchmarks/machine.py``) are printed beside them.

Needs torch and MultiVae (a separate environment; docs/peers.md):

    bash scripts/setup_peers.sh .venv-peers   # the peers extra, then multivae==1.0.3 pythae==0.1.2 --no-deps

Run:  PYTHONPATH=python .venv-peers/bin/python benchmarks/peers_multivae.py [--sets synthetic,unipen]
      [--seeds 0,1,2] [--epochs 300 --early-stopping 30] [--max-per-class 150] [--work DIR] [--json F]
``--smoke`` is the smallest configuration (what tests/test_peers_multivae.py runs).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

IMG_H, MOT_H = (500, 500), (200, 200)
# An ablation, not a MultiVae model: MoPoE whose mixture leaves out the image-only subset, so
# that no term of its objective decodes the motion from the image's posterior alone (as none of
# the associative VAE's does). It tests why MoPoE leads on image -> motion.
ABLATION = "MoPoE-no-image-subset"
PEERS = ("JMVAE", "MVAE", "MMVAE", "MoPoE", "MMVAE+", ABLATION)
OURS = "associative VAE"
TIMED_ONE = 300  # single-image latency: median of this many calls


def import_peers():
    """torch and MultiVae (the import shim of benchmarks/peers_shim stands in for torchvision/nltk)."""
    import peers_shim

    shimmed = peers_shim.install()
    import multivae
    import torch
    from multivae.models import (
        JMVAE,
        MMVAE,
        MVAE,
        JMVAEConfig,
        MMVAEConfig,
        MMVAEPlus,
        MMVAEPlusConfig,
        MoPoE,
        MoPoEConfig,
        MVAEConfig,
    )

    models = {
        "JMVAE": (JMVAE, JMVAEConfig),
        "MVAE": (MVAE, MVAEConfig),
        "MMVAE": (MMVAE, MMVAEConfig),
        "MoPoE": (MoPoE, MoPoEConfig),
        "MMVAE+": (MMVAEPlus, MMVAEPlusConfig),
        ABLATION: (MoPoE, MoPoEConfig),
    }
    version = getattr(multivae, "__version__", None)
    if version is None:
        from importlib.metadata import version as _v

        version = _v("multivae")
    return torch, models, {"torch": torch.__version__, "multivae": version, "shimmed": shimmed}


# ----------------------------------------------------------------------------- networks (torch)


def build_networks(torch, z: int, image_dim: int, motion_dim: int, private: int = 0):
    """Encoders, decoders (and JMVAE's joint encoder) of the benchmark's sizes, as MultiVae modules."""
    from multivae.models.nn.base_architectures import BaseJointEncoder
    from pythae.models.base.base_utils import ModelOutput
    from pythae.models.nn import BaseDecoder, BaseEncoder

    nn = torch.nn

    def trunk(d, hidden):
        layers, prev = [], d
        for h in hidden:
            layers += [nn.Linear(prev, h), nn.ReLU()]
            prev = h
        return nn.Sequential(*layers)

    class Encoder(BaseEncoder):
        def __init__(self, d, hidden):
            BaseEncoder.__init__(self)
            self.latent_dim = z
            self.trunk = trunk(d, hidden)
            self.mean = nn.Linear(hidden[-1], z)
            self.log_var = nn.Linear(hidden[-1], z)
            if private:
                self.style_mean = nn.Linear(hidden[-1], private)
                self.style_log_var = nn.Linear(hidden[-1], private)

        def forward(self, x):
            h = self.trunk(x)
            out = ModelOutput(embedding=self.mean(h), log_covariance=self.log_var(h))
            if private:
                out["style_embedding"] = self.style_mean(h)
                out["style_log_covariance"] = self.style_log_var(h)
            return out

    class Decoder(BaseDecoder):
        def __init__(self, d, hidden):
            BaseDecoder.__init__(self)
            self.net = nn.Sequential(trunk(z + private, tuple(reversed(hidden))), nn.Linear(hidden[0], d))

        def forward(self, zz):
            return ModelOutput(reconstruction=self.net(zz))  # logits (image) / mean (motion): no sigmoid

    class JointEncoder(BaseJointEncoder):
        def __init__(self):
            BaseJointEncoder.__init__(self)
            self.latent_dim = z
            self.image = trunk(image_dim, IMG_H)
            self.motion = trunk(motion_dim, MOT_H)
            self.mean = nn.Linear(IMG_H[-1] + MOT_H[-1], z)
            self.log_var = nn.Linear(IMG_H[-1] + MOT_H[-1], z)

        def forward(self, x):
            h = torch.cat([self.image(x["image"]), self.motion(x["motion"])], dim=-1)
            return ModelOutput(embedding=self.mean(h), log_covariance=self.log_var(h))

    encoders = {"image": Encoder(image_dim, IMG_H), "motion": Encoder(motion_dim, MOT_H)}
    decoders = {"image": Decoder(image_dim, IMG_H), "motion": Decoder(motion_dim, MOT_H)}
    return encoders, decoders, JointEncoder()


def xavier_(torch, module):
    for m in module.modules():
        if isinstance(m, torch.nn.Linear):
            torch.nn.init.xavier_uniform_(m.weight)
            torch.nn.init.zeros_(m.bias)


def make_peer(torch, models, name, z, image_dim, motion_dim, weights, private, warmup=None):
    cls, config_cls = models[name]
    kw = dict(
        n_modalities=2,
        latent_dim=z,
        input_dims={"image": (image_dim,), "motion": (motion_dim,)},
        decoders_dist={"image": "bernoulli", "motion": "normal"},
        decoder_dist_params={"motion": {"scale": 1.0}},
    )
    if weights is not None:
        kw.update(uses_likelihood_rescaling=True, rescale_factors={"image": weights[0], "motion": weights[1]})
    if name == "MMVAE+":
        kw.update(modalities_specific_dim=private)
    if warmup is not None and name in ("JMVAE", "MVAE"):
        kw.update(warmup=warmup)
    if name == ABLATION:
        kw.update(subsets=[["image", "motion"], ["motion"]])
    config = config_cls(**kw)
    enc, dec, joint = build_networks(torch, z, image_dim, motion_dim, private if name == "MMVAE+" else 0)
    extra = {"joint_encoder": joint} if name == "JMVAE" else {}
    model = cls(config, encoders=enc, decoders=dec, **extra)
    xavier_(torch, model)  # the Linear layers only: learnable priors start where the library puts them
    return model


def batch(torch, images, motions):
    from pythae.data.datasets import DatasetOutput

    data = {}
    if images is not None:
        data["image"] = torch.from_numpy(np.ascontiguousarray(images, dtype=np.float32))
    if motions is not None:
        data["motion"] = torch.from_numpy(np.ascontiguousarray(motions, dtype=np.float32))
    return DatasetOutput(data=data)


@dataclasses.dataclass
class PeerModel:
    """A trained MultiVae model with the motion statistics it was trained on (numpy in, numpy out)."""

    torch: object
    model: object
    mean: np.ndarray
    std: np.ndarray
    image_dim: int

    # MultiVae's MoPoE encodes every modality of its input even to condition on one, so predict() gets
    # zeros for the missing one (they enter no conditional posterior; the other models ignore them)

    def image_to_motion(self, images):
        images = np.asarray(images, np.float32)
        zeros = np.zeros((len(images), len(self.mean)), np.float32)
        with self.torch.no_grad():
            if "image" in getattr(self.model, "subsets", {"image": None}):
                out = self.model.predict(batch(self.torch, images, zeros), "image", "motion", return_mean=True)
                motion = out["motion"]
            else:  # the ablation: predict() refuses a subset outside the mixture; the image expert's mean
                z = self.model.encoders["image"](self.torch.from_numpy(images)).embedding
                motion = self.model.decoders["motion"](z).reconstruction
        return motion.numpy().astype(np.float64) * self.std + self.mean

    def motion_to_image(self, motions):
        xm = (np.asarray(motions, np.float64) - self.mean) / self.std
        zeros = np.zeros((len(xm), self.image_dim), np.float32)
        with self.torch.no_grad():
            out = self.model.predict(batch(self.torch, zeros, xm), "motion", "image", return_mean=True)
        return self.torch.sigmoid(out["image"]).numpy()


def train_peer(torch, model, X, M, va_x, va_m, *, epochs, patience, batch_size, lr, seed):
    """Adam on the model's own loss, batch ``batch_size``, shuffled per epoch; early stopping on the
    validation loss (counted from the end of the model's warm-up); returns (model, history)."""
    mean = M.mean(axis=0)
    std = np.maximum(M.std(axis=0), 1e-8)
    Ms, va_ms = (M - mean) / std, (va_m - mean) / std
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    gen = np.random.default_rng(seed)
    n = len(X)
    steps = max(1, n // batch_size)
    start_keep = int(getattr(model, "start_keep_best_epoch", 1))
    dreg = getattr(model.model_config, "loss", None) == "dreg_looser"
    best, best_state, since, hist = np.inf, None, 0, {"train": [], "validation": [], "epochs": 0, "best_epoch": 0}
    val = batch(torch, va_x, va_ms)
    wall, cpu = time.perf_counter(), time.process_time()
    for epoch in range(1, epochs + 1):
        model.train()
        order = gen.permutation(n)
        total = 0.0
        for i in range(steps):
            idx = order[i * batch_size : (i + 1) * batch_size]
            out = model(batch(torch, X[idx], Ms[idx]), epoch=epoch, batch_ratio=i / steps)
            opt.zero_grad()
            out.loss.backward()
            opt.step()
            total += float(out.loss.detach())
        model.eval()
        # MultiVae's DReG estimator (MMVAE, MMVAE+) registers gradient hooks: it needs autograd on
        with torch.enable_grad() if dreg else torch.no_grad():
            v = float(model(val, epoch=epoch).loss.detach())
        hist["train"].append(total / steps)
        hist["validation"].append(v)
        hist["epochs"] = epoch
        if not np.isfinite(v):
            raise RuntimeError(f"validation loss not finite at epoch {epoch}")
        if epoch >= start_keep:
            if v < best:
                best, since, hist["best_epoch"] = v, 0, epoch
                best_state = copy.deepcopy(model.state_dict())
            else:
                since += 1
            if patience is not None and since >= patience:
                break
    hist["wall_s"], hist["cpu_s"] = time.perf_counter() - wall, time.process_time() - cpu
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    return PeerModel(torch, model, mean, std, X.shape[1]), hist


# ----------------------------------------------------------------------------- timing


def one_image_us(fn, image) -> tuple[float, float]:
    """Median wall and CPU (process) microseconds of ``fn(image)`` over TIMED_ONE calls."""
    for _ in range(20):
        fn(image)
    wall, cpu = [], []
    for _ in range(TIMED_ONE):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(image)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall) * 1e6), float(np.median(cpu) * 1e6)


def batch_us(fn, images) -> tuple[float, float]:
    """Best of 3 wall and CPU microseconds per image of ``fn(images)``."""
    fn(images)
    runs = []
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(images)
        runs.append((time.perf_counter() - t0, time.process_time() - c0))
    return min(r[0] for r in runs) / len(images) * 1e6, min(r[1] for r in runs) / len(images) * 1e6


class timed_vae_fit:
    """Wall and CPU seconds of AssociativeVAE.fit while fit_models trains it (a benchmark-local wrapper)."""

    def __enter__(self):
        from assocvae.vae import AssociativeVAE

        self.cls, self.orig, self.spent = AssociativeVAE, AssociativeVAE.fit, {}
        orig, spent = self.orig, self.spent

        def fit(model, *a, **k):
            w, c = time.perf_counter(), time.process_time()
            try:
                return orig(model, *a, **k)
            finally:
                spent["wall_s"], spent["cpu_s"] = time.perf_counter() - w, time.process_time() - c

        self.cls.fit = fit
        return self.spent

    def __exit__(self, *exc):
        self.cls.fit = self.orig
        return False


def machine_info(peak_threads: int = 1) -> dict:
    """Processor, load, engine path and BLAS peak (benchmarks/machine.py)."""
    import machine

    return machine.collect((peak_threads,))


def machine_line(m: dict) -> str:
    import machine

    return machine.summary_line(m)


# ----------------------------------------------------------------------------- one data set


def run_set(name: str, cfg, work: Path, args, torch, models, log) -> dict:
    from assocvae import pipeline as p

    work.mkdir(parents=True, exist_ok=True)
    before = machine_info()
    log(f"\n## {name}\n\nbefore: {machine_line(before)}")
    data = p.prepare_data(cfg, work)
    motions = p.generate_pairs(cfg, work, data)
    pairs = motions.pairs
    log(f"{len(pairs)} pairs, {len(np.unique(pairs.writers))} writers, {len(np.unique(pairs.labels))} classes")
    fit_cfg = dataclasses.replace(cfg, resume=False)
    weights = None if args.peer_weights == "none" else (cfg.w_v, cfg.w_m)
    warmup = None if args.peer_warmup < 0 else (args.peer_warmup or min(10, max(1, cfg.epochs // 3)))
    # a run stopped after a seed keeps its rows there (not trained again unless --no-resume)
    kept = {seed: seed_checkpoint(work, cfg, args, seed) for seed in args.seeds}
    to_train = [s for s in args.seeds if not (args.resume and kept[s].exists())]
    # one untimed epoch of each peer on a few pairs first: torch's one-time set-up costs are not per epoch
    X0, M0 = pairs.images[:128].astype(np.float32), pairs.xm[:128].astype(np.float64)
    for peer in args.models if to_train else ():
        model = make_peer(torch, models, peer, cfg.latent_dim, X0.shape[1], M0.shape[1], weights, args.private, warmup)
        train_peer(torch, model, X0, M0, X0, M0, epochs=1, patience=None, batch_size=cfg.batch_size, lr=cfg.lr, seed=0)
    per_seed = []
    judge = None
    for seed in args.seeds:
        ckpt = kept[seed]
        if seed not in to_train:
            saved = json.loads(ckpt.read_text())
            per_seed.append(saved["rows"])
            judge = saved["judge"]
            log(f"  seed {seed}: read from {ckpt} (delete it to train this seed again)")
            continue
        torch.manual_seed(seed)
        np.random.seed(seed)
        load = os.getloadavg()[0]
        with timed_vae_fit() as ours_time:
            fitted = p.fit_models(fit_cfg, work, motions, seed)
        tr, va, te = fitted.split
        X, M = pairs.images.astype(np.float32), pairs.xm.astype(np.float64)
        extra = {}
        vae = fitted.vae
        extra[OURS] = {
            "epochs": fitted.histories[OURS]["epochs"],
            "train_s": ours_time["wall_s"],
            "train_cpu_s": ours_time["cpu_s"],
            "image_to_motion": vae.image_to_motion,
            "motion_to_image": vae.motion_to_image,
        }
        for peer in args.models:
            if peer == OURS:
                continue
            torch.manual_seed(seed)
            dims = (cfg.latent_dim, X.shape[1], M.shape[1])
            model = make_peer(torch, models, peer, *dims, weights, args.private, warmup)
            pm, hist = train_peer(
                torch,
                model,
                X[tr],
                M[tr],
                X[va],
                M[va],
                epochs=cfg.epochs,
                patience=cfg.early_stopping,
                batch_size=cfg.batch_size,
                lr=cfg.lr,
                seed=seed,
            )
            dt = hist["wall_s"]
            fitted.models.append(
                p.FittedModel(
                    f"MultiVae {peer}",
                    lambda x, _labels, m=pm: m.image_to_motion(x),
                    dt,
                    {"epochs_run": hist["epochs"], "best_epoch": hist["best_epoch"]},
                    model=pm,
                )
            )
            extra[f"MultiVae {peer}"] = {
                "epochs": hist["epochs"],
                "train_s": dt,
                "train_cpu_s": hist["cpu_s"],
                "image_to_motion": pm.image_to_motion,
                "motion_to_image": pm.motion_to_image,
            }
            ep = hist["epochs"]
            log(f"  seed {seed}: MultiVae {peer}: {ep} epochs, {dt / ep:.3f} s/epoch, CPU {hist['cpu_s'] / ep:.3f}")
        e = extra[OURS]
        ep = e["epochs"]
        log(f"  seed {seed}: {OURS}: {ep} epochs, {e['train_s'] / ep:.3f} s/epoch, CPU {e['train_cpu_s'] / ep:.3f}")
        ev = p.evaluate_models(fit_cfg, motions, fitted)
        rows = {}
        for s in ev.scores:
            row = dict(s.to_dict())
            row.pop("settings", None)
            e = extra.get(s.name)
            if e is not None:
                row["motion_to_image_mae"] = float(np.abs(e["motion_to_image"](M[te]) - X[te]).mean())
                row["s_per_epoch"] = e["train_s"] / e["epochs"]
                row["cpu_s_per_epoch"] = e["train_cpu_s"] / e["epochs"]
                row["epochs"] = e["epochs"]
                row["us_one_image"], row["cpu_us_one_image"] = one_image_us(e["image_to_motion"], X[te][:1])
                row["us_per_image_batch"], row["cpu_us_per_image_batch"] = batch_us(e["image_to_motion"], X[te])
                row["load_at_seed_start"] = load
            rows[s.name] = row
        per_seed.append(rows)
        judge = fitted.judge
        write_json(ckpt, {"seed": seed, "judge": judge, "rows": rows})
    after = machine_info()
    log(f"after: {machine_line(after)}")
    return {
        "set": name,
        "pairs": len(pairs),
        "n_test": per_seed[0][OURS]["n_test"],
        "judge": judge,
        "seeds": list(args.seeds),
        "per_seed": per_seed,
        "machine_before": before,
        "machine_after": after,
    }


COLUMNS = (
    ("basis_error", "basis-space error", 3, 1.0),
    ("cartesian_mm", "Cartesian [mm]", 2, 1.0),
    ("shape_mm", "shape [mm]", 2, 1.0),
    ("image_iou", "image IoU", 3, 1.0),
    ("coherence", "coherence [%]", 1, 100.0),
    ("motion_to_image_mae", "motion -> image MAE", 4, 1.0),
    ("s_per_epoch", "training s/epoch", 3, 1.0),
    ("cpu_s_per_epoch", "training CPU s/epoch", 3, 1.0),
    ("epochs", "epochs", 0, 1.0),
    ("us_one_image", "us, one image", 0, 1.0),
    ("cpu_us_one_image", "CPU us, one image", 0, 1.0),
    ("us_per_image_batch", "us/image, batch", 1, 1.0),
)


def table(res: dict) -> str:
    names = list(res["per_seed"][0])
    head = "| model | " + " | ".join(c[1] for c in COLUMNS) + " |"
    lines = [head, "| --- |" + " --- |" * len(COLUMNS)]
    for nm in names:
        cells = []
        for key, _, digits, scale in COLUMNS:
            v = np.array([s[nm].get(key, np.nan) for s in res["per_seed"]], dtype=float) * scale
            if not np.all(np.isfinite(v)):
                cells.append("–")
            elif len(v) > 1:
                cells.append(f"{v.mean():.{digits}f} ± {v.std(ddof=1):.{digits}f}")
            else:
                cells.append(f"{v[0]:.{digits}f}")
        oracle = res["per_seed"][0][nm].get("oracle")
        lines.append(f"| {nm}{' *(oracle)*' if oracle else ''} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def verdict(res: dict) -> list[str]:
    """The issue's targets on this set: ours below every MultiVae model (basis-space error, every seed),
    training >= 5x faster than JMVAE, inference >= 10x."""
    out = []
    seeds = res["per_seed"]
    ours = np.array([s[OURS]["basis_error"] for s in seeds])
    for nm in seeds[0]:
        if not nm.startswith("MultiVae"):
            continue
        theirs = np.array([s[nm]["basis_error"] for s in seeds])
        wins = int(np.sum(ours < theirs))
        rel = 100 * (ours.mean() - theirs.mean()) / theirs.mean()
        out.append(
            f"image -> motion, basis space, ours vs {nm}: {ours.mean():.4f} vs {theirs.mean():.4f} "
            f"({rel:+.1f} %), ours lower in {wins} of {len(seeds)} seeds"
        )
    if "MultiVae JMVAE" in seeds[0]:
        for key, target, what in (
            ("cpu_s_per_epoch", 5, "training per epoch, CPU time"),
            ("s_per_epoch", 5, "training per epoch, wall time"),
            ("cpu_us_one_image", 10, "inference of one image, CPU time"),
            ("us_one_image", 10, "inference of one image, wall time"),
        ):
            r = np.mean([s["MultiVae JMVAE"][key] for s in seeds]) / np.mean([s[OURS][key] for s in seeds])
            met = "met" if r >= target else "missed"
            out.append(f"{what}: ours {r:.1f}x faster than JMVAE (target >= {target}x: {met})")
        r = np.mean([s["MultiVae JMVAE"]["us_per_image_batch"] for s in seeds]) / np.mean(
            [s[OURS]["us_per_image_batch"] for s in seeds]
        )
        out.append(f"inference per image in a batch of the test set: ours {r:.1f}x faster than JMVAE")
    return out


def markdown(results: dict, command: str | None = None) -> str:
    """The results of a run (the --json file) as Markdown: per set, the machine, the table, the targets."""
    v = results["versions"]
    a = results["args"]
    out = []
    if command:
        out += ["```bash", command, "```", ""]
    out.append(
        f"torch {v['torch']}, MultiVae {v['multivae']} (import shim for {', '.join(v['shimmed']) or 'nothing'}); "
        f"seeds {', '.join(map(str, a['seeds']))}; epoch budget {a['epochs']}, early stopping patience "
        f"{a['early_stopping'] or 'none'}; peer weights: {a['peer_weights']}. Mean ± std over seeds."
    )
    for name, res in results["sets"].items():
        out += ["", f"### {name}", ""]
        if "skipped" in res:
            out.append(f"skipped: {res['skipped']}")
            continue
        j = res["judge"]
        out += [
            f"{res['pairs']} pairs, {res['n_test']} test letters of unseen writers (seed {res['seeds'][0]}); "
            f"the coherence judge names {100 * j['accuracy_test_images']:.1f} % of the real test images.",
            "",
            f"- before: {machine_line(res['machine_before'])}",
            f"- after: {machine_line(res['machine_after'])}",
            "- load average (1 min) at the start of each seed: "
            + ", ".join(f"{s[OURS].get('load_at_seed_start', float('nan')):.1f}" for s in res["per_seed"]),
            "",
            table(res),
            "",
        ]
        out += [f"- {line}" for line in res["verdict"]]
    return "\n".join(out) + "\n"


def write_json(path, obj) -> None:
    """Write ``obj`` as JSON atomically (a stopped run leaves the old file or the new one)."""
    from assocvae._io import atomic_write

    text = json.dumps(obj, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    atomic_write(path, lambda f: f.write(text.encode()))


def save(results: dict, path) -> None:
    if path:
        write_json(path, results)


def seed_checkpoint(work: Path, cfg, args, seed: int) -> Path:
    """Where one seed's scored rows are kept, named by everything that changes them.

    A run stopped part-way and started again with the same arguments reads the seeds it
    finished from here; any change of data, budget or models gives another name."""
    import hashlib

    from assocvae import __version__

    key = {
        "cfg": {k: str(v) for k, v in sorted(dataclasses.asdict(cfg).items())},
        "models": list(args.models),
        "peer_weights": args.peer_weights,
        "peer_warmup": args.peer_warmup,
        "private": args.private,
        "version": __version__,
    }
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    return work / "seeds" / f"seed{seed}_{digest}.json"


def default_root() -> Path:
    shared = os.environ.get("ASSOCVAE_SHARED_DATA")
    if shared:
        return Path(shared) / "unipen"
    return ROOT.parent / "shared" / "data" / "unipen"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", default="synthetic,unipen", help="comma-separated: synthetic, unipen")
    ap.add_argument("--root", default=None, help="the UniPen copy (default $ASSOCVAE_SHARED_DATA/unipen or ../shared)")
    ap.add_argument("--max-per-class", type=int, default=150, help="UniPen letters per class (0: all)")
    ap.add_argument("--per-class", type=int, default=100, help="synthetic letters per class")
    ap.add_argument("--classes", default=None, help="keep only these labels (both sets)")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--epochs", type=int, default=300, help="epoch budget of every model (the run's default)")
    ap.add_argument("--early-stopping", type=int, default=30, help="patience in epochs (0: none)")
    ap.add_argument("--latent-dim", type=int, default=None, help="z (default: the run's, 16)")
    ap.add_argument("--models", default=",".join(PEERS), help="MultiVae models beside ours")
    ap.add_argument("--peer-weights", choices=("ours", "none"), default="ours")
    ap.add_argument("--private", type=int, default=4, help="MMVAE+ private latent size")
    ap.add_argument(
        "--peer-warmup",
        type=int,
        default=0,
        help="JMVAE/MVAE KL warm-up epochs (0: the library's 10, at most a third of --epochs; -1: the library's)",
    )
    ap.add_argument("--work", default=None, help="folder for the data sets and pairs (reused)")
    ap.add_argument(
        "--no-resume",
        dest="resume",
        action="store_false",
        help="train every seed again, even where WORK/SET/seeds/ holds its rows (e.g. to time it again)",
    )
    ap.add_argument("--json", default=None, help="also write every figure here")
    ap.add_argument("--smoke", action="store_true", help="the smallest configuration (seconds)")
    ap.add_argument("--markdown", default=None, help="also write the tables and targets as Markdown here")
    ap.add_argument("--report-only", default=None, metavar="JSON", help="render --markdown from an earlier --json")
    ap.add_argument("--command", default=None, help="the command line to print above the --markdown tables")
    args = ap.parse_args(argv)
    if args.report_only:
        results = json.loads(Path(args.report_only).read_text())
        text = markdown(results, args.command)
        if args.markdown:
            Path(args.markdown).write_text(text)
        print(text)
        return 0

    from assocvae.pipeline import RunConfig

    args.seeds = [int(s) for s in args.seeds.split(",") if s != ""]
    args.models = [m.strip() for m in args.models.split(",") if m.strip()]
    for m in args.models:
        if m not in PEERS:
            ap.error(f"--models: unknown {m!r}; choose from {', '.join(PEERS)}")
    sets = [s.strip() for s in args.sets.split(",") if s.strip()]

    try:
        torch, models, versions = import_peers()
    except ImportError as exc:
        print(f"peers_multivae: torch and MultiVae are needed ({exc}); see docs/peers.md", file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    torch.distributions.Distribution.set_default_validate_args(False)  # BCE on grey levels in [0, 1]
    import logging

    logging.getLogger("multivae").setLevel(logging.WARNING)

    common = dict(
        epochs=args.epochs,
        early_stopping=args.early_stopping or None,
        gmm=False,
        compare_without_assoc=False,
        cem_images=0,
        threads=1,
        progress=False,
        classes=args.classes,
    )
    if args.latent_dim:
        common["latent_dim"] = args.latent_dim
    if args.smoke:
        common.update(epochs=3, early_stopping=2, classes=args.classes or "abco")
        args.per_class, args.seeds = 6, args.seeds[:1]
    work = Path(args.work) if args.work else Path("/tmp") / "assocvae_peers"
    shim = versions["shimmed"] or "none"
    print(f"torch {versions['torch']}, MultiVae {versions['multivae']}; import shim for: {shim}")
    print(f"seeds {args.seeds}; models: {OURS}, " + ", ".join(args.models) + f"; peer weights: {args.peer_weights}")
    results = {"versions": versions, "args": {k: v for k, v in vars(args).items()}, "sets": {}}
    for s in sets:
        if s == "synthetic":
            cfg = RunConfig(source="synthetic", per_class=args.per_class, **common)
        elif s == "unipen":
            root = Path(args.root) if args.root else default_root()
            if not (root / "data").is_dir():
                print(f"\n## unipen\n\nskipped: no UniPen copy at {root} (pass --root)")
                results["sets"]["unipen"] = {"skipped": f"no UniPen copy at {root}"}
                continue
            cfg = RunConfig(source="unipen", root=str(root), max_per_class=args.max_per_class or None, **common)
        else:
            ap.error(f"--sets: unknown {s!r}")
        cfg.validate()
        print(
            f"settings: z = {cfg.latent_dim}, epochs {cfg.epochs}, early stopping {cfg.early_stopping}, "
            f"batch {cfg.batch_size}, lr {cfg.lr:g}, weights [{cfg.w_v:g}, {cfg.w_m:g}], lambda {cfg.assoc_weight:g}"
        )
        res = run_set(s, cfg, work / s, args, torch, models, lambda m: print(m, flush=True))
        res["table"] = table(res)
        res["verdict"] = verdict(res)
        print("\n" + res["table"] + "\n")
        for line in res["verdict"]:
            print("- " + line)
        results["sets"][s] = res
        save(results, args.json)  # after each set: a run stopped later keeps what it measured
    save(results, args.json)
    if args.markdown:
        Path(args.markdown).write_text(markdown(json.loads(json.dumps(results, default=str)), args.command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
