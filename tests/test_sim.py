"""The MuJoCo arm (issue 17): model vs assocvae.robot.Arm, execution, ink, the simulate command.

Skipped as a whole where MuJoCo is not installed (the optional extra ``sim``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from assocvae.sim import _mujoco

try:
    _mujoco.require()
except ImportError as exc:  # pragma: no cover - depends on the environment
    pytest.skip(
        f"MuJoCo not importable ({exc}); pip install '.[sim]' to run the simulation tests", allow_module_level=True
    )

from assocvae.robot import WRITING_Q0, Arm, MissingRobotDataError, arm_for, writing_ik  # noqa: E402
from assocvae.sim import (  # noqa: E402
    Controller,
    NoRenderer,
    SceneSpec,
    WritingSimulator,
    ink_strokes,
    reference_trajectory,
    render_ink,
    render_video,
    urdf_joint_limits,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm.baxter_right()


def _free(arm: Arm) -> WritingSimulator:
    """The arm with the table moved far away (nothing touches anything), without joint damping
    (MuJoCo's Euler integrator integrates damping implicitly, which changes a step's acceleration)."""
    return WritingSimulator(arm, SceneSpec.for_arm(arm, table_centre=(5.0, 5.0), damping=False))


@pytest.fixture(scope="module")
def free_sim(arm) -> WritingSimulator:
    return _free(arm)


@pytest.fixture(scope="module")
def sim(arm) -> WritingSimulator:
    return WritingSimulator(arm)


@pytest.fixture(scope="module", params=["baxter", "panda"])
def named_arm(request) -> Arm:
    """Each arm of --robot (the Panda skips where example-robot-data is not installed)."""
    try:
        return arm_for(request.param)
    except MissingRobotDataError as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def named_free_sim(named_arm) -> WritingSimulator:
    return _free(named_arm)


@pytest.fixture(scope="module")
def named_sim(named_arm) -> WritingSimulator:
    return WritingSimulator(named_arm)


def _stroke_plan(arm: Arm, T: int = 100) -> np.ndarray:
    """A straight 6 cm stroke along the letter's u axis, minimum-jerk timing, by IK (no iLQR)."""
    s = np.linspace(0.0, 1.0, T)
    s = 10 * s**3 - 15 * s**4 + 6 * s**5
    uv = np.stack([-1.0 + 2.0 * s, np.zeros(T)], axis=1)
    q, rep = writing_ik(uv, arm)
    assert rep.ok
    return q


def test_mass_matrix_fk_and_bias_agree_with_arm(named_arm, named_free_sim):
    """For each arm of --robot: MuJoCo's M(q), pen-tip pose and forward dynamics against Arm's, to 1e-6."""
    arm, free_sim = named_arm, named_free_sim
    rng = np.random.default_rng(0)
    for q in arm.random_configurations(25, seed=3):
        qd = rng.normal(size=arm.n_joints)
        M = free_sim.mass_matrix(q)
        np.testing.assert_allclose(M, arm.mass_matrix(q), rtol=0, atol=1e-6)
        p, R = free_sim.tool_pose(q)
        p0, R0 = arm.fk(q)
        np.testing.assert_allclose(p, p0, rtol=0, atol=1e-6)
        np.testing.assert_allclose(R, R0, rtol=0, atol=1e-6)
        # tau = M qdd + bias: MuJoCo's acceleration under Arm's inverse-dynamics torque is qdd
        qdd = rng.normal(size=arm.n_joints)
        tau = arm.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(free_sim.free_acceleration(q, qd, tau), qdd, rtol=0, atol=1e-6)


def test_free_arm_under_gravity_accelerates_as_both_models_say(named_arm, named_free_sim):
    arm, free_sim = named_arm, named_free_sim
    mj = free_sim._mj
    m, d = free_sim.model, free_sim.data
    for q in arm.random_configurations(5, seed=7, margin=0.3):
        expected = np.linalg.solve(arm.mass_matrix(q), -arm.gravity_torque(q))
        np.testing.assert_allclose(free_sim.free_acceleration(q, np.zeros(7), np.zeros(7)), expected, atol=1e-6)
        # and one simulated millisecond from rest, motors off: qd = qdd dt (Euler)
        mj.mj_resetData(m, d)
        d.qpos[:] = q
        mj.mj_step(m, d)
        assert d.ncon == 0
        np.testing.assert_allclose(d.qvel, expected * m.opt.timestep, rtol=1e-6, atol=1e-9)


def test_urdf_limits_and_model_settings(arm, sim):
    lim = urdf_joint_limits(arm)
    np.testing.assert_allclose(lim.effort, [50, 100, 50, 50, 15, 15, 15])
    np.testing.assert_allclose(lim.damping, 0.7)
    np.testing.assert_allclose(sim.model.actuator_ctrlrange[:, 1], lim.effort)
    np.testing.assert_allclose(sim.model.jnt_range[:, 0], arm.lower)
    np.testing.assert_allclose(sim.model.dof_armature, 0.0)
    assert sim.model.opt.timestep == pytest.approx(1e-3)
    sim._mj.mj_forward(sim.model, sim.data)
    top = sim.data.geom_xpos[sim.table_geom][2] + sim.model.geom_size[sim.table_geom][2]
    assert top == pytest.approx(sim.spec.table_top)
    assert "<mesh" not in sim.xml
    assert sim.model.geom_condim[sim.tip_geom] == 3
    assert WritingSimulator(arm, SceneSpec(friction=0.0)).model.geom_condim[sim.tip_geom] == 1
    with pytest.raises(ValueError, match="letter plane 'baxter' is not the arm's writing plane 'panda'"):
        try:
            panda = arm_for("panda")
        except MissingRobotDataError as exc:
            pytest.skip(str(exc))
        WritingSimulator(panda, SceneSpec())


def test_reference_trajectory_passes_through_the_plan_from_rest():
    rng = np.random.default_rng(1)
    q = np.cumsum(rng.normal(scale=0.01, size=(20, 3)), axis=0)
    t, qr, qdr, qddr = reference_trajectory(q, 0.01, 1000.0)
    assert t.size == 191 and t[-1] == pytest.approx(0.19)
    np.testing.assert_allclose(qr[::10], q, atol=1e-12)
    np.testing.assert_allclose(qdr[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(qddr[-1], 0.0, atol=1e-9)
    # velocity and acceleration are the derivatives of the position (central differences)
    scale = np.abs(qddr).max()
    np.testing.assert_allclose((qr[2:] - qr[:-2]) / 2e-3, qdr[1:-1], atol=1e-3 * scale)
    np.testing.assert_allclose((qdr[2:] - qdr[:-2]) / 2e-3, qddr[1:-1], atol=0.1 * scale)  # no jumps in qdd
    with pytest.raises(ValueError, match="at least 2 samples"):
        reference_trajectory(q[:1], 0.01)


def test_a_straight_stroke_is_tracked_and_leaves_a_straight_line_of_ink(named_arm, named_sim):
    """For each arm: a 6 cm stroke on its own writing plane, tracked, inked as a straight line."""
    arm, sim = named_arm, named_sim
    assert sim.spec.table_top == pytest.approx(arm.writing_plane.z - sim.spec.tip_radius + sim.spec.press_depth)
    q = _stroke_plan(arm)
    ex = sim.execute(q)
    m = ex.metrics()
    assert m["pen_error_mean_mm"] < 0.5, m
    assert m["pen_error_max_mm"] < 1.0, m
    assert max(m["joint_error_max_rad"]) < 5e-3, m
    assert m["contact_fraction"] > 0.98 and m["link_table_contact_steps"] == 0, m
    assert m["real_time_factor"] > 1.0
    strokes = ink_strokes(ex)
    assert len(strokes) == 1
    xy = 1000 * strokes[0][:, :2]
    centred = xy - xy.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    off_line = np.abs(centred @ vt[1])
    assert off_line.max() < 0.5, off_line.max()  # mm
    length = np.ptp(centred @ vt[0])
    assert length == pytest.approx(60.0, abs=1.0)  # u from -1 to 1 letter units of 3 cm
    # the stroke runs along the base frame's y axis (the letter's u axis, docs/design.md §5)
    assert abs(vt[0][1]) > 0.999
    from assocvae.experiments import render_paths

    img = render_ink(strokes, plane=arm.writing_plane)
    plan_img = render_paths(ex.plan_path[None], plane=arm.writing_plane)[0]
    assert img.shape == (784,) and img.sum() > 5
    assert np.abs(img - plan_img).max() < 0.2


def test_no_feedforward_tracks_worse(arm):
    q = _stroke_plan(arm)
    with_ff = WritingSimulator(arm).execute(q).metrics()
    without = WritingSimulator(arm, controller=Controller(feedforward=False)).execute(q).metrics()
    assert max(without["joint_error_max_rad"]) > 5 * max(with_ff["joint_error_max_rad"])


def test_bad_plans_are_refused(arm, sim):
    with pytest.raises(ValueError, match=r"expected shape \(T, 7\)"):
        sim.execute(np.zeros((10, 6)))
    bad = np.repeat(WRITING_Q0[None], 10, axis=0)
    bad[3, 3] = 10.0
    with pytest.raises(ValueError, match="outside the joint limits"):
        sim.execute(bad)
    with pytest.raises(ValueError, match="frequency"):
        Controller(frequency=500.0)


def test_video_of_a_short_motion(arm, sim, tmp_path):
    ex = WritingSimulator(arm, controller=Controller(settle=0.0)).execute(_stroke_plan(arm, T=6))
    try:
        path = render_video(sim, ex, tmp_path / "w.gif", fps=20, slowdown=1.0, width=96, height=72)
    except NoRenderer as exc:
        pytest.skip(f"no offscreen OpenGL here: {exc}")
    from PIL import Image

    with Image.open(path) as im:
        assert im.size == (96, 72) and im.n_frames >= 2


def _cli(*args: str, env: dict | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "assocvae", *args], capture_output=True, text=True, timeout=timeout, env=env
    )


@pytest.fixture(scope="module")
def pairs_file(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("simpairs")
    hw, pairs = folder / "hw.npz", folder / "pairs.npz"
    p = _cli("data", "prepare", "--per-class", "2", "--classes", "ac", "--out", str(hw), "--no-progress")
    assert p.returncode == 0, p.stderr
    p = _cli("motions", "generate", str(hw), "--out", str(pairs), "--no-progress", "--threads", "1")
    assert p.returncode == 0, p.stderr
    return pairs


def test_simulate_command_end_to_end_on_ilqr_motions(pairs_file, tmp_path):
    out = tmp_path / "sim"
    p = _cli("simulate", "--pairs", str(pairs_file), "--index", "0", "2", "--out", str(out), "--no-video")
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["letters"]) == 2
    for name, s in summary["letters"].items():
        assert (out / f"{name}_ink.png").is_file() and (out / f"{name}_paths.png").is_file()
        assert (out / f"{name}_sim.npz").is_file()
        assert s["pen_error_mean_mm"] < 1.0, s
        assert s["ink_iou_input"] > 0.8, s
        assert s["plan_iou_input"] > 0.95, s
        assert "class_ink" in s  # the classifier of the other writers' images
    assert summary["video"].startswith("not requested")
    assert "ink IoU with the input" in p.stdout


def test_simulate_command_refuses_bad_input(pairs_file, tmp_path):
    out = str(tmp_path / "o")
    p = _cli("simulate", "--pairs", str(tmp_path / "missing.npz"), "--index", "0", "--out", out)
    assert p.returncode == 1 and "file not found" in p.stderr and "missing.npz" in p.stderr
    p = _cli("simulate", "--pairs", str(pairs_file), "--index", "99", "--out", out)
    assert p.returncode == 1 and "--index: [99] out of range" in p.stderr
    p = _cli("simulate", "--pairs", str(pairs_file), "--out", out)
    assert p.returncode == 1 and "--index" in p.stderr
    p = _cli("simulate", "x.png", "--model", "m.npz", "--pairs", str(pairs_file), "--index", "0", "--out", out)
    assert p.returncode == 1 and "not both" in p.stderr
    p = _cli("simulate", str(tmp_path / "nope.png"), "--model", str(pairs_file), "--out", out)
    assert p.returncode == 1 and "image file not found" in p.stderr
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    p = _cli("simulate", "--pairs", str(bad), "--index", "0", "--out", out)
    assert p.returncode == 1 and "bad.npz" in p.stderr
    assert not Path(out).exists()


def test_simulate_says_so_when_no_gl_loads(pairs_file, tmp_path):
    env = dict(os.environ, MUJOCO_GL="disable")
    out = tmp_path / "sim"
    p = _cli("simulate", "--pairs", str(pairs_file), "--index", "1", "--out", str(out), "--settle", "0", env=env)
    assert p.returncode == 0, p.stderr
    assert "no video" in p.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["video"].startswith("no video")
    assert not list(out.glob("*.gif"))


@pytest.mark.slow
def test_simulate_command_on_images_with_a_trained_model(quick_report, tmp_path):
    import cv2
    from assocvae.motions_gen import MotionPairs

    P = MotionPairs.load(quick_report / "pairs.npz")
    paths = []
    for i in (0, len(P) - 1):
        path = tmp_path / f"letter{i}.png"
        cv2.imwrite(str(path), (255 * (1 - P.images[i].reshape(28, 28))).astype(np.uint8))
        paths.append(str(path))
    out = tmp_path / "sim"
    p = _cli("simulate", *paths, "--model", str(quick_report / "models" / "vae.npz"), "--out", str(out))
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["letters"]) == 2
    for s in summary["letters"].values():
        assert 0.0 <= s["ink_iou_input"] <= 1.0 and "class_ink" in s


# ---------------------------------------------------------------------- the second arm: the Panda's own settings
def test_panda_limits_and_scene_on_its_writing_plane():
    try:
        arm = Arm.panda()
    except MissingRobotDataError as exc:
        pytest.skip(str(exc))
    lim = urdf_joint_limits(arm)
    np.testing.assert_allclose(lim.effort, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(lim.velocity, [2.175] * 4 + [2.61] * 3)
    sim = WritingSimulator(arm)
    assert sim.spec.letter_plane is arm.writing_plane
    assert sim.spec.table_centre == (0.55, 0.0) and sim.spec.plane_z == 0.15
    assert "torso" not in sim.xml and "<mesh" not in sim.xml
    np.testing.assert_allclose(sim.model.actuator_ctrlrange[:, 1], lim.effort)
    np.testing.assert_allclose(sim.model.jnt_range[:, 1], arm.upper)
