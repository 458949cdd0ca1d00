"""Sweeps of the associative VAE's settings on Ray Tune (``assocvae sweep CONFIG.toml``; extra ``cluster``).

A sweep file (TOML) names the motion pairs, the search and the settings::

    name = "lambda-z"

    [data]                     # an existing motion-pairs file ...
    pairs = "report/pairs.npz"
    # ... or the data settings of `assocvae run` (RunConfig fields), built once into OUT/data:
    # source = "synthetic"; per_class = 20; classes = "0123abcdeo"  (paths: relative to the sweep file)
    split = [0.8, 0.1, 0.1]    # writer-independent train/validation/test fractions

    [search]
    kind = "grid"              # grid: every combination of the lists; random: `samples` draws
    samples = 1                # random: trials; grid: how many times the grid is run
    metric = "shape_mm"        # scored on the validation split (lower is better except iou/coherence)
    report_every = 5           # epochs between scores (ASHA's rungs)
    cpus_per_trial = 1
    early_stopping = "asha"    # or "none"
    [search.asha]
    grace_period = 5           # epochs before a trial can be stopped
    reduction_factor = 2

    [params]                   # a value, a list (grid; random: drawn from), or a distribution
    assoc_weight = [0.0, 8.0]  # lambda
    latent_dim = [4, 16]       # z
    lr = {loguniform = [1e-4, 1e-2]}
    epochs = 20
    train_size = "all"         # training rows (a subset of the training writers' letters)
    seed = [0, 1]              # the training's seed (and the split's, see split_seed)
    scaling = "paper"          # the loss of the paper's formula, or "authors" (their code's sums)
    standardise = true         # standardise the motions (false: the raw basis weights)
    augment = false            # add sigma-lognormal re-syntheses of the training letters (2 per letter)
    split_seed = "seed"        # the split's and the training subset's seed: the trial's seed, or one for all

A one-factor-at-a-time design (``kind = "one_at_a_time"``) takes the base
cell from ``[params]`` (every setting a value; a list there, e.g. the seeds,
is crossed with every cell) and one more cell for every value in ``[vary]``::

    [search]
    kind = "one_at_a_time"
    [params]
    lambda = 8.0
    seed = [0, 1, 2]
    [vary]                     # each value: the base cell with this one setting changed
    lambda = [0.0, 50.0]
    scaling = ["authors"]

The pairs go into the object store once (``tune.with_parameters``); every
trial splits them by writer with its seed, fits the letter reader (the
coherence judge, :class:`assocvae.reader.LetterReader`; its rates on the
validation images and on their true pen paths rendered are reported beside
the coherence) on its training part, trains the VAE, and after every ``report_every`` epochs
scores it with :func:`assocvae.experiments.score_predictions` on the
validation part and reports every metric to Tune. The results:
``OUT/results.csv``, ``OUT/results.md`` (best first) and ``OUT/sweep.png``.
A stopped sweep -- its driver killed, even in the middle of a trial --
started again with the same file and ``OUT`` continues: finished trials are
not trained again (each writes its reports to ``OUT/trials/`` when it
finishes; a restarted one reports them again), an interrupted trial continues
from its last rung (checkpoint and state, kept in ``OUT/trials/`` every
``report_every`` epochs). Without
ASHA the table (every column but ``trial``, Tune's id, and ``seconds``) is
then the uninterrupted sweep's, bit for bit, with the same ``cpus_per_trial``:
every rung already resumes from the previous rung's checkpoint, with the
same thread count.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._sweep_config import METRICS, PARAMS, SweepConfig, load_sweep_config, parse_sweep_config

__all__ = ["SweepConfig", "SweepResult", "load_sweep_config", "parse_sweep_config", "run_sweep", "PARAMS", "METRICS"]


#: The letter reader's two ceilings, reported beside every trial's coherence.
_CEILINGS = ("reader_real_images", "reader_true_paths")


# ---------------------------------------------------------------------- trials (run on the workers)


def _trial_split(writers: np.ndarray, split: tuple, seed: int, size: Any) -> tuple:
    from .data import writer_split_indices

    tr, va, _ = writer_split_indices(writers, split, seed=seed)
    if len(tr) == 0 or len(va) == 0:
        raise ValueError(f"the writer-independent split {list(split)} left an empty part (too few writers)")
    if size != "all" and int(size) < len(tr):
        tr = np.sort(np.random.default_rng(seed).choice(tr, int(size), replace=False))
    return tr, va


_CK = "vae_checkpoint.npz"


def _settings(config: Mapping[str, Any], cells: Mapping[str, Mapping[str, Any]] | None) -> dict:
    """A trial's settings: its config (settings a sweep began without at their defaults), with its cell's."""
    s = {k: config.get(k, default) for k, (_, default) in PARAMS.items()}
    if cells:
        s.update(cells[config["cell"]])
    return s


def _trial_key(settings: Mapping[str, Any], data: Mapping[str, Any]) -> str:
    """What decides a trial's results: its settings, the pairs, the split and the rungs."""
    d = {"settings": dict(settings), "data": data["digest"], "split": list(data["split"])}
    d["report_every"] = data["report_every"]
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:20]


def _vae(settings: Mapping[str, Any], motion_dim: int, threads: int) -> Any:
    """The trial's model: the loss scaling of ``scaling``, both prior KL terms times ``kl_weight``."""
    from .vae import AssociativeVAE

    lam, kl = float(settings["assoc_weight"]), float(settings["kl_weight"])
    if settings["scaling"] == "authors":
        w = AssociativeVAE.authors_scaling(
            int(settings["batch_size"]), w_v=float(settings["w_v"]), w_m=float(settings["w_m"]), assoc_weight=lam
        )
    else:
        w = {"w_v": float(settings["w_v"]), "w_m": float(settings["w_m"]), "assoc_weight": lam}
        w.update(kl_weight_v=1.0, kl_weight_m=1.0)
    w["kl_weight_v"] *= kl
    w["kl_weight_m"] *= kl
    return AssociativeVAE(
        latent_dim=int(settings["latent_dim"]),
        lr=float(settings["lr"]),
        threads=threads,
        seed=int(settings["seed"]),
        motion_dim=motion_dim,
        **w,
    )


def _training_pairs(settings: Mapping[str, Any], data: Mapping[str, Any], tr: np.ndarray, threads: int) -> tuple:
    """The training images and motions: rows ``tr``, with ``augment`` their re-syntheses added
    (:func:`assocvae.motions_gen.augmented_pairs`, kept in ``OUT/augmented/``, one per training part)."""
    X, M = data["images"][tr], data["xm"][tr]
    if not settings["augment"]:
        return X, M
    from .motions_gen import augmented_pairs

    seed = int(settings["seed"])
    if data.get("samples") is None:
        raise ValueError("augment: the sweep has no raw letters (it needs [data] settings, not a pairs file)")
    h = hashlib.sha256(np.asarray(tr, dtype=np.int64).tobytes())
    h.update(f"{data['digest']}:{seed}".encode())
    out = Path(data["augment_dir"]) / f"{h.hexdigest()[:20]}.npz"
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".lock"), "w") as lock:  # one trial makes them, those of the same part wait
        import fcntl

        fcntl.flock(lock, fcntl.LOCK_EX)
        ap = augmented_pairs(
            [data["samples"][int(i)] for i in tr],
            seed=seed,
            out=out,
            meta={"source": "sweep-augmented"},
            threads=threads,
            progress=False,
        )
    return np.vstack([X, ap.images]), np.vstack([M, ap.xm])


def _latest_rung(folder: Path) -> tuple[Path, dict] | None:
    """The last rung saved in a trial's folder: its checkpoint and its state, or None."""
    for state in sorted(folder.glob("rung-*.json"), reverse=True):
        ck = state.with_suffix(".npz")
        try:
            st = json.loads(state.read_text())
        except (OSError, ValueError):
            continue
        if ck.is_file() and isinstance(st, dict) and "epochs" in st and "reports" in st:
            return ck, st
    return None


def _save_rung(folder: Path, ck: Path, state: dict) -> None:
    """Keep a rung's checkpoint and state (each written atomically, the state last), then drop older rungs."""
    from ._io import atomic_write

    name = f"rung-{int(state['epochs']):07d}"

    def copy(f: Any) -> None:
        with open(ck, "rb") as src:
            shutil.copyfileobj(src, f)

    atomic_write(folder / f"{name}.npz", copy)
    text = json.dumps(state).encode()
    atomic_write(folder / f"{name}.json", lambda f: f.write(text))
    for old in folder.glob("rung-*.*"):
        if old.stem < name:
            old.unlink(missing_ok=True)


def _train_in_rungs(
    settings: Mapping[str, Any],
    data: Mapping[str, Any],
    threads: int,
    folder: Path,
    report: Callable[[dict, bool, list], None],
) -> None:
    """Train one trial in rungs of ``report_every`` epochs, scoring on validation after each.

    After every rung its checkpoint and state go to ``folder``, and a trial whose folder holds
    rungs continues from the last one (what follows is what the uninterrupted trial does: every
    rung resumes from the previous rung's checkpoint). ``report(metrics, finished, reports)`` gets
    every rung's metrics, whether the trial is done, and the metrics of every rung so far.
    """
    from . import experiments
    from .motion import BasisFeatures
    from .robot import arm_for

    seed = int(settings["seed"])
    X, M, P = data["images"], data["xm"], data["path"]
    L = np.asarray(data["labels"]).astype(str)
    split_seed = seed if settings["split_seed"] == "seed" else int(settings["split_seed"])
    tr, va = _trial_split(data["writers"], data["split"], split_seed, settings["train_size"])
    features, arm = BasisFeatures.from_config(data["basis"]), arm_for(data.get("robot", "baxter"))
    from .pen_paths import render_paths
    from .reader import LetterReader

    clf = LetterReader(seed=seed).fit(X[tr], L[tr])
    # the reader's two ceilings beside every coherence: the real images and the true pen paths rendered
    ceilings = {
        "reader_real_images": clf.score(X[va], L[va]),
        "reader_true_paths": clf.score(render_paths(P[va], plane=arm.writing_plane), L[va]),
    }
    Xt, Mt = _training_pairs(settings, data, tr, threads)
    vae = _vae(settings, M.shape[1], threads)
    stats = {}
    if not settings["standardise"]:
        stats = {"motion_mean": np.zeros(M.shape[1]), "motion_std": np.ones(M.shape[1])}
    epochs, every = int(settings["epochs"]), int(data["report_every"])
    patience = int(settings["patience"]) or None
    folder.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="assocvae-trial-"))
    ck = work / _CK
    state: dict[str, Any] = {"epochs": 0, "seconds": 0.0, "reports": []}
    try:
        last = _latest_rung(folder)
        if last is not None:  # a restarted sweep: continue this trial's training
            shutil.copy(last[0], ck)
            state = last[1]
        resumed_from = int(state["epochs"])  # 0, or the epoch of the rung a restarted sweep continues from
        t0 = time.perf_counter() - float(state["seconds"])  # seconds: this trial's training and scoring so far
        while True:
            stop = min(int(state["epochs"]) + every, epochs)
            hist = vae.fit(
                Xt,
                Mt,
                validation=(X[va], M[va]),
                epochs=stop,
                batch_size=int(settings["batch_size"]),
                seed=seed,
                early_stopping=patience,
                progress=False,
                checkpoint=ck,
                checkpoint_every=every,
                resume_from=ck if ck.exists() else None,
                **stats,
            )
            s = experiments.score_predictions(
                "associative VAE",
                vae.image_to_motion(X[va]),
                M[va],
                P[va],
                features,
                arm,
                images=X[va],
                labels=L[va],
                classifier=clf,
            )
            metrics: dict[str, Any] = {k: getattr(s, k) for k in METRICS}
            done = bool(hist["stopped_early"] or hist["epochs"] >= epochs)
            metrics.update(
                epochs_trained=int(hist["epochs"]),
                validation_loss=float(hist["validation"]["total"][-1]) if hist.get("validation") else math.nan,
                stopped_early=bool(hist["stopped_early"]),
                finished=done,
                train_rows=int(len(Xt)),
                validation_rows=int(len(va)),
                seconds=time.perf_counter() - t0,
                resumed_from_epoch=resumed_from,
                **ceilings,
            )
            state = {
                "epochs": metrics["epochs_trained"],
                "seconds": metrics["seconds"],
                "reports": [*state["reports"], metrics],
            }
            _save_rung(folder, ck, state)
            report(metrics, done, state["reports"])
            if done:
                return
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _read_record(path: Path, settings: Mapping[str, Any]) -> list | None:
    """The reports of a finished trial of these settings (None: not finished, or not readable)."""
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("settings") != json.loads(json.dumps(dict(settings))):
        return None
    reports = rec.get("reports")
    return reports if isinstance(reports, list) and reports else None


def _trial(config: dict, data: dict) -> None:
    """One Tune trial (:func:`_train_in_rungs`).

    Its rungs are kept in ``OUT/trials/KEY-TRIAL/`` (not as Tune checkpoints: Tune's experiment
    state, written every ten seconds or so, can name a checkpoint already replaced when the driver
    is killed); a finished trial's reports go to ``OUT/trials/KEY.json`` (KEY: a digest of its
    settings and data), and a trial that finds them reports them again instead of training.
    """
    import ray
    from ray import tune

    from ._io import atomic_write

    threads = max(1, int(round(ray.get_runtime_context().get_assigned_resources().get("CPU", 1))))
    settings = _settings(config, data.get("cells"))
    key = _trial_key(settings, data)
    records = Path(data["records"])
    record = records / f"{key}.json"
    folder = records / f"{key}-{tune.get_context().get_trial_id()}"
    records.mkdir(parents=True, exist_ok=True)
    with open(folder.with_suffix(".lock"), "w") as lock:
        import fcntl

        # one process per trial folder: a worker of a killed driver can finish its rung after the
        # driver is gone (then fails to report and exits); the restarted trial waits for it
        fcntl.flock(lock, fcntl.LOCK_EX)
        finished = _read_record(record, settings)
        if finished is not None:  # trained to the end before the sweep was stopped
            for m in finished:
                tune.report(m)
            shutil.rmtree(folder, ignore_errors=True)
            folder.with_suffix(".lock").unlink(missing_ok=True)
            return

        def report(metrics: dict, done: bool, reports: list) -> None:
            if done:
                text = json.dumps({"settings": settings, "reports": reports}, indent=1).encode()
                atomic_write(record, lambda f: f.write(text))
            tune.report(metrics)

        _train_in_rungs(settings, data, threads, folder, report)
        shutil.rmtree(folder, ignore_errors=True)
        folder.with_suffix(".lock").unlink(missing_ok=True)


# ---------------------------------------------------------------------- the driver
@dataclass
class SweepResult:
    """What :func:`run_sweep` wrote and found."""

    out: Path
    rows: list  # one dict per trial, best first
    files: dict = field(default_factory=dict)

    @property
    def best(self) -> dict:
        """The row of the best trial."""
        return self.rows[0]


def _space(cfg: SweepConfig) -> dict:
    from ray import tune

    space: dict[str, Any] = {}
    if cfg.kind == "one_at_a_time":  # the cells, crossed with the lists of [params]
        space["cell"] = tune.grid_search([label for label, _ in cfg.cells()])
    for k, spec in cfg.params.items():
        if isinstance(spec, list):
            space[k] = tune.grid_search(spec) if cfg.kind != "random" else tune.choice(spec)
        elif isinstance(spec, dict):
            ((dist, args),) = spec.items()
            if dist == "choice":
                space[k] = tune.choice(args)
            elif dist == "randint":
                space[k] = tune.randint(args[0], args[1] + 1)  # both bounds included
            else:
                space[k] = getattr(tune, dist)(args[0], args[1])
        else:
            space[k] = spec
    return space


def _load_pairs(cfg: SweepConfig, out: Path, base: Path, ray: Any, progress: bool) -> tuple[Any, list | None]:
    """The sweep's motion pairs and, when a trial augments, the raw letter of each pair (else None)."""
    from .motions_gen import MotionPairs

    if "pairs" in cfg.data:
        p = Path(cfg.data["pairs"])
        p = p if p.is_absolute() else base / p
        if not p.is_file():
            raise FileNotFoundError(f"{cfg.source} [data]: pairs file not found: {p}")
        return MotionPairs.load(p), None
    from .pipeline import RunConfig, dataset_samples, generate_pairs, prepare_data

    fields = dict(cfg.data)
    for key in ("root", "path"):  # relative to the sweep file, like pairs
        if isinstance(fields.get(key), str) and not Path(fields[key]).is_absolute():
            fields[key] = str(base / fields[key])
    if "categories" in fields:
        fields["categories"] = tuple(fields["categories"])
    try:
        rc = RunConfig(**fields, ray="local", progress=progress).validate()  # the sweep's own Ray session
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{cfg.source} [data]: {exc}") from None
    data = prepare_data(rc, out / "data")
    pairs = generate_pairs(rc, out / "data", data).pairs
    if not cfg.uses("augment", True):
        return pairs, None
    samples = dataset_samples(rc)
    hs = data.handwriting
    if len(samples) != len(hs) or [s.label for s in samples] != hs.labels.tolist():
        raise ValueError(f"{out / 'data'}: the handwriting set does not match its source's letters; use --restart")
    return pairs, [samples[int(i)] for i in pairs.index]


def _digest(pairs: Any) -> str:
    """A digest of the pairs the trials see."""
    h = hashlib.sha256()
    for a in (pairs.images, pairs.xm, pairs.path, np.asarray(pairs.labels).astype(str), pairs.writers):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    h.update(json.dumps(pairs.meta["basis"], sort_keys=True, default=str).encode())
    return h.hexdigest()[:20]


def _trial_data(cfg: SweepConfig, pairs: Any, samples: list | None, out: Path) -> dict:
    """What every trial gets (through the object store, once): the pairs and the sweep's settings."""
    cells = None
    if cfg.kind == "one_at_a_time":
        cells = {label: {k: c[k] for k in cfg.vary} for label, c in cfg.cells()}
    return {
        "images": pairs.images,
        "xm": pairs.xm,
        "path": pairs.path,
        "labels": np.asarray(pairs.labels).astype(str),
        "writers": pairs.writers,
        "basis": pairs.meta["basis"],
        "split": cfg.split,
        "report_every": cfg.report_every,
        "digest": _digest(pairs),
        "cells": cells,
        "samples": samples,
        "records": str(out / "trials"),
        "augment_dir": str(out / "augmented"),
    }


def run_sweep(
    config: SweepConfig | str | os.PathLike,
    out: str | os.PathLike,
    *,
    ray: str | bool | None = "local",
    ray_cpus: int | None = None,
    resume: bool = True,
    progress: bool = True,
) -> SweepResult:
    """Run the sweep ``config`` (a :class:`SweepConfig` or a sweep file) into ``out`` on Ray Tune.

    ``ray``: ``"local"`` starts a local instance (``ray_cpus`` CPUs), ``"auto"`` or ``HOST:PORT``
    joins a cluster (:func:`assocvae.cluster.ray_session`). ``resume``: continue the sweep already
    in ``out`` (refused when it was made from another sweep file), also one whose driver was
    killed in the middle of a trial; False starts it over. On a cluster ``out`` must be a folder
    every node sees (Tune's storage, the finished trials' records).
    """
    from ._io import atomic_write
    from .cluster import ClusterError, ray_session, require_ray

    base = Path.cwd()
    if not isinstance(config, SweepConfig):
        base = Path(config).resolve().parent
        config = load_sweep_config(config)
    cfg = config
    require_ray("assocvae sweep")
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    stamp = out / "sweep.json"
    exp = out / "tune" / cfg.name
    if stamp.exists() and resume:
        old = json.loads(stamp.read_text()).get("fingerprint")
        if old != cfg.fingerprint():
            raise ValueError(
                f"{out} holds a sweep of other settings (fingerprint {old}, this file {cfg.fingerprint()}); "
                "use another --out or --restart"
            )
    if not resume:
        for old_run in (exp, out / "trials"):
            if old_run.exists():
                shutil.rmtree(old_run)
    text = json.dumps({"fingerprint": cfg.fingerprint(), "source": cfg.source}, indent=2).encode()
    atomic_write(stamp, lambda f: f.write(text))
    with ray_session(ray, num_cpus=ray_cpus) as rt:
        from ray import tune
        from ray.tune.schedulers import ASHAScheduler

        if int(rt.cluster_resources().get("CPU", 0)) < cfg.cpus_per_trial:
            raise ClusterError(f"cpus_per_trial {cfg.cpus_per_trial}: the cluster has fewer CPUs")
        pairs, samples = _load_pairs(cfg, out, base, rt, progress)
        from .robot import arm_for, check_arm

        robot = str(pairs.robot["name"])
        check_arm(pairs.robot, arm_for(robot), f"{cfg.source} [data]: the motion pairs")  # the arm the trials use
        data = _trial_data(cfg, pairs, samples, out)
        data["robot"] = robot
        trainable = tune.with_resources(tune.with_parameters(_trial, data=data), {"cpu": cfg.cpus_per_trial})
        scheduler = None
        if cfg.asha is not None:
            scheduler = ASHAScheduler(
                time_attr="epochs_trained",
                max_t=cfg.max_epochs(),
                grace_period=cfg.asha["grace_period"],
                reduction_factor=cfg.asha["reduction_factor"],
            )
        run_config = tune.RunConfig(
            name=cfg.name,
            storage_path=str(out / "tune"),
            verbose=1 if progress else 0,
        )
        if resume and tune.Tuner.can_restore(str(exp)):
            tuner = tune.Tuner.restore(str(exp), trainable, resume_unfinished=True, resume_errored=True)
        else:
            tuner = tune.Tuner(
                trainable,
                param_space=_space(cfg),
                tune_config=tune.TuneConfig(
                    metric=cfg.metric, mode=cfg.mode, num_samples=cfg.samples, scheduler=scheduler
                ),
                run_config=run_config,
            )
        grid = tuner.fit()
        rows = _rows(cfg, grid, data)
    return _write_results(cfg, out, rows)


def _rows(cfg: SweepConfig, grid: Any, data: Mapping[str, Any] | None = None) -> list[dict]:
    cells = {label: {k: c[k] for k in cfg.vary} for label, c in cfg.cells()} if cfg.vary else None
    records = Path(data["records"]) if data else Path()
    rows = []
    for i in range(len(grid)):
        r = grid[i]
        m = dict(r.metrics or {})
        row: dict[str, Any] = {"trial": m.get("trial_id", r.path.rsplit("_", 2)[-2] if r.path else str(i))}
        row["cell"] = r.config.get("cell", "")
        row_settings = _settings(r.config, cells)
        row.update(row_settings)
        if r.error is not None:
            status = f"error: {str(r.error).splitlines()[-1][:200]}"
        elif m.get("stopped_early"):
            status = "stopped early (validation loss)"
        elif m.get("finished"):
            status = "done"
        else:
            status = "stopped by ASHA" if cfg.asha is not None else "incomplete"
        row["status"] = status
        for k in (
            "epochs_trained",
            *METRICS,
            *_CEILINGS,
            "validation_loss",
            "train_rows",
            "validation_rows",
            "seconds",
        ):
            row[k] = m.get(k, math.nan)
        curve = r.metrics_dataframe
        done = _read_record(records / f"{_trial_key(row_settings, data)}.json", row_settings) if data else None
        if done is not None:  # every rung of a finished trial, also of one continued after a stop
            row["_curve"] = ([m["epochs_trained"] for m in done], [m[cfg.metric] for m in done])
        elif curve is not None and len(curve) and cfg.metric in curve:
            # a trial continued after a stop reports some rungs twice: the last report of each counts
            points = dict(zip(curve["epochs_trained"], curve[cfg.metric]))
            row["_curve"] = (list(points), list(points.values()))
        rows.append(row)
    sign = 1.0 if cfg.mode == "min" else -1.0

    def key(r: dict) -> tuple:
        v = r[cfg.metric]
        ok = isinstance(v, (int, float)) and math.isfinite(v)
        settings = json.dumps([r["cell"], *(r[k] for k in PARAMS)], default=str)
        return (not ok, sign * v if ok else 0.0, settings, str(r["trial"]))

    return sorted(rows, key=key)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def _write_results(cfg: SweepConfig, out: Path, rows: list[dict]) -> SweepResult:
    from ._io import atomic_write

    cell = ["cell"] if cfg.kind == "one_at_a_time" else []
    ceil = list(_CEILINGS)
    cols = [
        "trial",
        *cell,
        *PARAMS,
        "status",
        "epochs_trained",
        *METRICS,
        *ceil,
        "validation_loss",
        "train_rows",
        "seconds",
    ]

    def write_csv(f: Any) -> None:
        import io

        text = io.StringIO()
        w = csv.DictWriter(text, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
        f.write(text.getvalue().encode())

    files = {"csv": str(atomic_write(out / "results.csv", write_csv))}
    varied = [k for k in PARAMS if isinstance(cfg.params[k], (list, dict)) or k in cfg.vary]
    shown = ["trial", *cell, *varied, "status", "epochs_trained", *METRICS, *ceil]
    lines = [
        f"# sweep {cfg.name}",
        "",
        f"{len(rows)} trials, {cfg.kind.replace('_', '-')} search, scored on the writer-independent validation split "
        f"(fractions {list(cfg.split)}); sorted by {cfg.metric} ({'lower' if cfg.mode == 'min' else 'higher'} "
        f"is better). Fixed: " + ", ".join(f"{k} = {cfg.params[k]}" for k in PARAMS if k not in varied) + ".",
        "",
        "| " + " | ".join(shown) + " |",
        "|" + " --- |" * len(shown),
    ]
    lines += ["| " + " | ".join(_fmt(r.get(k)) for k in shown) + " |" for r in rows]

    def write_md(f: Any) -> None:
        f.write(("\n".join(lines) + "\n").encode())

    files["markdown"] = str(atomic_write(out / "results.md", write_md))
    files["plot"] = str(_plot(cfg, out, rows, varied))
    return SweepResult(out, rows, files)


def _plot(cfg: SweepConfig, out: Path, rows: list[dict], varied: list[str]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import save_figure

    def label(r: dict) -> str:
        return ", ".join(f"{k}={_fmt(r.get(k))}" for k in varied) or str(r["trial"])

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 0.3 * len(rows) + 2.2))
    y = np.arange(len(rows))
    vals = [r[cfg.metric] if isinstance(r[cfg.metric], (int, float)) else math.nan for r in rows]
    a.barh(y, vals, color=["C0" if r["status"] == "done" else "C7" for r in rows])
    a.set_yticks(y)
    a.set_yticklabels([label(r) for r in rows], fontsize=7)
    a.invert_yaxis()
    a.set_xlabel(f"validation {cfg.metric} (grey: stopped or failed)")
    for r in rows:
        if "_curve" in r:
            b.plot(*r["_curve"], marker=".", lw=1, label=label(r))
    b.set_xlabel("epochs")
    b.set_ylabel(f"validation {cfg.metric}")
    if len(rows) <= 12:
        b.legend(fontsize=6)
    fig.suptitle(f"sweep {cfg.name}")
    fig.tight_layout()
    return save_figure(fig, out / "sweep.png")
