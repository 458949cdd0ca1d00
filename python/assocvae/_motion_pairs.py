"""Motion pairs and the chunked solve that makes them, shared by the local and the Ray path.

:class:`MotionPairs` is the record (file kind ``"motion-pairs"``) and its file
format; ``_plan`` reads and checks the input and settings of a generation and
``_Plan`` knows its chunks (where they are saved, whether a saved one is still
good); ``_solve_chunk`` solves one chunk (IK + iLQR + basis weights) and
``_generate_local`` solves the missing chunks in this process and assembles
them into :class:`MotionPairs`. :func:`assocvae.motions_gen.generate_motions`
(the local path) and :func:`assocvae.cluster.generate_motions_ray` (the Ray
path) both build on this module, so neither imports the other's internals.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import ilqr as _ilqr
from ._io import FileFormatError, load_bundle, refuse_malformed, save_bundle
from ._validate import as_array, check_choice, check_int

if TYPE_CHECKING:
    from .data import HandwritingSet
    from .robot import Arm

__all__ = ["MotionPairs", "load_handwriting"]

_KIND = "motion-pairs"
_VERSION = 1
_CHUNK_KIND = "motion-pairs-chunk"

_REPORT_FIELDS = (
    "iterations",
    "converged",
    "cost",
    "initial_cost",
    "tracking_cost",
    "effort_cost",
    "mean_error_mm",
    "max_error_mm",
    "within_limits",
    "reason",
    "ik_max_error_mm",
)
_ARRAY_FIELDS = ("images", "strokes", "q", "qd", "path", "targets", "xm", "labels", "writers", "index")


@dataclass
class MotionPairs:
    """Paired images and arm motions (rows = successfully generated samples).

    ``images (N, 784)`` float32, ``strokes (N, T, 2)``, ``q``/``qd (N, T, n)``,
    ``path (N, T, 3)`` = FK(q), ``targets (N, T, 3)``, ``xm (N, n (K+1))``
    basis weights, ``xm_mean``/``xm_std`` their per-dimension statistics,
    ``labels``, ``writers``, ``index`` (row -> sample index in the source
    set), ``report`` (per-sample arrays: iterations, converged, cost, ...,
    mean/max tracking error in mm), ``failed_index``/``failed_reason`` (the
    samples that could not be generated), ``meta`` (basis and solver
    settings, joint names, source, and ``robot``: the arm's record,
    :func:`assocvae.robot.arm_record`; :attr:`robot` reads it, Baxter's for
    files written before it was recorded).
    """

    images: np.ndarray
    strokes: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    path: np.ndarray
    targets: np.ndarray
    xm: np.ndarray
    xm_mean: np.ndarray
    xm_std: np.ndarray
    labels: np.ndarray
    writers: np.ndarray
    index: np.ndarray
    report: dict
    failed_index: np.ndarray
    failed_reason: list
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    def __repr__(self) -> str:
        return (
            f"MotionPairs({len(self)} pairs, {len(self.failed_index)} failed, xm dim {self.xm.shape[1]}, "
            f"basis {self.meta.get('basis', {}).get('kind')})"
        )

    @property
    def robot(self) -> dict:
        """The record of the arm these motions were made for (``name``, ``fingerprint``, ``plane``)."""
        from .robot import recorded_arm

        return recorded_arm(self.meta)

    def check_arm(self, arm: Arm, what: str = "the motion pairs") -> None:
        """Refuse ``arm`` unless these motions were made for it (:class:`assocvae.robot.ArmMismatchError`)."""
        from .robot import check_arm

        check_arm(self.robot, arm, what)

    @property
    def xm_standardized(self) -> np.ndarray:
        """``(xm - xm_mean) / xm_std`` (what the motion VAE trains on)."""
        return (self.xm - self.xm_mean) / self.xm_std

    def summary(self) -> str:
        """Tracking errors, iterations and failures in one paragraph."""
        r = self.report
        if len(self) == 0:
            return f"0 pairs, {len(self.failed_index)} failed"
        return (
            f"{len(self)} pairs, {len(self.failed_index)} failed; tracking error mean "
            f"{r['mean_error_mm'].mean():.4f} mm (worst letter {r['mean_error_mm'].max():.4f} mm), max "
            f"{r['max_error_mm'].max():.4f} mm; iterations mean {r['iterations'].mean():.1f}, converged "
            f"{int(r['converged'].sum())}/{len(self)}; final cost mean {r['cost'].mean():.4g} (from "
            f"{r['initial_cost'].mean():.4g}); within joint limits {int(r['within_limits'].sum())}/{len(self)}"
        )

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically as a checksummed ``.npz`` bundle of kind ``motion-pairs``."""
        arrays = {k: getattr(self, k) for k in _ARRAY_FIELDS}
        arrays["xm_mean"] = self.xm_mean
        arrays["xm_std"] = self.xm_std
        arrays["failed_index"] = np.asarray(self.failed_index, dtype=np.int64)
        arrays["failed_reason"] = np.asarray(self.failed_reason, dtype=str).reshape(-1)
        for k, v in self.report.items():
            arrays[f"report_{k}"] = v
        return save_bundle(path, arrays, kind=_KIND, version=_VERSION, meta=self.meta)

    @classmethod
    @refuse_malformed
    def load(cls, path: str | os.PathLike) -> MotionPairs:
        """Read a file written by :meth:`save` (kind, version and checksum checked)."""
        arrays, header = load_bundle(path, kind=_KIND, versions=(_VERSION,))
        missing = [k for k in (*_ARRAY_FIELDS, "xm_mean", "xm_std", "failed_index", "failed_reason") if k not in arrays]
        if missing:
            raise FileFormatError(f"{path}: missing arrays {missing}")
        report = {k[len("report_") :]: v for k, v in arrays.items() if k.startswith("report_")}
        return cls(
            **{k: arrays[k] for k in _ARRAY_FIELDS},
            xm_mean=arrays["xm_mean"],
            xm_std=arrays["xm_std"],
            report=report,
            failed_index=arrays["failed_index"],
            failed_reason=[str(s) for s in arrays["failed_reason"]],
            meta=header.get("meta", {}),
        )


# ---------------------------------------------------------------------- input
@refuse_malformed
def load_handwriting(path: str | os.PathLike) -> HandwritingSet:
    """Load a handwriting set file with :class:`assocvae.data.HandwritingSet`."""
    from . import data

    loader = getattr(data, "HandwritingSet", None)
    if loader is None:  # pragma: no cover - depends on the data capability
        raise RuntimeError("assocvae.data.HandwritingSet is not available to read handwriting set files")
    return loader.load(path)


def _field(ds: object, name: str) -> Any:
    if isinstance(ds, dict):
        return ds.get(name)
    return getattr(ds, name, None)


def _inputs(dataset: object) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if isinstance(dataset, (str, os.PathLike)):
        dataset = load_handwriting(dataset)
    strokes = _field(dataset, "strokes")
    if strokes is None:
        raise TypeError(
            "dataset: expected a handwriting set (with .strokes, .images, .labels, .writers), "
            f"a mapping with those keys or a file path; got {type(dataset).__name__}"
        )
    S = as_array(strokes, "dataset.strokes", ndim=3)
    if S.shape[2] != 2 or S.shape[1] < 2:
        raise ValueError(f"dataset.strokes: expected shape (N, T, 2) with T >= 2, got {S.shape}")
    N = S.shape[0]
    images = _field(dataset, "images")
    if images is None:
        images = np.zeros((N, 0), dtype=np.float32)
    images = as_array(images, "dataset.images", dtype=np.float32, ndim=2, allow_empty=True)
    if images.shape[0] != N:
        raise ValueError(f"dataset.images: expected {N} rows like strokes, got {images.shape[0]}")

    def per_sample(name: str, default: np.ndarray) -> np.ndarray:
        v = _field(dataset, name)
        v = np.asarray(default if v is None else v)
        if v.shape[:1] != (N,):
            raise ValueError(f"dataset.{name}: expected {N} entries like strokes, got shape {v.shape}")
        if v.dtype == object:
            v = v.astype(str)
        return v

    labels = per_sample("labels", np.full(N, "", dtype=str))
    writers = per_sample("writers", np.full(N, -1, dtype=np.int64))
    return S, images, labels, writers


def _fingerprint(settings: dict) -> str:
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


# ---------------------------------------------------------------------- generation
@dataclass
class _Plan:
    """What one generation works on: the letters, the settings and their keys, where chunks go."""

    S: np.ndarray
    images: np.ndarray
    labels: np.ndarray
    writers: np.ndarray
    arm: Arm
    cost: _ilqr.WritingCost
    options: _ilqr.SolverOptions
    basis: str
    n_basis: int
    chunk_size: int
    threads: int
    thresholds: tuple[float | None, float | None]
    settings: dict
    fp: str  # fingerprint of the settings
    whole: str  # digest of every stroke
    out: Path | None
    parts: Path | None  # <out>.parts

    def bounds(self) -> list[tuple[int, int, int]]:
        """``(chunk number, begin, end)`` of every chunk."""
        N = self.S.shape[0]
        return [(c, b, min(N, b + self.chunk_size)) for c, b in enumerate(range(0, N, self.chunk_size))]

    def chunk_path(self, c: int) -> Path | None:
        """Where chunk ``c`` is saved (None without ``out``)."""
        return self.parts / f"chunk-{c:05d}.npz" if self.parts is not None else None

    def finished(self) -> MotionPairs | None:
        """``out`` when it already holds these letters generated with these settings."""
        if self.out is None or not self.out.exists():
            return None
        try:
            done = MotionPairs.load(self.out)
        except (ValueError, KeyError, OSError):
            return None
        if done.meta.get("fingerprint") == self.fp and done.meta.get("input") == self.whole:
            return done
        return None

    def load_chunk(self, c: int, b: int, e: int) -> tuple[dict[str, np.ndarray], list[str]] | None:
        """The saved chunk ``c`` when it holds letters ``b:e`` solved with these settings."""
        cpath = self.chunk_path(c)
        if cpath is None or not cpath.exists():
            return None
        try:
            arr, hdr = load_bundle(cpath, kind=_CHUNK_KIND, versions=(_VERSION,))
        except (FileFormatError, OSError, ValueError):
            return None  # unreadable: recompute
        m = hdr.get("meta", {})
        if m.get("fingerprint") == self.fp and m.get("begin") == b and m.get("end") == e:
            if m.get("input") == _digest(self.S[b:e]):
                return arr, list(m.get("errors", []))
        return None  # stale

    def save_chunk(self, c: int, b: int, e: int, chunk: tuple[dict[str, np.ndarray], list[str]]) -> None:
        """Save chunk ``c`` (letters ``b:e``) atomically with the keys :meth:`load_chunk` checks."""
        cpath = self.chunk_path(c)
        if cpath is not None:
            meta = {"fingerprint": self.fp, "begin": b, "end": e, "input": _digest(self.S[b:e]), "errors": chunk[1]}
            save_bundle(cpath, chunk[0], kind=_CHUNK_KIND, version=_VERSION, meta=meta)


def _plan(
    dataset: object,
    *,
    arm: Arm | None,
    out: str | os.PathLike | None,
    cost: _ilqr.WritingCost | None,
    options: _ilqr.SolverOptions | None,
    basis: str,
    n_basis: int,
    chunk_size: int,
    threads: int,
    max_mean_error_mm: float | None,
    max_max_error_mm: float | None,
) -> _Plan:
    """Read and check the input and settings of :func:`generate_motions`."""
    from .robot import BAXTER_PLANE
    from .robot import Arm as _Arm

    S, images, labels, writers = _inputs(dataset)
    N, T = S.shape[:2]
    if arm is None:
        arm = _Arm.baxter_right()
    if not isinstance(arm, _Arm):
        raise TypeError(f"arm: expected an assocvae.robot.Arm, got {type(arm).__name__}")
    cost, options = _ilqr._settings(cost, options)
    check_choice(basis, "basis", ("sigmoid", "gaussian"))
    n_basis = check_int(n_basis, "n_basis", min_value=1, max_value=T - 1)
    chunk_size = check_int(chunk_size, "chunk_size", min_value=1)
    threads = check_int(threads, "threads", min_value=0)
    for name, v in (("max_mean_error_mm", max_mean_error_mm), ("max_max_error_mm", max_max_error_mm)):
        if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0):
            raise ValueError(f"{name}: must be a positive number or None, got {v!r}")

    settings = {
        "cost": cost.to_dict(),
        "solver": options.to_dict(),
        "basis": {"kind": basis, "n_basis": n_basis, "n_steps": int(T)},
        "arm": {
            "model": arm.fingerprint(),
            "joints": list(arm.joint_names),
            "tip": [float(x) for x in np.asarray(arm.tip_translation).ravel()],
        },
        "ik": {"max_iterations": 200},
        "thresholds": {"max_mean_error_mm": max_mean_error_mm, "max_max_error_mm": max_max_error_mm},
        "format": _VERSION,
    }
    if arm.writing_plane != BAXTER_PLANE:
        # Only another plane enters the settings, so that Baxter's fingerprints (and cached chunks) are unchanged.
        settings["plane"] = arm.writing_plane.to_dict()
    out = Path(out) if out is not None else None
    parts = out.parent / (out.name + ".parts") if out is not None else None
    return _Plan(
        S, images, labels, writers, arm, cost, options, basis, n_basis, chunk_size, threads,
        (max_mean_error_mm, max_max_error_mm), settings, _fingerprint(settings), _digest(S), out, parts,
    )  # fmt: skip


def _solve_chunk(
    strokes: np.ndarray,
    arm: Arm,
    cost: _ilqr.WritingCost,
    options: _ilqr.SolverOptions,
    basis: str,
    n_basis: int,
    threads: int,
) -> tuple[dict[str, np.ndarray], list[str]]:
    """IK + iLQR + basis weights of the letters ``strokes``: the chunk's arrays and per-letter error messages."""
    sol = _ilqr.write_letters(strokes, arm, cost=cost, options=options, basis=basis, n_basis=n_basis, threads=threads)
    arr = {
        "q": sol.q,
        "qd": sol.qd,
        "path": sol.path,
        "targets": sol.targets,
        "xm": sol.extra["xm"],
        "ok": sol.ok,
        "ik_converged": sol.extra["ik_converged"],
        "ik_worst_point": sol.extra["ik_worst_point"],
        **{k: (sol.extra[k] if k in sol.extra else getattr(sol, k)) for k in _REPORT_FIELDS},
    }
    return arr, list(sol.errors)


def _generate_local(
    plan: _Plan,
    *,
    progress: bool,
    resume: bool,
    keep_parts: bool,
    solve: Callable[..., tuple[dict[str, np.ndarray], list[str]]] = _solve_chunk,
) -> MotionPairs:
    """The chunks of ``plan`` solved here (``solve``; saved ones reused when ``resume``), assembled into pairs."""
    from .robot import arm_record

    max_mean_error_mm, max_max_error_mm = plan.thresholds
    S, images, labels, writers, arm, n_basis = plan.S, plan.images, plan.labels, plan.writers, plan.arm, plan.n_basis
    settings, fp, whole, out, parts = plan.settings, plan.fp, plan.whole, plan.out, plan.parts
    N = S.shape[0]
    if resume:  # a finished run of the same letters and settings: nothing to do
        done = plan.finished()
        if done is not None:
            return done
    if parts is not None:
        parts.mkdir(parents=True, exist_ok=True)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=N, desc="motions", unit="letter")
    chunks: list[tuple[dict[str, np.ndarray], list[str]]] = []
    try:
        for c, b, e in plan.bounds():
            chunk = plan.load_chunk(c, b, e) if resume else None
            if chunk is None:
                chunk = solve(S[b:e], arm, plan.cost, plan.options, plan.basis, n_basis, plan.threads)
                plan.save_chunk(c, b, e, chunk)
            chunks.append(chunk)
            if bar is not None:
                bar.update(e - b)
    finally:
        if bar is not None:
            bar.close()

    def cat(key: str) -> np.ndarray:
        return np.concatenate([c[0][key] for c in chunks]) if chunks else np.zeros((0,))

    ok = cat("ok").astype(bool)
    reasons = [""] * N
    errors = [msg for c in chunks for msg in c[1]]
    ik_conv = cat("ik_converged").astype(bool)
    ik_err = cat("ik_max_error_mm")
    ik_pt = cat("ik_worst_point")
    mean_err = cat("mean_error_mm")
    max_err = cat("max_error_mm")
    good = ok.copy()
    for i in range(N):
        if not ok[i]:
            reasons[i] = errors[i] or "solver failed"
        elif not ik_conv[i]:
            good[i] = False
            reasons[i] = f"ik: target {int(ik_pt[i])} unreachable ({ik_err[i]:.3f} mm away)"
        elif max_mean_error_mm is not None and mean_err[i] > max_mean_error_mm:
            good[i] = False
            reasons[i] = f"tracking: mean error {mean_err[i]:.3f} mm > {max_mean_error_mm} mm"
        elif max_max_error_mm is not None and max_err[i] > max_max_error_mm:
            good[i] = False
            reasons[i] = f"tracking: max error {max_err[i]:.3f} mm > {max_max_error_mm} mm"
    rows = np.flatnonzero(good)
    bad = np.flatnonzero(~good)
    xm = cat("xm")[rows] if N else np.zeros((0, arm.n_joints * (n_basis + 1)))
    if len(rows):
        mean = xm.mean(axis=0)
        std = xm.std(axis=0)
        std = np.where(std > 1e-12, std, 1.0)
    else:
        mean = np.zeros(xm.shape[1])
        std = np.ones(xm.shape[1])
    report = {k: cat(k)[rows] for k in _REPORT_FIELDS}
    report["reason"] = report["reason"].astype(np.int32)
    meta = dict(settings)
    meta["n_source"] = int(N)
    meta["fingerprint"], meta["input"] = fp, whole
    meta["robot"] = arm_record(arm)  # which arm (name, fingerprint, plane): outside the settings' fingerprint
    meta["stop_reasons"] = list(_ilqr.STOP_REASONS)
    pairs = MotionPairs(
        images=images[rows],
        strokes=S[rows],
        q=cat("q")[rows],
        qd=cat("qd")[rows],
        path=cat("path")[rows],
        targets=cat("targets")[rows],
        xm=xm,
        xm_mean=mean,
        xm_std=std,
        labels=labels[rows],
        writers=writers[rows],
        index=rows.astype(np.int64),
        report=report,
        failed_index=bad.astype(np.int64),
        failed_reason=[reasons[i] for i in bad],
        meta=meta,
    )
    if out is not None:
        pairs.save(out)
        if not keep_parts and parts is not None:
            shutil.rmtree(parts, ignore_errors=True)
    return pairs
