"""Image -> motion: the package's inference (eq. 6, CEM completion, ink matching, ink tracing).

:func:`image_to_motion` is what ``assocvae infer``, ``assocvae serve`` and
``assocvae simulate`` run; :class:`MotionFromImage` holds its result.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import ArrayLike

from .._io import atomic_write
from .._validate import as_array, check_choice, check_int
from ..inkmatch import DEFAULT_ITERATIONS as INK_MATCH_ITERATIONS
from ..inkmatch import InkMatch, match_ink
from ..skill import _skill_arm, load_skill
from .follow import DEFAULT_ILQR_ITERATIONS, InkTrace, follow_ink
from .follow import DEFAULT_ITERATIONS as TRACE_ITERATIONS

if TYPE_CHECKING:
    from ..motion import BasisFeatures
    from ..robot import Arm
    from ..vae import AssociativeVAE

__all__ = ["MotionFromImage", "image_to_motion", "TRACE_ITERATIONS"]


@dataclass
class MotionFromImage:
    """Motions derived from images: basis weights, joint trajectories, pen paths.

    ``images`` are the 28x28 inputs actually used (after preprocessing and, with
    a mask, CEM completion).
    """

    images: np.ndarray  # (N, 784)
    xm: np.ndarray  # (N, 147)
    q: np.ndarray  # (N, T, 7) joint angles [rad]
    path: np.ndarray  # (N, T, 3) pen tip [m] in the base frame
    completions: list | None = None
    ink: InkMatch | None = None  # the ink matching's outcome (costs before and after), when it ran
    traced: InkTrace | None = None  # the ink tracing's outcome (fallbacks, costs, tracking), when it ran

    def csv(self, i: int, kind: str) -> str:
        """The text :meth:`save` writes for motion ``i``.

        ``kind="joints"``: ``<name>_joints.csv`` (phase, q0..q6); ``"path"``: ``<name>_path.csv`` (x, y, z).
        """
        import io

        check_choice(kind, "kind", ("joints", "path"))
        i = check_int(i, "i", min_value=0, max_value=len(self.xm) - 1)
        if kind == "joints":
            T = self.q.shape[1]
            arr = np.column_stack([np.linspace(0.0, 1.0, T), self.q[i]])
            header = "phase," + ",".join(f"q{j}" for j in range(self.q.shape[2]))
        else:
            arr, header = self.path[i], "x,y,z"
        buf = io.StringIO()
        np.savetxt(buf, arr, delimiter=",", header=header, comments="", fmt="%.9g")
        return buf.getvalue()

    def save(self, folder: str | os.PathLike, names: Sequence[str] | None = None, *, plot: bool = True) -> list[Path]:
        """Write ``<name>_joints.csv``, ``<name>_joints.npy``, ``<name>_path.csv`` (and a plot) per image."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        names = list(names) if names is not None else [f"image{i:03d}" for i in range(len(self.xm))]
        if len(names) != len(self.xm):
            raise ValueError(f"names: {len(names)} names for {len(self.xm)} motions")
        written: list[Path] = []
        for i, name in enumerate(names):
            # mypy cannot type a lambda with a default argument (python/mypy#15459): hence the ignores
            written.append(
                atomic_write(folder / f"{name}_joints.csv", lambda f, i=i: f.write(self.csv(i, "joints").encode()))  # type: ignore[misc]
            )
            written.append(atomic_write(folder / f"{name}_joints.npy", lambda f, a=self.q[i]: np.save(f, a)))  # type: ignore[misc]
            written.append(
                atomic_write(folder / f"{name}_path.csv", lambda f, i=i: f.write(self.csv(i, "path").encode()))  # type: ignore[misc]
            )
            if plot:
                from .. import plots

                fig = plots.motion_from_images_figure(
                    self.images[i : i + 1], {"associative VAE": self.path[i : i + 1]}, titles=[name]
                )
                written.append(plots.save_figure(fig, folder / f"{name}_motion.png"))
        return written


def image_to_motion(
    images: ArrayLike | str | os.PathLike | Sequence[str | os.PathLike],
    model: AssociativeVAE | str | os.PathLike,
    *,
    features: BasisFeatures | None = None,
    arm: Arm | None = None,
    masks: ArrayLike | None = None,
    preprocess: bool | None = None,
    n_samples: int = 0,
    cem_iterations: int = 20,
    cem_samples: int = 20,
    ink_match: int = INK_MATCH_ITERATIONS,
    trace: int | None = None,
    ilqr_iterations: int | None = None,
    seed: int = 0,
    threads: int = 0,
) -> MotionFromImage:
    """Derive the arm motion from letter images with a trained model (eq. 6).

    ``images``: file paths (PNG/JPEG photos or scans: thresholded, cropped to
    the ink, reduced to 28x28 like the training images), or arrays
    (N, 784) / (N, 28, 28) already in the training representation, or raw
    pictures (H, W) with ``preprocess=True``. ``model``: an
    :class:`~assocvae.vae.AssociativeVAE` or the path of a model saved by
    ``assocvae run`` / :func:`save_skill`. ``arm``: the arm that writes
    (default: the one the model was trained for; a saved model or one whose
    ``meta`` records another arm is refused with
    :class:`assocvae.robot.ArmMismatchError`). ``masks`` (same shape as the
    images, 1 = visible): complete the hidden pixels by the cross-entropy
    method (eq. 8) before deriving the motion. ``ink_match`` > 0: then
    search that many iterations for the latent whose motion's written ink
    matches the (visible) image (:func:`assocvae.inkmatch.match_ink`); 0
    decodes the latent as eq. (6) does (``n_samples`` draws averaged; with
    ``ink_match`` > 0 ``n_samples`` must be 0). ``trace`` > 0 (the default
    with ``ink_match`` > 0: :data:`~assocvae.inference.follow.DEFAULT_ITERATIONS`)
    then moves that motion's pen path onto the (visible) ink of the image and
    has the arm write it (IK + iLQR, :func:`assocvae.inference.follow.follow_ink`):
    the model supplies the start, direction, order and timing, the image the
    shape. ``ink_match=0`` with ``trace`` unset is the paper's eq. (6) as it is.
    ``ilqr_iterations``: iLQR's iterations when the arm writes the traced path
    (None: :data:`~assocvae.inference.follow.DEFAULT_ILQR_ITERATIONS`).
    """
    ink_match = check_int(ink_match, "ink_match", min_value=0, max_value=1000)
    trace = (TRACE_ITERATIONS if ink_match > 0 else 0) if trace is None else trace
    trace = check_int(trace, "trace", min_value=0, max_value=10000)
    if ink_match > 0 and n_samples:
        raise ValueError("n_samples: averaging decoded draws (n_samples > 0) needs ink_match=0")
    from ..imageio import load_letter_images, preprocess_image
    from ..motion import BasisFeatures
    from ..robot import Arm

    if arm is not None and not isinstance(arm, Arm):
        raise TypeError(f"arm: expected an assocvae.robot.Arm, got {type(arm).__name__}")
    if isinstance(model, (str, os.PathLike)):
        model, f0, a0 = load_skill(model, arm)
        features = features or f0
        arm = arm or a0
    else:
        meta = dict(getattr(model, "meta", {}) or {})
        if "robot" in meta or "arm" in meta:  # a model that knows its arm (loaded, or given a record)
            arm = _skill_arm(meta, "the model", arm)
    features = features or BasisFeatures()
    arm = arm or Arm.baxter_right()
    if isinstance(images, (str, os.PathLike)) or (
        isinstance(images, (list, tuple)) and images and isinstance(images[0], (str, os.PathLike))
    ):
        x = load_letter_images(images)
    else:
        if images is None or isinstance(images, bytes):
            raise TypeError(f"images: expected an array or image paths, got {type(images).__name__}")
        try:
            arr = np.asarray(images)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"images: cannot be read as an array ({exc})") from None
        if arr.dtype.kind not in "iuf":
            raise TypeError(f"images: expected a real numeric array or image paths, got dtype {arr.dtype}")
        if preprocess or (preprocess is None and arr.ndim >= 2 and arr.shape[-1] not in (784, 28)):
            arr = arr[None] if arr.ndim == 2 else arr
            x = np.stack([preprocess_image(a) for a in arr])
        else:
            x = as_array(
                arr.reshape(-1, 784) if arr.ndim == 3 else arr,
                "images",
                dtype=np.float32,
                shape=(None, 784),
                min_value=0.0,
                max_value=1.0,
            )
    completions = None
    if masks is not None:
        from ..cem import complete_batch

        m = as_array(masks, "masks", dtype=np.float32, ndim=(1, 2, 3))
        m = m.reshape(1, -1) if m.ndim == 1 else m.reshape(m.shape[0], -1)
        if m.shape != x.shape:
            raise ValueError(f"masks: expected shape {x.shape} (one mask per image), got {m.shape}")
        completions = complete_batch(
            model,
            x,
            m,
            iterations=cem_iterations,
            samples=cem_samples,
            seed=seed,
            motion=ink_match == 0,  # ink matching derives its own
            threads=threads,
        )
        if ink_match == 0:
            xm = np.stack([cast(np.ndarray, c.motion) for c in completions])  # the VAE decodes motions
        visible = x
        x = np.stack([c.recovered for c in completions]).reshape(len(x), -1)
    elif ink_match == 0:
        xm = model.image_to_motion(x, n_samples=n_samples, seed=seed)
    ink = None
    if ink_match > 0:
        start = None if completions is None else np.stack([c.latent for c in completions])
        ink = match_ink(
            model,
            x if completions is None else visible,
            features,
            arm,
            masks=None if completions is None else m,
            start=start,
            iterations=ink_match,
            seed=seed,
            threads=threads,
        )
        xm = ink.motions
    traced = None
    if trace > 0:
        traced = follow_ink(
            x if completions is None else visible,
            xm,
            features,
            arm,
            masks=None if completions is None else m,
            iterations=trace,
            ilqr_iterations=DEFAULT_ILQR_ITERATIONS if ilqr_iterations is None else ilqr_iterations,
            threads=threads,
        )
        xm = traced.motions
    from ..pen_paths import motion_paths

    q = features.evaluate(xm, threads=threads)
    path = motion_paths(xm, features, arm, threads=threads)
    return MotionFromImage(images=x, xm=xm, q=q, path=path, completions=completions, ink=ink, traced=traced)
