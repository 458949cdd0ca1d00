"""What ``assocvae simulate`` writes: scores, the planned-vs-executed figure, the video of the arm writing."""

from __future__ import annotations

import io
import json
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write
from ..robot.plane import WritingPlane
from ..robot.robots import arm_record
from .execute import Execution, WritingSimulator, _letter_coords, ink_strokes, render_ink

__all__ = ["SimulatedLetter", "score_execution", "paths_figure", "render_video", "simulate_letters", "NoRenderer"]


class NoRenderer(RuntimeError):
    """MuJoCo's offscreen renderer could not start (no OpenGL library loads)."""


@dataclass
class SimulatedLetter:
    """One executed letter: the execution, the ink image and its scores."""

    name: str
    execution: Execution
    input_image: np.ndarray | None  # (784,) what the motion was derived from (or paired with)
    ink_image: np.ndarray  # (784,) the ink, training renderer
    plan_image: np.ndarray  # (784,) the plan's pen path, training renderer
    scores: dict
    files: list = field(default_factory=list)


def score_execution(
    execution: Execution,
    input_image: np.ndarray | None = None,
    *,
    label: str | None = None,
    classifier: Any = None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Ink image, plan image and scores of one execution.

    Scores (``experiments``' metrics): ``ink_iou_input`` (ink vs the input
    image) and ``plan_iou_input`` (the plan's pen path rendered the same way:
    the ceiling a perfect execution reaches), ``ink_iou_plan``,
    ``ink_shape_error_mm`` (Chamfer distance of the ink from the reference pen
    path in the writing plane); with a ``classifier`` (the letter reader,
    :class:`~assocvae.reader.LetterReader`, or a
    :class:`~assocvae.experiments.LetterClassifier`): the class (glyph) it
    gives the ink, the plan and the input, and ``coherent`` (the ink's class
    is ``label``'s, or without a label the input's class).
    """
    from ..experiments import ink_iou, shape_error_mm
    from ..pen_paths import render_paths

    strokes = ink_strokes(execution)
    plane = execution.spec.letter_plane
    ink_img = render_ink(strokes, plane=plane)
    plan_img = np.asarray(render_paths(execution.plan_path[None], plane=plane), dtype=np.float32).reshape(-1)
    scores: dict[str, Any] = dict(execution.metrics())
    scores["ink_strokes"] = len(strokes)
    scores["ink_iou_plan"] = float(ink_iou(ink_img[None], plan_img[None])[0])
    pts = execution.ink_points()
    ref = execution.pen_ref[execution.motion][::5]  # the reference pen path (through the plan's samples), every 5 ms
    scores["ink_shape_error_mm"] = float(shape_error_mm(pts[None], ref[None])[0]) if len(pts) else float("nan")
    if input_image is not None:
        x = np.asarray(input_image, dtype=np.float32).reshape(1, -1)
        scores["ink_iou_input"] = float(ink_iou(ink_img[None], x)[0])
        scores["plan_iou_input"] = float(ink_iou(plan_img[None], x)[0])
    if classifier is not None:
        batch = [ink_img, plan_img] + (
            [np.asarray(input_image, dtype=np.float32).reshape(-1)] if input_image is not None else []
        )
        pred = [str(p) for p in classifier.predict(np.stack(batch))]
        scores["class_ink"], scores["class_plan"] = pred[0], pred[1]
        if input_image is not None:
            scores["class_input"] = pred[2]
        target = label if label is not None else scores.get("class_input")
        if target is not None:
            scores["label"] = str(target) if label is not None else None
            if hasattr(classifier, "glyph"):  # a reader of glyphs (assocvae.reader): already case-folded
                want = str(classifier.glyph([str(target)])[0]) if label is not None else str(target)
                scores["coherent"] = scores["coherent_case_folded"] = bool(pred[0] == want)
            else:
                scores["coherent"] = bool(pred[0] == str(target))
                scores["coherent_case_folded"] = bool(pred[0].lower() == str(target).lower())
    return ink_img, plan_img, scores


def _mm_plane(p: np.ndarray, plane: WritingPlane) -> np.ndarray:
    """Base-frame points -> letter orientation in mm (u right, v up) on ``plane``, as the letter reads."""
    return _letter_coords(p, plane) * (1000.0 * plane.scale)


def paths_figure(letter: SimulatedLetter) -> Any:
    """Planned vs executed: pen path in the plane, tracking errors, torques against the limits, images."""
    from ..plots import _plt

    plt = _plt()
    ex = letter.execution
    m = ex.motion
    fig = plt.figure(figsize=(15, 8.2))
    gs = fig.add_gridspec(2, 4, height_ratios=[1.25, 1])
    ax = fig.add_subplot(gs[0, :2])
    plane = ex.spec.letter_plane
    plan = _mm_plane(ex.plan_path, plane)
    exe = _mm_plane(ex.pen[m], plane)
    ax.plot(plan[:, 0], plan[:, 1], "o-", ms=2.5, lw=1.0, color="tab:blue", label="plan (FK of the joint samples)")
    ax.plot(exe[:, 0], exe[:, 1], "-", lw=0.8, color="tab:orange", label="executed pen tip (1 kHz)")
    for k, s in enumerate(ink_strokes(ex)):
        inkp = _mm_plane(s, plane)
        ax.plot(inkp[:, 0], inkp[:, 1], "-", lw=3.0, alpha=0.35, color="k", label="ink" if k == 0 else None)
    ax.set_aspect("equal")
    ax.set_xlabel("letter u [mm]")
    ax.set_ylabel("letter v [mm]")
    sc = letter.scores
    ax.set_title(
        f"{letter.name}: pen error mean {sc['pen_error_mean_mm']:.3f} mm "
        f"(in plane {sc['pen_error_plane_mean_mm']:.3f}), max {sc['pen_error_max_mm']:.3f} mm; "
        f"ink {100 * sc['contact_fraction']:.0f} % of the time"
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)

    t = ex.t[m]
    ax2 = fig.add_subplot(gs[0, 2])
    ax2.plot(t, ex.pen_error_mm(), label="3-D")
    ax2.plot(t, ex.pen_error_mm(plane=True), label="in plane")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("pen-tip error [mm]")
    ax2.legend(fontsize=8)
    ax2b = ax2.twinx()
    ax2b.plot(t, ex.force[m], color="0.6", lw=0.7)
    ax2b.set_ylabel("pen force [N] (grey)")
    ax2.set_title("pen tip vs plan")

    ax3 = fig.add_subplot(gs[0, 3])
    je = 1000.0 * ex.joint_error()
    for j, name in enumerate(ex.joint_names):
        ax3.plot(t, je[:, j], lw=0.8, label=name.replace("right_", ""))
    ax3.set_xlabel("t [s]")
    ax3.set_ylabel("q - q_ref [mrad]")
    ax3.legend(fontsize=7, ncol=2)
    ax3.set_title("joint tracking error")

    ax4 = fig.add_subplot(gs[1, :2])
    eff = ex.limits.effort
    ratio = np.abs(ex.tau[m]) / np.where(np.isfinite(eff), eff, np.inf)[None]
    for j, name in enumerate(ex.joint_names):
        ax4.plot(t, ratio[:, j], lw=0.8, label=name.replace("right_", ""))
    ax4.axhline(1.0, color="r", ls="--", lw=1)
    ax4.set_xlabel("t [s]")
    ax4.set_ylabel("|tau| / URDF effort limit")
    ax4.set_title("commanded torque against the limits (the motors clamp at 1)")
    ax4.legend(fontsize=7, ncol=4)

    imgs = [("input", letter.input_image), ("plan, rendered", letter.plan_image), ("ink, rendered", letter.ink_image)]
    imgs = [(n, im) for n, im in imgs if im is not None]
    sub = gs[1, 2:].subgridspec(1, len(imgs))
    for k, (n, im) in enumerate(imgs):
        a = fig.add_subplot(sub[0, k])
        a.imshow(np.asarray(im).reshape(28, 28), cmap="gray_r", vmin=0, vmax=1)
        if n.startswith("ink") and "ink_iou_input" in sc:
            n += f"\nIoU with input {sc['ink_iou_input']:.3f}"
        if n.startswith("ink") and "class_ink" in sc:
            n += f", class {sc['class_ink']!r}"
        if n.startswith("plan") and "plan_iou_input" in sc:
            n += f"\nIoU with input {sc['plan_iou_input']:.3f}"
        a.set_title(n, fontsize=9)
        a.axis("off")
    fig.tight_layout()
    return fig


def render_video(
    sim: WritingSimulator,
    execution: Execution,
    path: str | os.PathLike,
    *,
    fps: float = 25.0,
    slowdown: float = 2.0,
    width: int = 480,
    height: int = 360,
    camera: str | None = None,
) -> Path:
    """A GIF of the arm writing (MuJoCo's offscreen renderer), the ink drawn on the paper as it is laid.

    ``camera``: a camera of the model (``side``, ``front``, ``top``), or
    ``None``: a free camera on the letter from the robot's right, 45 degrees down.
    Raises :class:`NoRenderer` when no OpenGL context can be made (MuJoCo's
    ``MUJOCO_GL``: ``egl`` by default here, or ``osmesa``).
    """
    from PIL import Image

    mj = sim._mj
    try:
        renderer = mj.Renderer(sim.model, height=height, width=width, max_geom=4000)
    except Exception as exc:  # the GL backends raise various errors when no library loads
        raise NoRenderer(
            f"MuJoCo's offscreen renderer did not start (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: "
            f"{type(exc).__name__}: {exc}); install Debian's libegl1 (EGL) or libosmesa6 and set MUJOCO_GL=osmesa"
        ) from None
    d = mj.MjData(sim.model)
    ex = execution
    if camera is None:
        view = mj.MjvCamera()
        view.lookat[:] = ex.plan_path.mean(axis=0)
        view.distance, view.azimuth, view.elevation = 0.36, 90.0, -45.0
    else:
        view = camera
    step = max(1, int(round(sim.controller.rate / (fps * slowdown))))
    frames = []
    ink_idx = np.flatnonzero(ex.touching & ex.motion)
    try:
        for k in range(0, ex.t.size, step):
            d.qpos[:] = ex.q[k]
            mj.mj_forward(sim.model, d)
            renderer.update_scene(d, camera=view)
            scn = renderer.scene
            laid = ink_idx[ink_idx <= k][::4]
            for a, b in zip(laid[:-1], laid[1:]):
                if scn.ngeom >= scn.maxgeom or b - a > 8:  # a pen lift: no line across it
                    continue
                g = scn.geoms[scn.ngeom]
                mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                np.array([0.05, 0.05, 0.3, 1.0], dtype=np.float32))  # fmt: skip
                p0, p1 = ex.ink[a].copy(), ex.ink[b].copy()
                p0[2] += 0.0002
                p1[2] += 0.0002
                mj.mjv_connector(g, mj.mjtGeom.mjGEOM_CAPSULE, 0.0012, p0, p1)
                scn.ngeom += 1
            frames.append(Image.fromarray(renderer.render()))
    finally:
        renderer.close()
    duration = int(round(1000.0 / fps))
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=duration, loop=0)

    def write(f: Any) -> None:
        f.write(buf.getvalue())

    return atomic_write(path, write)


def simulate_letters(
    q_plans: np.ndarray,
    out: str | os.PathLike,
    *,
    names: Sequence[str],
    input_images: np.ndarray | None = None,
    labels: Sequence[str | None] | None = None,
    classifier: Any = None,
    sim: WritingSimulator | None = None,
    dt: float = 0.01,
    video: bool = True,
    log: Any = print,
) -> tuple[list[SimulatedLetter], dict]:
    """Execute each plan ``q_plans (N, T, n)`` and write, per letter ``<name>``:

    ``<name>_ink.png`` (the ink, 28x28, training renderer), ``<name>_paths.png``
    (planned vs executed), ``<name>_writing.gif`` (the arm writing; skipped,
    with the reason in ``summary.json``, where no OpenGL loads),
    ``<name>_sim.npz`` (every simulated array), and ``summary.json`` (all
    scores). Returns the letters and the summary.
    """
    from ..plots import _plt, save_figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sim = sim if sim is not None else WritingSimulator()
    labels = list(labels) if labels is not None else [None] * len(names)
    letters: list[SimulatedLetter] = []
    video_note = None
    for i, name in enumerate(names):
        ex = sim.execute(q_plans[i], dt)
        x = None if input_images is None else np.asarray(input_images[i], dtype=np.float32).reshape(-1)
        ink_img, plan_img, scores = score_execution(ex, x, label=labels[i], classifier=classifier)
        letter = SimulatedLetter(name, ex, x, ink_img, plan_img, scores)
        plt = _plt()
        fig = plt.figure(figsize=(2, 2))
        axi = fig.add_axes([0, 0, 1, 1])
        axi.imshow(ink_img.reshape(28, 28), cmap="gray_r", vmin=0, vmax=1)
        axi.axis("off")
        letter.files.append(save_figure(fig, out / f"{name}_ink.png", dpi=56))
        letter.files.append(save_figure(paths_figure(letter), out / f"{name}_paths.png", dpi=100))
        letter.files.append(ex.save(out / f"{name}_sim.npz"))
        if video and video_note is None:
            try:
                letter.files.append(render_video(sim, ex, out / f"{name}_writing.gif"))
            except NoRenderer as exc:
                video_note = f"no video: {exc}"
                log(f"[simulate] {video_note}")
        letters.append(letter)
        s = letter.scores
        iou = (
            f", ink IoU with the input {s['ink_iou_input']:.3f} (plan {s['plan_iou_input']:.3f})"
            if "ink_iou_input" in s
            else ""
        )
        coh = (
            f", classifier: ink {s['class_ink']!r}" + (f" coherent={s['coherent']}" if "coherent" in s else "")
            if "class_ink" in s
            else ""
        )
        log(
            f"[simulate] {name}: pen error mean {s['pen_error_mean_mm']:.3f} mm (max {s['pen_error_max_mm']:.3f}), "
            f"joint error max {1000 * max(s['joint_error_max_rad']):.2f} mrad, peak torque/limit "
            f"{max(s['peak_torque_over_limit']):.2f}, ink {100 * s['contact_fraction']:.0f} % of the motion{iou}{coh}, "
            f"{s['real_time_factor']:.0f}x real time"
        )

    def mean(key: str) -> float | None:
        vals = [lt.scores[key] for lt in letters if key in lt.scores and lt.scores[key] is not None]
        return float(np.mean(vals)) if vals else None

    summary = {
        "letters": {lt.name: lt.scores for lt in letters},
        "mean": {
            k: mean(k)
            for k in (
                "pen_error_mean_mm",
                "pen_error_max_mm",
                "pen_error_plane_mean_mm",
                "ink_iou_input",
                "plan_iou_input",
                "ink_iou_plan",
                "ink_shape_error_mm",
                "contact_fraction",
                "real_time_factor",
            )
        },
        "coherence": mean("coherent"),
        "video": video_note or ("written" if video else "not requested (--no-video)"),
        "robot": arm_record(sim.arm),
        "scene": asdict(letters[0].execution.spec) if letters else {},
        "controller": letters[0].execution.controller.__dict__ if letters else {},
    }
    text = json.dumps(summary, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))

    def write(f: Any) -> None:
        f.write(text.encode())

    atomic_write(out / "summary.json", write)
    return letters, summary
