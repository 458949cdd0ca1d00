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
    seed = [0, 1]              # the split's and the training's seed

The pairs go into the object store once (``tune.with_parameters``); every
trial splits them by writer with its seed, fits the coherence classifier on
its training part, trains the VAE, and after every ``report_every`` epochs
scores it with :func:`assocvae.experiments.score_predictions` on the
validation part and reports every metric to Tune. The results:
``OUT/results.csv``, ``OUT/results.md`` (best first) and ``OUT/sweep.png``.
A stopped sweep started again with the same file and ``OUT`` continues
(Tune's experiment state and each trial's last checkpoint).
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
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SweepConfig", "SweepResult", "load_sweep_config", "run_sweep", "PARAMS", "METRICS"]

#: Settings a sweep can vary: name -> (type, default, check). Aliases: lambda -> assoc_weight, z -> latent_dim.
PARAMS: dict[str, tuple[type, Any]] = {
    "assoc_weight": (float, 8.0),
    "latent_dim": (int, 16),
    "lr": (float, 1e-3),
    "epochs": (int, 30),
    "train_size": (int, "all"),
    "seed": (int, 0),
    "w_v": (float, 50.0),
    "w_m": (float, 1.0),
    "batch_size": (int, 64),
    "kl_weight": (float, 1.0),
    "patience": (int, 0),
}
_ALIASES = {"lambda": "assoc_weight", "z": "latent_dim"}
#: Validation metrics (ModelScore fields) and whether lower is better.
METRICS = {
    "basis_error": "min",
    "cartesian_mm": "min",
    "shape_mm": "min",
    "image_iou": "max",
    "coherence": "max",
    "coherence_casefold": "max",
    "size_ratio": "min",
}
_DISTRIBUTIONS = ("uniform", "loguniform", "randint", "choice")
_DATA_FIELDS = ("source", "path", "root", "categories", "classes", "per_class", "max_per_class", "augment_per_class")


@dataclass
class SweepConfig:
    """A parsed, checked sweep file (see the module docstring)."""

    name: str
    data: dict
    split: tuple
    params: dict  # name -> value | list | {distribution: [args]}
    kind: str = "grid"
    samples: int = 1
    metric: str = "shape_mm"
    report_every: int = 5
    cpus_per_trial: int = 1
    asha: dict | None = None
    source: str = ""

    @property
    def mode(self) -> str:
        """``"min"`` or ``"max"``: the direction in which ``metric`` is better."""
        return METRICS[self.metric]

    def fingerprint(self) -> str:
        """A digest of everything that decides the trials (a sweep folder holds the sweep of one file)."""
        d = {k: getattr(self, k) for k in ("name", "data", "split", "params", "kind", "samples", "metric")}
        d.update(report_every=self.report_every, asha=self.asha)
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def max_epochs(self) -> int:
        """The most epochs any trial can train (ASHA's ``max_t``)."""
        return int(max(_values(self.params["epochs"], "epochs")))


def _values(spec: Any, name: str) -> list:
    """The values a parameter can take (distributions: their bounds)."""
    if isinstance(spec, list):
        return spec
    if isinstance(spec, dict):
        ((_, args),) = spec.items()
        return list(args)
    return [spec]


def _check_value(name: str, v: Any, where: str) -> Any:
    typ = PARAMS[name][0]
    if name == "train_size" and v == "all":
        return v
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{where}: {name} must be a number, got {v!r}")
    if typ is int:
        if float(v) != int(v):
            raise ValueError(f"{where}: {name} must be an integer, got {v!r}")
        v = int(v)
    else:
        v = float(v)
    lows = {"latent_dim": 1, "epochs": 1, "train_size": 10, "batch_size": 1, "patience": 0, "seed": 0}
    low = lows.get(name, 0.0)
    if v < low or (name in ("lr", "kl_weight") and v <= 0):
        raise ValueError(f"{where}: {name} = {v!r} is out of range (must be {'> 0' if v <= 0 else f'>= {low}'})")
    return v


def _check_param(name: str, spec: Any, kind: str, where: str) -> Any:
    if isinstance(spec, list):
        if not spec:
            raise ValueError(f"{where}: {name} is an empty list")
        return [_check_value(name, v, where) for v in spec]
    if isinstance(spec, dict):
        if len(spec) != 1 or next(iter(spec)) not in _DISTRIBUTIONS:
            raise ValueError(
                f"{where}: {name} = {spec!r}: a distribution is one of {{{', '.join(_DISTRIBUTIONS)} = [...]}}"
            )
        ((dist, args),) = spec.items()
        if kind != "random":
            raise ValueError(f'{where}: {name} is a distribution ({dist}); that needs [search] kind = "random"')
        if not isinstance(args, list) or (dist != "choice" and len(args) != 2):
            raise ValueError(f"{where}: {name}: {dist} takes [low, high], got {args!r}")
        checked = [_check_value(name, v, where) for v in args]
        if dist != "choice" and not checked[0] < checked[1]:
            raise ValueError(f"{where}: {name}: {dist} needs low < high, got {args!r}")
        if dist == "randint" and PARAMS[name][0] is not int:
            raise ValueError(f"{where}: {name}: randint is for integer settings")
        return {dist: checked}
    return _check_value(name, spec, where)


def _table(d: Any, where: str) -> dict:
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected a table, got {d!r}")
    return d


def _unknown(d: Mapping[str, Any], allowed: tuple[str, ...] | list[str] | dict[str, Any], where: str) -> None:
    bad = sorted(set(d) - set(allowed))
    if bad:
        raise ValueError(f"{where}: unknown setting(s) {', '.join(bad)}; known: {', '.join(sorted(allowed))}")


def parse_sweep_config(doc: Mapping, source: str = "<sweep>") -> SweepConfig:
    """Check a parsed TOML document; ``ValueError`` naming the file, the table and the setting."""
    _unknown(doc, ("name", "data", "search", "params"), source)
    name = doc.get("name", Path(source).stem or "sweep")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\"):
        raise ValueError(f"{source}: name must be a plain non-empty string, got {name!r}")
    data = dict(_table(doc.get("data", {}), f"{source} [data]"))
    split = tuple(data.pop("split", (0.8, 0.1, 0.1)))
    if len(split) != 3 or not all(isinstance(f, (int, float)) and f >= 0 for f in split) or split[1] <= 0:
        raise ValueError(f"{source} [data]: split must be three fractions with validation > 0, got {list(split)}")
    if abs(sum(split) - 1.0) > 1e-6:
        raise ValueError(f"{source} [data]: split must sum to 1, got {list(split)} (sum {sum(split)})")
    _unknown(data, ("pairs", *_DATA_FIELDS), f"{source} [data]")
    if "pairs" in data and len(data) > 1:
        raise ValueError(f"{source} [data]: give either pairs (a motion-pairs file) or the data settings, not both")
    if "pairs" not in data and not data:
        raise ValueError(f"{source} [data]: needs pairs = FILE or data settings (e.g. source = 'synthetic')")
    search = dict(_table(doc.get("search", {}), f"{source} [search]"))
    _unknown(
        search,
        ("kind", "samples", "metric", "report_every", "cpus_per_trial", "early_stopping", "asha"),
        f"{source} [search]",
    )
    kind = search.get("kind", "grid")
    if kind not in ("grid", "random"):
        raise ValueError(f"{source} [search]: kind must be grid or random, got {kind!r}")
    metric = search.get("metric", "shape_mm")
    if metric not in METRICS:
        raise ValueError(f"{source} [search]: metric {metric!r} unknown; one of {', '.join(METRICS)}")
    ints = {}
    for key, default in (("samples", 1), ("report_every", 5), ("cpus_per_trial", 1)):
        v = search.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{source} [search]: {key} must be an integer >= 1, got {v!r}")
        ints[key] = v
    stopping = search.get("early_stopping", "none")
    if stopping not in ("asha", "none"):
        raise ValueError(f"{source} [search]: early_stopping must be asha or none, got {stopping!r}")
    asha = None
    if stopping == "asha":
        asha = dict(_table(search.get("asha", {}), f"{source} [search.asha]"))
        _unknown(asha, ("grace_period", "reduction_factor"), f"{source} [search.asha]")
        asha.setdefault("grace_period", ints["report_every"])
        asha.setdefault("reduction_factor", 2)
        for k, low in (("grace_period", 1), ("reduction_factor", 2)):
            if isinstance(asha[k], bool) or not isinstance(asha[k], (int, float)) or asha[k] < low:
                raise ValueError(f"{source} [search.asha]: {k} must be a number >= {low}, got {asha[k]!r}")
    elif "asha" in search:
        raise ValueError(f'{source} [search.asha]: given, but early_stopping is not "asha"')
    raw = dict(_table(doc.get("params", {}), f"{source} [params]"))
    params: dict[str, Any] = {}
    for key, spec in raw.items():
        canon = _ALIASES.get(key, key)
        if canon not in PARAMS:
            known = sorted(list(PARAMS) + list(_ALIASES))
            raise ValueError(f"{source} [params]: unknown setting {key!r}; known: {', '.join(known)}")
        if canon in params:
            raise ValueError(f"{source} [params]: {key} given twice (also as {canon})")
        params[canon] = _check_param(canon, spec, kind, f"{source} [params]")
    for k, (_, default) in PARAMS.items():
        params.setdefault(k, default)
    return SweepConfig(
        name=name,
        data=data,
        split=tuple(float(f) for f in split),
        params=params,
        kind=kind,
        samples=ints["samples"],
        metric=metric,
        report_every=ints["report_every"],
        cpus_per_trial=ints["cpus_per_trial"],
        asha=asha,
        source=source,
    )


def load_sweep_config(path: str | os.PathLike) -> SweepConfig:
    """Read and check a sweep file (TOML); ``ValueError`` naming what is wrong and where."""
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        import tomli as tomllib  # type: ignore[no-redef,import-not-found,unused-ignore]
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"sweep file not found: {path}")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    return parse_sweep_config(doc, str(path))


# ---------------------------------------------------------------------- trials (run on the workers)
def _trial_split(writers: np.ndarray, split: tuple, seed: int, size: Any) -> tuple:
    from .data import writer_split_indices

    tr, va, _ = writer_split_indices(writers, split, seed=seed)
    if len(tr) == 0 or len(va) == 0:
        raise ValueError(f"the writer-independent split {list(split)} left an empty part (too few writers)")
    if size != "all" and int(size) < len(tr):
        tr = np.sort(np.random.default_rng(seed).choice(tr, int(size), replace=False))
    return tr, va


def _trial(config: dict, data: dict) -> None:
    """One trial: train the VAE in rungs of ``report_every`` epochs, score on validation, report to Tune."""
    import ray
    from ray import tune

    from . import experiments
    from .motion import BasisFeatures
    from .robot import arm_for
    from .vae import AssociativeVAE

    threads = max(1, int(round(ray.get_runtime_context().get_assigned_resources().get("CPU", 1))))
    seed = int(config["seed"])
    X, M, P = data["images"], data["xm"], data["path"]
    L = np.asarray(data["labels"]).astype(str)
    tr, va = _trial_split(data["writers"], data["split"], seed, config["train_size"])
    features, arm = BasisFeatures.from_config(data["basis"]), arm_for(data.get("robot", "baxter"))
    clf = experiments.LetterClassifier(5).fit(X[tr], L[tr])
    vae = AssociativeVAE(
        latent_dim=int(config["latent_dim"]),
        assoc_weight=float(config["assoc_weight"]),
        w_v=float(config["w_v"]),
        w_m=float(config["w_m"]),
        lr=float(config["lr"]),
        kl_weight_v=float(config["kl_weight"]),
        kl_weight_m=float(config["kl_weight"]),
        threads=threads,
        seed=seed,
        motion_dim=M.shape[1],
    )
    epochs, every = int(config["epochs"]), int(data["report_every"])
    patience = int(config["patience"]) or None
    work = Path(tempfile.mkdtemp(prefix="assocvae-trial-"))
    ck = work / "vae_checkpoint.npz"
    try:
        start = tune.get_checkpoint()
        if start is not None:  # a restarted sweep: continue this trial's training
            with start.as_directory() as d:
                shutil.copy(Path(d) / ck.name, ck)
        t0 = time.perf_counter()
        stop = every
        while True:
            stop = min(stop, epochs)
            hist = vae.fit(
                X[tr],
                M[tr],
                validation=(X[va], M[va]),
                epochs=stop,
                batch_size=int(config["batch_size"]),
                seed=seed,
                early_stopping=patience,
                progress=False,
                checkpoint=ck,
                checkpoint_every=every,
                resume_from=ck if ck.exists() else None,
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
            metrics = {k: getattr(s, k) for k in METRICS}
            done = hist["stopped_early"] or stop >= epochs
            metrics.update(
                epochs_trained=int(hist["epochs"]),
                validation_loss=float(hist["validation"]["total"][-1]) if hist.get("validation") else math.nan,
                stopped_early=bool(hist["stopped_early"]),
                finished=bool(done),
                train_rows=int(len(tr)),
                validation_rows=int(len(va)),
                seconds=time.perf_counter() - t0,
            )
            with tempfile.TemporaryDirectory() as d:
                shutil.copy(ck, Path(d) / ck.name)
                tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(d))
            if done:
                return
            stop += every
    finally:
        shutil.rmtree(work, ignore_errors=True)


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
    for k, spec in cfg.params.items():
        if isinstance(spec, list):
            space[k] = tune.grid_search(spec) if cfg.kind == "grid" else tune.choice(spec)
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


def _load_pairs(cfg: SweepConfig, out: Path, base: Path, ray: Any, progress: bool) -> Any:
    from .motions_gen import MotionPairs

    if "pairs" in cfg.data:
        p = Path(cfg.data["pairs"])
        p = p if p.is_absolute() else base / p
        if not p.is_file():
            raise FileNotFoundError(f"{cfg.source} [data]: pairs file not found: {p}")
        return MotionPairs.load(p)
    from .pipeline import RunConfig, generate_pairs, prepare_data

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
    return generate_pairs(rc, out / "data", data).pairs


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
    in ``out`` (refused when it was made from another sweep file); False starts it over.
    """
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
    if not resume and exp.exists():
        shutil.rmtree(exp)
    stamp.write_text(json.dumps({"fingerprint": cfg.fingerprint(), "source": cfg.source}, indent=2))
    with ray_session(ray, num_cpus=ray_cpus) as rt:
        from ray import tune
        from ray.tune.schedulers import ASHAScheduler

        if int(rt.cluster_resources().get("CPU", 0)) < cfg.cpus_per_trial:
            raise ClusterError(f"cpus_per_trial {cfg.cpus_per_trial}: the cluster has fewer CPUs")
        pairs = _load_pairs(cfg, out, base, rt, progress)
        from .robot import arm_for, check_arm

        robot = str(pairs.robot["name"])
        check_arm(pairs.robot, arm_for(robot), f"{cfg.source} [data]: the motion pairs")  # the arm the trials use
        data = {
            "robot": robot,
            "images": pairs.images,
            "xm": pairs.xm,
            "path": pairs.path,
            "labels": np.asarray(pairs.labels).astype(str),
            "writers": pairs.writers,
            "basis": pairs.meta["basis"],
            "split": cfg.split,
            "report_every": cfg.report_every,
        }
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
            checkpoint_config=tune.CheckpointConfig(num_to_keep=1),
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
        rows = _rows(cfg, grid)
    return _write_results(cfg, out, rows)


def _rows(cfg: SweepConfig, grid: Any) -> list[dict]:
    rows = []
    for i in range(len(grid)):
        r = grid[i]
        m = dict(r.metrics or {})
        row: dict[str, Any] = {"trial": m.get("trial_id", r.path.rsplit("_", 2)[-2] if r.path else str(i))}
        row.update({k: r.config.get(k) for k in PARAMS})
        if r.error is not None:
            status = f"error: {str(r.error).splitlines()[-1][:200]}"
        elif m.get("stopped_early"):
            status = "stopped early (validation loss)"
        elif m.get("finished"):
            status = "done"
        else:
            status = "stopped by ASHA" if cfg.asha is not None else "incomplete"
        row["status"] = status
        for k in ("epochs_trained", *METRICS, "validation_loss", "train_rows", "validation_rows", "seconds"):
            row[k] = m.get(k, math.nan)
        curve = r.metrics_dataframe
        if curve is not None and len(curve) and cfg.metric in curve:
            row["_curve"] = (list(curve["epochs_trained"]), list(curve[cfg.metric]))
        rows.append(row)
    sign = 1.0 if cfg.mode == "min" else -1.0

    def key(r: dict) -> tuple:
        v = r[cfg.metric]
        ok = isinstance(v, (int, float)) and math.isfinite(v)
        return (not ok, sign * v if ok else 0.0, str(r["trial"]))

    return sorted(rows, key=key)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def _write_results(cfg: SweepConfig, out: Path, rows: list[dict]) -> SweepResult:
    from ._io import atomic_write

    cols = ["trial", *PARAMS, "status", "epochs_trained", *METRICS, "validation_loss", "train_rows", "seconds"]

    def write_csv(f: Any) -> None:
        import io

        text = io.StringIO()
        w = csv.DictWriter(text, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
        f.write(text.getvalue().encode())

    files = {"csv": str(atomic_write(out / "results.csv", write_csv))}
    varied = [k for k in PARAMS if not isinstance(cfg.params[k], (int, float, str))]
    shown = ["trial", *varied, "status", "epochs_trained", *METRICS]
    lines = [
        f"# sweep {cfg.name}",
        "",
        f"{len(rows)} trials, {cfg.kind} search, scored on the writer-independent validation split "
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
