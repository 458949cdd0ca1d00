"""The second arm (issue 17, part 3): the Franka Panda through the whole pipeline.

Default tier: the arm and its writing plane, the missing extra, the records
files keep of their arm, and a handful of Panda letters through ``assocvae
motions generate`` -> ``assocvae train`` (a few epochs) -> ``assocvae infer``
-> ``assocvae simulate`` with the refusal of the other arm at every step.
Slow tier: ``assocvae run --quick --robot panda`` and its saved models.
"""

from __future__ import annotations

import importlib.metadata
import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from assocvae import robot
from assocvae.cli import main
from assocvae.motions_gen import MotionPairs, generate_motions
from assocvae.pipeline import image_to_motion, load_skill, save_skill
from assocvae.robot import (
    BAXTER_PLANE,
    PANDA_PLANE,
    PANDA_TIP_OFFSET,
    Arm,
    ArmMismatchError,
    MissingRobotDataError,
    arm_for,
    arm_record,
    recorded_arm,
    writing_ik,
    writing_targets,
)


@pytest.fixture(scope="module")
def panda() -> Arm:
    try:
        return Arm.panda()
    except MissingRobotDataError as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def baxter() -> Arm:
    return Arm.baxter_right()


# ---------------------------------------------------------------------------- the arm and its plane
def test_panda_chain_tip_and_name(panda):
    assert panda.n_joints == 7 and panda.name == "panda"
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert (panda.base_link, panda.tip_link) == ("panda_link0", "panda_hand")
    assert panda.source is not None and Path(panda.source).name == "panda.urdf"
    assert Path(panda.source) == robot.panda_urdf()
    np.testing.assert_array_equal(panda.tip_translation, PANDA_TIP_OFFSET)
    # the pen is 103.4 mm along the hand's z axis
    bare = Arm.panda(tip_offset=None)
    q = panda.random_configurations(20, seed=1)
    p_hand, R_hand = bare.fk(q)
    np.testing.assert_allclose(panda.position(q), p_hand + R_hand[:, :, 2] * 0.1034, atol=1e-12)
    assert panda.fingerprint() != Arm.baxter_right().fingerprint()
    assert panda.fingerprint() == arm_for("panda").fingerprint()
    assert panda.writing_plane is PANDA_PLANE and Arm.baxter_right().writing_plane is BAXTER_PLANE
    # the fingers (prismatic joints) are lumped into the hand: 0.73 + 2 x 0.015 kg at the tip of the chain
    assert panda.chain.segments[-1].mass == pytest.approx(0.76)
    assert "Arm('panda'" in repr(panda)


def test_panda_arm_pickles_with_its_name_and_plane(panda):
    import pickle

    back = pickle.loads(pickle.dumps(panda))
    assert back.name == "panda" and back.writing_plane == PANDA_PLANE
    assert back.fingerprint() == panda.fingerprint()


def test_panda_writing_plane_is_in_its_workspace(panda):
    q0 = PANDA_PLANE.q0_array
    p, R = panda.fk(q0)
    np.testing.assert_allclose(p, PANDA_PLANE.origin, atol=1e-5)  # the seed writes at the letter origin
    np.testing.assert_allclose(R[:, 2], [0.0, 0.0, -1.0], atol=1e-4)  # the pen points down
    assert panda.within_limits(q0)
    # the whole letter square [-1.5, 1.5]^2 (9 x 9 cm) is reachable with the seed's orientation,
    # well inside the joint limits, on the plane z = 0.15 m
    g = np.linspace(-1.5, 1.5, 7)
    uv = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    q, rep = writing_ik(uv, panda)
    assert rep.ok, rep.summary()
    margin = np.minimum(q - panda.lower, panda.upper - q).min()
    assert margin > 0.5, margin
    np.testing.assert_allclose(panda.position(q)[:, 2], 0.15, atol=1e-6)
    span = np.ptp(panda.position(q)[:, :2], axis=0)
    np.testing.assert_allclose(span, [0.09, 0.09], atol=1e-6)


def test_baxter_plane_is_the_papers_byte_for_byte(baxter):
    """Baxter's plane keeps the old constants and arithmetic, so cached Baxter motions stay valid."""
    assert BAXTER_PLANE.origin == (0.844, -0.357, 0.257) and BAXTER_PLANE.scale == 0.03
    np.testing.assert_array_equal(BAXTER_PLANE.q0_array, robot.WRITING_Q0)
    uv = np.random.default_rng(0).uniform(-1.5, 1.5, size=(3, 50, 2))
    old = np.empty((3, 50, 3))
    old[..., 0] = -uv[..., 1] * robot.WRITING_SCALE + robot.WRITING_ORIGIN[0]
    old[..., 1] = -uv[..., 0] * robot.WRITING_SCALE + robot.WRITING_ORIGIN[1]
    old[..., 2] = robot.WRITING_ORIGIN[2]
    assert writing_targets(uv).tobytes() == old.tobytes()
    assert BAXTER_PLANE.targets(uv).tobytes() == old.tobytes()
    np.testing.assert_allclose(BAXTER_PLANE.letter_coordinates(old), uv, atol=1e-12)
    # the plane enters the motion settings only when it is not Baxter's (the settings' fingerprint is unchanged)
    from assocvae.motions_gen import _plan

    kw = dict(out=None, cost=None, options=None, basis="sigmoid", n_basis=20, chunk_size=8, threads=1)
    kw.update(max_mean_error_mm=None, max_max_error_mm=None)
    data = {"strokes": uv}
    assert "plane" not in _plan(data, arm=baxter, **kw).settings


def test_writing_plane_checks_its_values():
    with pytest.raises(ValueError, match="origin"):
        robot.WritingPlane("x", (0.0, 0.0), 0.03, (0.0,) * 7)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="scale"):
        robot.WritingPlane("x", (0.0, 0.0, 0.0), -1.0, (0.0,) * 7)
    with pytest.raises(ValueError, match="q0"):
        robot.WritingPlane("x", (0.0, 0.0, 0.0), 0.03, (float("nan"),) * 7)
    assert robot.WritingPlane.from_dict(PANDA_PLANE.to_dict()) == PANDA_PLANE
    with pytest.raises(ValueError, match="writing plane"):
        robot.WritingPlane.from_dict({"name": "x"})
    with pytest.raises(ValueError, match="unknown arm 'ur5'"):
        arm_for("ur5")
    with pytest.raises(TypeError, match="robot"):
        arm_for(3)  # type: ignore[arg-type]


def test_missing_example_robot_data_names_the_extra(monkeypatch, capsys, tmp_path):
    from assocvae.robot import arm as arm_mod
    from assocvae.robot import robots as robots_mod

    def no_dist(name: str) -> None:
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", no_dist)
    monkeypatch.setitem(sys.modules, "example_robot_data", None)  # the loaders' module is not importable either
    arm_mod._panda_chain.cache_clear()
    robots_mod._cached.cache_clear()
    try:
        with pytest.raises(MissingRobotDataError, match=r"assocvae\[panda\]"):
            Arm.panda()
        with pytest.raises(ImportError, match="example-robot-data"):
            arm_for("panda")
        hs = tmp_path / "set.npz"
        np.savez(hs, strokes=np.zeros((1, 10, 2)))
        assert main(["motions", "generate", str(hs), "--out", str(tmp_path / "p.npz"), "--robot", "panda"]) == 1
        assert "assocvae[panda]" in capsys.readouterr().err
        Arm.baxter_right()  # Baxter needs no extra
    finally:
        arm_mod._panda_chain.cache_clear()
        robots_mod._cached.cache_clear()


def test_records_and_legacy_files(panda, baxter):
    rec = arm_record(panda)
    assert rec["name"] == "panda" and rec["fingerprint"] == panda.fingerprint()
    assert rec["plane"] == PANDA_PLANE.to_dict()
    robot.check_arm(rec, panda, "x")
    with pytest.raises(ArmMismatchError) as e:
        robot.check_arm(rec, baxter, "model.npz")
    msg = str(e.value)
    assert "model.npz" in msg and "'panda'" in msg and "'baxter'" in msg
    assert panda.fingerprint() in msg and baxter.fingerprint() in msg
    # files from before arms were recorded: Baxter's
    for meta in ({}, None, {"arm": "baxter_right"}, {"arm": {"model": baxter.fingerprint(), "joints": []}}):
        assert recorded_arm(meta)["name"] == "baxter"
        assert recorded_arm(meta)["fingerprint"] == baxter.fingerprint()
    assert recorded_arm({"arm": {"model": "0123"}}) == {"name": "unnamed arm", "fingerprint": "0123"}
    # pairs files of before fingerprints describe the arm by its URDF and joints
    old = {"source": "/x/baxter_right_arm.urdf", "joints": baxter.joint_names, "tip": [0.0, 0.0, 0.0]}
    assert recorded_arm({"arm": old})["fingerprint"] == baxter.fingerprint()
    with pytest.raises(ValueError, match="only Baxter's right arm"):
        recorded_arm({"arm": dict(old, joints=panda.joint_names)})
    with pytest.raises(ValueError, match="only Baxter's right arm"):
        recorded_arm({"arm": dict(old, tip=[0.0, 0.0, 0.1])})
    with pytest.raises(ValueError, match="unknown arm 'ur5'"):
        recorded_arm({"arm": "ur5"})
    with pytest.raises(ValueError, match="arm record"):
        recorded_arm({"robot": {"name": 3}})
    # same name and fingerprint, another plane: refused too
    moved = Arm.panda()
    moved.writing_plane = robot.WritingPlane("panda", (0.5, 0.1, 0.1), 0.03, PANDA_PLANE.q0)
    with pytest.raises(ArmMismatchError, match="writing planes differ"):
        robot.check_arm(rec, moved, "x")


# ---------------------------------------------------------------------------- a handful of letters, end to end
@pytest.fixture(scope="module")
def panda_run(panda, tmp_path_factory) -> dict:
    """Panda letters through the commands: data prepare -> motions generate -> train -> infer."""
    out = tmp_path_factory.mktemp("panda")
    hs = out / "set.npz"
    assert main(["data", "prepare", "--out", str(hs), "--per-class", "4", "--classes", "0ao", "--threads", "1",
                 "--no-progress"]) == 0  # fmt: skip
    pairs = out / "pairs.npz"
    assert main(["motions", "generate", str(hs), "--out", str(pairs), "--robot", "panda", "--threads", "1",
                 "--no-progress"]) == 0  # fmt: skip
    model = out / "vae.npz"
    assert main(["train", str(pairs), "--out", str(model), "--robot", "panda", "--epochs", "3", "--latent-dim", "2",
                 "--threads", "1", "--val-fraction", "0", "--no-progress"]) == 0  # fmt: skip
    P = MotionPairs.load(pairs)
    images = []
    for i in range(2):
        path = out / f"letter{i}.png"
        cv2.imwrite(str(path), (255 * (1 - P.images[i].reshape(28, 28))).astype(np.uint8))
        images.append(str(path))
    return {"out": out, "set": hs, "pairs": pairs, "model": model, "images": images}


def test_panda_motions_are_the_panda_s(panda_run, panda):
    P = MotionPairs.load(panda_run["pairs"])
    assert len(P) == 12 and len(P.failed_index) == 0
    assert P.robot == arm_record(panda)
    assert P.meta["plane"] == PANDA_PLANE.to_dict()  # in the settings (and the fingerprint): another plane
    assert P.meta["arm"]["joints"] == panda.joint_names
    assert P.xm.shape == (12, 7 * 21) and P.q.shape == (12, 100, 7)
    # the pen paths are the Panda's forward kinematics of the joints, on its plane, along the targets
    np.testing.assert_allclose(panda.position(P.q.reshape(-1, 7)).reshape(P.path.shape), P.path, atol=1e-9)
    np.testing.assert_allclose(P.targets, PANDA_PLANE.targets(P.strokes), atol=1e-12)
    assert P.report["mean_error_mm"].max() < 0.05 and np.all(P.report["within_limits"])
    assert np.all(panda.within_limits(P.q.reshape(-1, 7)))
    # the joint torques the motions ask for stay inside the URDF's effort limits (87 / 12 N m)
    qdd = np.gradient(P.qd, 0.01, axis=1)
    tau = panda.inverse_dynamics(P.q.reshape(-1, 7), P.qd.reshape(-1, 7), qdd.reshape(-1, 7))
    assert np.all(np.abs(tau).max(axis=0) < [87, 87, 87, 87, 12, 12, 12])
    P.check_arm(panda)
    with pytest.raises(ArmMismatchError, match="'panda'.*'baxter'"):
        P.check_arm(Arm.baxter_right())
    # Baxter's generation of the same letters is another file: the settings differ
    B = generate_motions(panda_run["set"], threads=1, progress=False)
    assert B.meta["fingerprint"] != P.meta["fingerprint"] and "plane" not in B.meta
    assert B.robot["name"] == "baxter"


def test_train_records_the_arm_and_refuses_another_arms_pairs(panda_run, panda, tmp_path, capsys):
    model, features, arm = load_skill(panda_run["model"])
    assert arm is arm_for("panda") and model.meta["robot"] == arm_record(panda)
    assert model.meta["arm"] == "panda" and model.meta["basis"]["n_basis"] == 20
    assert features.n_basis == 20 and model.config["motion_dim"] == 147
    # a Panda pairs file is not Baxter's training data
    out = tmp_path / "b.npz"
    assert main(["train", str(panda_run["pairs"]), "--out", str(out), "--epochs", "1", "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "made for the arm 'panda'" in err and "not for the arm 'baxter'" in err and not out.exists()


def test_infer_with_the_panda_model(panda_run, panda, tmp_path, capsys):
    out = tmp_path / "motions"
    args = ["infer", *panda_run["images"], "--model", str(panda_run["model"]), "--out", str(out), "--no-plot"]
    assert main([*args, "--robot", "panda"]) == 0
    q = np.load(out / "letter0_joints.npy")
    path = np.loadtxt(out / "letter0_path.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(panda.position(q), path, atol=1e-6)
    assert np.all(np.abs(path.mean(axis=0) - PANDA_PLANE.origin) < 0.05)  # near the Panda's letter origin
    # the same through the API, the arm taken from the model
    m = image_to_motion(panda_run["images"][:1], panda_run["model"])
    np.testing.assert_allclose(m.q[0], q, atol=1e-6)
    # with Baxter (the default of --robot): refused, naming both arms
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "made for the arm 'panda'" in err and "not for the arm 'baxter'" in err
    with pytest.raises(ArmMismatchError):
        image_to_motion(panda_run["images"][:1], panda_run["model"], arm=Arm.baxter_right())
    with pytest.raises(ArmMismatchError):
        load_skill(panda_run["model"], "baxter")


def test_in_memory_models_and_saved_baselines_refuse_the_other_arm(panda_run, panda, baxter, tmp_path):
    from assocvae.baselines import ClassMeanOracle, NearestNeighbourBaseline, fit_paper_baselines

    P = MotionPairs.load(panda_run["pairs"])
    vae, features, _ = load_skill(panda_run["model"])
    with pytest.raises(ArmMismatchError):
        image_to_motion(P.images[:1], vae, arm=baxter)  # the loaded model carries its record
    # a Baxter model file saved by an older version (no record) is Baxter's
    old = tmp_path / "old.npz"
    vae.save(old, meta={"basis": features.to_config()})
    assert load_skill(old)[2].name == "baxter"
    with pytest.raises(ArmMismatchError, match="'baxter'.*'panda'"):
        load_skill(old, panda)
    save_skill(vae, tmp_path / "p.npz", basis=features.to_config(), arm="panda")
    assert load_skill(tmp_path / "p.npz")[2].name == "panda"
    # the GMM and trivial baselines
    gmm = fit_paper_baselines(P.images, P.xm, candidates_full=(1,), candidates_diag=(1,), threads=1, progress=False)
    bl = gmm["diag"]
    bl.save(tmp_path / "gmm.npz", arm=panda)
    back = type(bl).load(tmp_path / "gmm.npz", arm=panda)
    assert back.robot == arm_record(panda)
    np.testing.assert_allclose(back.predict(P.images[:2]), bl.predict(P.images[:2]))
    with pytest.raises(ArmMismatchError, match="gmm.npz"):
        type(bl).load(tmp_path / "gmm.npz", arm=baxter)
    nn = NearestNeighbourBaseline(1).fit(P.images, P.xm)
    nn.save(tmp_path / "nn.npz", arm=panda)
    with pytest.raises(ArmMismatchError):
        NearestNeighbourBaseline.load(tmp_path / "nn.npz", arm=baxter)
    cm = ClassMeanOracle().fit(P.xm, P.labels)
    cm.save(tmp_path / "cm.npz", arm=panda)
    assert ClassMeanOracle.load(tmp_path / "cm.npz", arm=panda).robot["name"] == "panda"
    with pytest.raises(ArmMismatchError):
        ClassMeanOracle.load(tmp_path / "cm.npz", arm=baxter)
    # a baseline saved without a record is Baxter's
    cm.robot = None
    cm.save(tmp_path / "cm_old.npz")
    assert ClassMeanOracle.load(tmp_path / "cm_old.npz", arm=baxter).robot["name"] == "baxter"
    with pytest.raises(ArmMismatchError):
        ClassMeanOracle.load(tmp_path / "cm_old.npz", arm=panda)


def test_simulate_panda_pairs_and_refusal(panda_run, tmp_path, capsys):
    pytest.importorskip("mujoco")
    out = tmp_path / "sim"
    base = ["simulate", "--pairs", str(panda_run["pairs"]), "--index", "0", "--out", str(out), "--no-video"]
    assert main([*base, "--robot", "panda"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robot"]["name"] == "panda" and summary["scene"]["plane_z"] == 0.15
    s = next(iter(summary["letters"].values()))
    assert s["pen_error_mean_mm"] < 1.0 and s["link_table_contact_steps"] == 0, s
    assert s["ink_iou_plan"] > 0.5, s
    capsys.readouterr()
    assert main(base) == 1  # Baxter (the default) refuses the Panda's motions
    err = capsys.readouterr().err
    assert "made for the arm 'panda'" in err and "not for the arm 'baxter'" in err
    assert main(["simulate", *panda_run["images"][:1], "--model", str(panda_run["model"]), "--out", str(out),
                 "--no-video"]) == 1  # fmt: skip
    assert "made for the arm 'panda'" in capsys.readouterr().err


# ---------------------------------------------------------------------------- slow: the main job on the Panda
@pytest.mark.slow
def test_run_quick_on_the_panda(panda, tmp_path):
    from assocvae.baselines import ClassMeanOracle, NearestNeighbourBaseline, PaperBaseline
    from assocvae.pipeline import RunConfig, run_main_job

    out = tmp_path / "report"
    res = run_main_job(RunConfig.quick(robot="panda", progress=False, threads=1), out)
    assert "Arm: **panda**" in res.report.read_text()
    assert res.motion_quality["failed"] == 0 and res.motion_quality["mean_tracking_error_mm"] < 0.05
    assert MotionPairs.load(out / "pairs.npz").robot["name"] == "panda"
    for name in ("vae", "vae_no_assoc"):
        assert load_skill(out / "models" / f"{name}.npz")[2].name == "panda"
        with pytest.raises(ArmMismatchError):
            load_skill(out / "models" / f"{name}.npz", "baxter")
    for f in ("gmm_full", "gmm_diag", "gmm_full_pca", "gmm_diag_pca"):
        assert PaperBaseline.load(out / "models" / f"{f}.npz", arm=panda).robot["name"] == "panda"
        with pytest.raises(ArmMismatchError):
            PaperBaseline.load(out / "models" / f"{f}.npz", arm=Arm.baxter_right())
    NearestNeighbourBaseline.load(out / "models" / "nearest_neighbour.npz", arm=panda)
    ClassMeanOracle.load(out / "models" / "class_mean.npz", arm=panda)
    scores = {s.name: s for s in res.scores[0]}
    assert scores["associative VAE"].shape_mm > 0 and np.isfinite(scores["associative VAE"].cartesian_mm)
