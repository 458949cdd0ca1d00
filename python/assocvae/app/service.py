"""What the web app computes, without the web: uploads -> 28x28 input -> motion, completion.

:class:`MotionService` holds one trained model (with its basis functions and
arm) and answers the app's two questions for the bytes of an uploaded PNG or
JPEG: the motion that writes the letter, and the motion after the hidden part
of the 28x28 input has been completed by the cross-entropy method. The
preprocessing is :func:`assocvae.imageio.preprocess_image`, the one
``assocvae infer`` applies to image files; the motion is
:func:`assocvae.pipeline.image_to_motion`. Results are plain dicts of numpy
arrays and numbers (the server serialises them), with the time of each stage.

The model is shared by every request: inference takes the model's reader lock
(no training can run meanwhile) and the engine's inference is safe to call from
several threads at once (``tests/test_concurrency.py``).
"""

from __future__ import annotations

import os
import struct
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_array, check_int
from ..inference.follow import DEFAULT_ITERATIONS as TRACE_ITERATIONS

#: iLQR iterations when the arm writes the traced path in the web app: one letter cannot be split
#: across threads, and on one thread 25 iterations take 21.6 ms of the page's 50 ms, 5 take 6.8 ms
#: and still track the path (0.0116 mm against 0.0057 on 400 traced letters) at 3.4 times the true
#: motions' torque effort (25: 0.73): the page shows the path, `assocvae infer` gives the motion to
#: run (``benchmarks/bench_trace.py``, ``benchmarks/bench_serve.py``, benchmarks/results/inference.md).
APP_ILQR_ITERATIONS = 5

if TYPE_CHECKING:
    from ..motion import BasisFeatures
    from ..pipeline import MotionFromImage
    from ..robot import Arm
    from ..vae import AssociativeVAE

__all__ = [
    "MotionService",
    "EmptyDrawingError",
    "image_from_upload",
    "parse_mask",
    "MAX_IMAGE_SIDE",
    "CEM_LIMITS",
]

#: Largest width or height of an uploaded image (pixels); larger ones are refused before decoding.
MAX_IMAGE_SIDE = 4096
#: Accepted ranges of the completion settings (inclusive).
CEM_LIMITS = {"iterations": (1, 100), "samples": (2, 200)}
_SIDE = 28
_PNG = b"\x89PNG\r\n\x1a\n"
_JPEG = b"\xff\xd8\xff"


class EmptyDrawingError(ValueError):
    """The image holds no ink (an empty canvas)."""


def _image_kind(data: bytes, name: str) -> str:
    if data.startswith(_PNG):
        if len(data) < 24 or data[12:16] != b"IHDR":
            raise ValueError(f"{name}: truncated PNG (no IHDR header)")
        w, h = struct.unpack(">II", data[16:24])
        if w == 0 or h == 0 or max(w, h) > MAX_IMAGE_SIDE:
            raise ValueError(f"{name}: PNG of {w} x {h} pixels; width and height must be 1..{MAX_IMAGE_SIDE}")
        return "png"
    if data.startswith(_JPEG):
        return "jpeg"
    raise ValueError(f"{name}: not a PNG or JPEG image (the file starts with {bytes(data[:8])!r})")


def image_from_upload(data: bytes | bytearray | memoryview, *, name: str = "image") -> np.ndarray:
    """The bytes of a PNG/JPEG letter image -> the model's input (784,) float32, as ``assocvae infer`` makes it.

    Raises :class:`EmptyDrawingError` for an image without ink, ``ValueError``
    for anything that is not a readable PNG or JPEG of at most
    :data:`MAX_IMAGE_SIDE` pixels a side, ``TypeError`` for non-bytes.
    """
    from ..imageio import decode_image, preprocess_image

    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"{name}: expected the bytes of a PNG or JPEG file, got {type(data).__name__}")
    data = bytes(data)
    if not data:
        raise ValueError(f"{name}: empty upload (no bytes)")
    _image_kind(data, name)
    gray = decode_image(data, name)
    if max(gray.shape[:2]) > MAX_IMAGE_SIDE:
        raise ValueError(f"{name}: {gray.shape[1]} x {gray.shape[0]} pixels; at most {MAX_IMAGE_SIDE} a side")
    if min(gray.shape[:2]) < 8:
        raise ValueError(f"{name}: {gray.shape[1]} x {gray.shape[0]} pixels; need at least 8 x 8")
    try:
        return preprocess_image(gray)
    except ValueError as exc:
        if "no ink" in str(exc):
            raise EmptyDrawingError(f"{name}: draw something first (the image holds no ink)") from None
        raise


def parse_mask(mask: ArrayLike, *, name: str = "mask") -> np.ndarray:
    """A visibility mask of the 28x28 input (28 x 28 or 784 entries, 1 = visible, 0 = hidden) -> (784,) float32."""
    if mask is None or isinstance(mask, (str, bytes, dict)):
        raise TypeError(f"{name}: expected 28 x 28 (or 784) numbers 0 or 1, got {type(mask).__name__}")
    try:
        arr = np.asarray(mask)
    except (ValueError, TypeError):
        raise ValueError(f"{name}: expected 28 x 28 (or 784) numbers 0 or 1, got a ragged list") from None
    if arr.dtype == bool:
        arr = arr.astype(np.float32)
    if arr.dtype == object:
        raise ValueError(f"{name}: expected 28 x 28 (or 784) numbers 0 or 1, got a ragged or mixed list")
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name}: expected numbers 0 or 1, got dtype {arr.dtype}")
    if arr.shape not in ((_SIDE, _SIDE), (_SIDE * _SIDE,)):
        raise ValueError(f"{name}: expected shape (28, 28) or (784,), got {arr.shape}")
    m = as_array(arr, name, dtype=np.float32)
    bad = (m != 0.0) & (m != 1.0)
    if np.any(bad):
        raise ValueError(f"{name}: entries must be 0 (hidden) or 1 (visible), got {m[bad].flat[0]}")
    m = np.ascontiguousarray(m.reshape(-1))
    if not m.any():
        raise ValueError(f"{name}: every pixel is hidden; at least one must be visible")
    return m


def _ms(t0: float, t1: float) -> float:
    return round(1000.0 * (t1 - t0), 4)


class MotionService:
    """One trained model serving image -> motion and image + mask -> completion + motion.

    ``model``: an :class:`~assocvae.vae.AssociativeVAE` (then ``features`` and
    ``arm`` default to the paper's) or the path of a model saved by
    ``assocvae run`` (``report/models/vae.npz``; the arm is the one the model
    was trained for, and another ``arm`` is refused). ``threads``: engine threads per
    request for the basis functions, kinematics and completion (requests run
    side by side, so 1 is usually fastest). ``dt``: seconds per motion step
    (the iLQR step the training motions were made with).
    """

    def __init__(
        self,
        model: AssociativeVAE | str | Path,
        features: BasisFeatures | None = None,
        arm: Arm | None = None,
        *,
        threads: int = 1,
        dt: float | None = None,
    ) -> None:
        from ..ilqr import WritingCost
        from ..motion import BasisFeatures
        from ..pipeline import load_skill
        from ..robot import Arm

        self.model_path = None
        if isinstance(model, (str, Path)):
            self.model_path = str(model)
            model, f0, a0 = load_skill(model, arm)  # another arm than the model's is refused
            features = features or f0
            arm = arm or a0
        if not hasattr(model, "image_to_motion"):
            raise TypeError(f"model: expected an AssociativeVAE or a model path, got {type(model).__name__}")
        self.model = model
        self.features = features or BasisFeatures()
        self.arm = arm or Arm.baxter_right()
        self.threads = check_int(threads, "threads", min_value=0, max_value=1024)
        self.dt = float(WritingCost().dt if dt is None else dt)

    def warm_up(self) -> None:
        """One request's work on a drawn ring, so the first real request pays no one-off costs."""
        import cv2

        img = np.full((64, 64), 255, np.uint8)
        cv2.circle(img, (32, 32), 20, 0, 3)
        data = cv2.imencode(".png", img)[1].tobytes()
        self.motion(data, csv=True)
        self.complete(data, np.ones(_SIDE * _SIDE, np.float32), iterations=1, samples=2)

    @classmethod
    def load(cls, path: str | os.PathLike, **kw: Any) -> MotionService:
        """The service for a saved model (``report/models/vae.npz``)."""
        return cls(Path(path), **kw)

    def info(self) -> dict:
        """What the page needs to know about the model and the arm."""
        cfg = self.model.config
        seg = self.arm.chain.segments
        return {
            "model": Path(self.model_path).name if self.model_path else None,
            "latent_dim": int(cfg["latent_dim"]),
            "image_hidden": list(cfg["image_hidden"]),
            "motion_hidden": list(cfg["motion_hidden"]),
            "assoc_weight": float(cfg["assoc_weight"]),
            "image_side": _SIDE,
            "n_steps": int(self.features.n_steps),
            "n_basis": int(self.features.n_basis),
            "dt": self.dt,
            "duration_s": self.dt * int(self.features.n_steps),
            "joints": list(self.arm.joint_names),
            "links": ["base", *[s.child for s in seg], "pen tip"],
            "lower": self.arm.lower.tolist(),
            "upper": self.arm.upper.tolist(),
            "cem_limits": {k: list(v) for k, v in CEM_LIMITS.items()},
            "cem_defaults": {"iterations": 20, "samples": 20, "seed": 0},
        }

    def _motion_dict(self, res: MotionFromImage, x: np.ndarray, csv: bool) -> tuple[dict, float]:
        t0 = time.perf_counter()
        q = res.q[0]
        out = {
            "image": x,
            "q": q,
            "path": res.path[0],
            "links": self.arm.link_positions(q),
            "dt": self.dt,
            "duration_s": self.dt * q.shape[0],
        }
        t1 = time.perf_counter()
        if csv:
            out["csv"] = {"joints": res.csv(0, "joints"), "path": res.csv(0, "path")}
        return out, t1 - t0

    def motion(self, data: bytes | bytearray | memoryview, *, csv: bool = False) -> dict:
        """Image bytes -> {image (784,), q (T, 7), path (T, 3), links (T, S + 2, 3), dt, timings_ms}."""
        from ..pipeline import image_to_motion

        t0 = time.perf_counter()
        x = image_from_upload(data)
        t1 = time.perf_counter()
        # eq. (6), then the ink tracing: the app's latency budget (benchmarks/bench_serve.py) has no room
        # for ink matching
        res = image_to_motion(
            x[None],
            self.model,
            features=self.features,
            arm=self.arm,
            ink_match=0,
            trace=TRACE_ITERATIONS,
            ilqr_iterations=APP_ILQR_ITERATIONS,
            threads=self.threads,
        )
        t2 = time.perf_counter()
        out, links_s = self._motion_dict(res, x, csv)
        t3 = time.perf_counter()
        out["timings_ms"] = {
            "preprocess": _ms(t0, t1),
            "motion": _ms(t1, t2),
            "links": round(1000 * links_s, 4),
            "total": _ms(t0, t3),
        }
        return out

    def complete(
        self,
        data: bytes | bytearray | memoryview,
        mask: ArrayLike,
        *,
        iterations: int = 20,
        samples: int = 20,
        seed: int = 0,
        csv: bool = False,
    ) -> dict:
        """Image bytes + mask of the 28x28 input -> the CEM completion and its motion.

        The hidden pixels are cleared (as ``assocvae infer --occluded-mask``
        does) and completed by CEM (``iterations`` x ``samples``, ``seed``);
        the result adds ``occluded``, ``mask``, ``recovered`` (784,),
        ``iteration_images`` (iterations, 784), ``cost_history`` and the
        motion of the completion to what :meth:`motion` returns.
        """
        from ..pipeline import image_to_motion

        lo, hi = CEM_LIMITS["iterations"]
        iterations = check_int(iterations, "iterations", min_value=lo, max_value=hi)
        lo, hi = CEM_LIMITS["samples"]
        samples = check_int(samples, "samples", min_value=lo, max_value=hi)
        seed = check_int(seed, "seed", min_value=0, max_value=2**32 - 1)
        m = parse_mask(mask)
        t0 = time.perf_counter()
        x = image_from_upload(data)
        t1 = time.perf_counter()
        occluded = x * m
        res = image_to_motion(
            occluded[None],
            self.model,
            features=self.features,
            arm=self.arm,
            masks=m[None],
            cem_iterations=iterations,
            cem_samples=samples,
            ink_match=0,
            trace=TRACE_ITERATIONS,
            ilqr_iterations=APP_ILQR_ITERATIONS,
            seed=seed,
            threads=self.threads,
        )
        t2 = time.perf_counter()
        assert res.completions is not None  # masks were given
        c = res.completions[0]
        out, links_s = self._motion_dict(res, x, csv)
        out.update(
            occluded=occluded,
            mask=m,
            recovered=res.images[0],
            iteration_images=np.ascontiguousarray(c.iteration_images.reshape(c.iterations_run, -1)),
            cost_history=c.cost_history,
            iterations_run=c.iterations_run,
            cost=c.cost,
        )
        t3 = time.perf_counter()
        out["timings_ms"] = {
            "preprocess": _ms(t0, t1),
            "completion_and_motion": _ms(t1, t2),
            "links": round(1000 * links_s, 4),
            "total": _ms(t0, t3),
        }
        return out
