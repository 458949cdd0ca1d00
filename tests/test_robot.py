"""Robot arm: URDF chains, kinematics and dynamics against Pinocchio and
finite differences, IK, writing-plane helpers, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from assocvae.robot import (
    WRITING_Q0,
    Arm,
    MissingRobotDataError,
    UnreachableTargetError,
    URDFError,
    baxter_right_urdf,
    writing_ik,
    writing_orientation,
    writing_targets,
)

H = 1e-6  # central-difference step


@pytest.fixture(scope="module")
def baxter() -> Arm:
    return Arm.baxter_right()


def _panda_urdf() -> Path:
    erd = pytest.importorskip("example_robot_data")
    path = Path(erd.getModelPath("panda_description/urdf/panda.urdf")) / "panda_description/urdf/panda.urdf"
    if not path.is_file():
        pytest.skip(f"Panda URDF not found at {path}")
    return path


def _rng_state(arm: Arm, n: int, seed: int):
    rng = np.random.default_rng(seed)
    q = arm.random_configurations(n, seed=seed)
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)


def _skew_inv(W):
    return np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]) / 2


def _central(f, q, h=H):
    cols = []
    for j in range(q.size):
        e = np.zeros_like(q)
        e[j] = h
        cols.append((f(q + e) - f(q - e)) / (2 * h))
    return np.stack(cols, axis=-1)


# ----------------------------------------------------------------------------- Pinocchio oracle
def _pin_compare(arm: Arm, urdf: Path, tip_frame: str, seed: int, n: int = 25):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(urdf))
    names = arm.joint_names
    idx_q = [model.joints[model.getJointId(nm)].idx_q for nm in names]
    idx_v = [model.joints[model.getJointId(nm)].idx_v for nm in names]
    assert all(model.joints[model.getJointId(nm)].nq == 1 for nm in names)
    data = model.createData()
    fid = model.getFrameId(tip_frame)
    Q, QD, QDD = _rng_state(arm, n, seed)
    P, R = arm.fk(Q)
    J = arm.jacobian(Q)
    M = arm.mass_matrix(Q)
    tau_g = arm.inverse_dynamics(Q, QD, QDD, gravity=True)
    tau_0 = arm.inverse_dynamics(Q, QD, QDD, gravity=False)
    Mu, dMu = arm.mass_times_derivative(Q, QDD)
    tau_d, dq, dqd = arm.inverse_dynamics_derivatives(Q, QD, QDD, gravity=True)
    g0 = model.gravity.copy()
    for i in range(n):
        q = pin.neutral(model)
        v = np.zeros(model.nv)
        a = np.zeros(model.nv)
        q[idx_q], v[idx_v], a[idx_v] = Q[i], QD[i], QDD[i]
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        T = data.oMf[fid]
        np.testing.assert_allclose(P[i], T.translation, atol=1e-9)
        np.testing.assert_allclose(R[i], T.rotation, atol=1e-9)
        Jp = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:, idx_v]
        np.testing.assert_allclose(J[i], Jp, atol=1e-9)
        Mp = pin.crba(model, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(M[i], Mp[np.ix_(idx_v, idx_v)], atol=1e-9)
        model.gravity = g0
        np.testing.assert_allclose(tau_g[i], pin.rnea(model, data, q, v, a)[idx_v], atol=1e-9)
        dq_p, dv_p, _ = pin.computeRNEADerivatives(model, data, q, v, a)
        np.testing.assert_allclose(tau_d[i], tau_g[i], atol=1e-12)
        np.testing.assert_allclose(dq[i], dq_p[np.ix_(idx_v, idx_v)], atol=1e-9)
        np.testing.assert_allclose(dqd[i], dv_p[np.ix_(idx_v, idx_v)], atol=1e-9)
        model.gravity = pin.Motion.Zero()
        np.testing.assert_allclose(tau_0[i], pin.rnea(model, data, q, v, a)[idx_v], atol=1e-9)
        z = np.zeros(model.nv)
        np.testing.assert_allclose(Mu[i], pin.rnea(model, data, q, z, a)[idx_v], atol=1e-9)
        dMu_p = pin.computeRNEADerivatives(model, data, q, z, a)[0]
        np.testing.assert_allclose(dMu[i], dMu_p[np.ix_(idx_v, idx_v)], atol=1e-9)
        model.gravity = g0


def _named_arm(name: str) -> tuple[Arm, Path, str]:
    """The arm of a ``--robot`` name, its URDF and the Pinocchio frame of its tool point."""
    if name == "panda":
        arm = _panda_arm()
        return arm, Path(arm.source or ""), "panda_hand_tcp"
    return Arm.baxter_right(), baxter_right_urdf(), "right_gripper"


def _panda_arm() -> Arm:
    try:
        return Arm.panda()
    except MissingRobotDataError as exc:
        pytest.skip(str(exc))


@pytest.mark.parametrize("robot,seed", [("baxter", 1), ("panda", 3)])
def test_named_arm_matches_pinocchio(robot, seed):
    """The arms of --robot against Pinocchio on the same URDF: FK of the tool point, Jacobian, M, RNEA
    and its derivatives (the Panda's tool point is the URDF's panda_hand_tcp frame)."""
    arm, urdf, frame = _named_arm(robot)
    assert arm.n_joints == 7 and arm.name == robot
    _pin_compare(arm, urdf, frame, seed=seed)


def test_baxter_shared_urdf_matches_pinocchio(baxter_urdf):
    arm = Arm.from_urdf(baxter_urdf, "base", "right_gripper")
    assert arm.joint_names == [
        "right_s0",
        "right_s1",
        "right_e0",
        "right_e1",
        "right_w0",
        "right_w1",
        "right_w2",
    ]
    _pin_compare(arm, baxter_urdf, "right_gripper", seed=2)


def test_panda_hand_chain_matches_pinocchio():
    urdf = _panda_urdf()
    arm = Arm.from_urdf(urdf, "panda_link0", "panda_hand")
    assert arm.n_joints == 7
    _pin_compare(arm, urdf, "panda_hand", seed=3)


def test_shipped_baxter_equals_shared_copy(baxter, baxter_urdf):
    other = Arm.from_urdf(baxter_urdf, "base", "right_gripper")
    q, _, u = _rng_state(baxter, 10, 4)
    np.testing.assert_array_equal(baxter.lower, other.lower)
    np.testing.assert_array_equal(baxter.upper, other.upper)
    np.testing.assert_allclose(baxter.fk(q)[0], other.fk(q)[0], atol=1e-14)
    np.testing.assert_allclose(baxter.mass_matrix(q), other.mass_matrix(q), atol=1e-13)
    np.testing.assert_allclose(baxter.moving_mass, other.moving_mass, rtol=1e-14)


def test_shipped_baxter_kinematics_match_example_robot_data(baxter):
    """Independent copy of the parameters: example-robot-data's Baxter (electric
    gripper, original tool length) has the same arm up to the wrist."""
    erd = pytest.importorskip("example_robot_data")
    path = Path(erd.getModelPath("baxter_description/urdf/baxter.urdf")) / "baxter_description/urdf/baxter.urdf"
    if not path.is_file():
        pytest.skip(f"Baxter URDF of example-robot-data not found at {path}")
    theirs = Arm.from_urdf(path, "base", "right_wrist")
    ours = Arm.from_urdf(baxter_right_urdf(), "base", "right_wrist")
    q = baxter.random_configurations(20, seed=15)
    np.testing.assert_allclose(theirs.fk(q)[0], ours.fk(q)[0], atol=1e-12)
    np.testing.assert_allclose(theirs.fk(q)[1], ours.fk(q)[1], atol=1e-12)
    np.testing.assert_array_equal(theirs.lower, ours.lower)
    np.testing.assert_array_equal(theirs.upper, ours.upper)
    assert Arm.from_urdf(path, "base", "right_gripper").n_joints == 7


# ----------------------------------------------------------------------------- derivatives
def test_jacobian_matches_finite_differences(baxter):
    for q in baxter.random_configurations(3, seed=5):
        J = baxter.jacobian(q)
        np.testing.assert_allclose(J[:3], _central(baxter.position, q), atol=1e-8)
        R = baxter.fk(q)[1]
        dR = _central(lambda x: baxter.fk(x)[1], q)  # (3, 3, n)
        omega = np.stack([_skew_inv(dR[..., j] @ R.T) for j in range(q.size)], axis=1)
        np.testing.assert_allclose(J[3:], omega, atol=1e-8)


def test_position_jacobian_derivative_matches_finite_differences(baxter):
    for q in baxter.random_configurations(3, seed=6):
        dJ = baxter.position_jacobian_derivative(q)
        np.testing.assert_allclose(dJ, _central(baxter.position_jacobian, q), atol=1e-8)
        # Symmetry of second derivatives: d2p/dq_k dq_j.
        np.testing.assert_allclose(dJ, np.swapaxes(dJ, 1, 2), atol=1e-12)


def test_mass_times_derivative_matches_finite_differences(baxter):
    q, _, u = _rng_state(baxter, 4, 7)
    Mu, D = baxter.mass_times_derivative(q, u)
    np.testing.assert_allclose(Mu, np.einsum("nij,nj->ni", baxter.mass_matrix(q), u), atol=1e-12)
    np.testing.assert_allclose(baxter.mass_times(q, u), Mu, atol=1e-13)
    # The analytic derivative against the independent dual-number one.
    Mu2, D2 = baxter.model.mass_times_derivative_dual(q, u, 0)
    np.testing.assert_allclose(Mu2, Mu, atol=1e-13)
    np.testing.assert_allclose(D2, D, atol=1e-12)
    for i in range(q.shape[0]):
        fd = _central(lambda x, ui=u[i]: baxter.mass_times(x, ui), q[i])
        np.testing.assert_allclose(D[i], fd, atol=1e-8)


def test_effort_terms_equal_the_separate_calls(baxter):
    q, _, u = _rng_state(baxter, 6, 16)
    p, J, M, Mu, D = baxter.effort_terms(q, u)
    np.testing.assert_allclose(p, baxter.position(q), atol=1e-15)
    np.testing.assert_allclose(J, baxter.jacobian(q), atol=1e-15)
    np.testing.assert_allclose(M, baxter.mass_matrix(q), atol=1e-14)
    Mu2, D2 = baxter.mass_times_derivative(q, u)
    np.testing.assert_allclose(Mu, Mu2, atol=1e-14)
    np.testing.assert_allclose(D, D2, atol=1e-14)
    single = baxter.effort_terms(q[2], u[2])
    np.testing.assert_array_equal(single[4], D[2])


def test_inverse_dynamics_derivatives_match_finite_differences(baxter):
    q, qd, qdd = _rng_state(baxter, 3, 8)
    for grav in (True, False):
        tau, dq, dqd = baxter.inverse_dynamics_derivatives(q, qd, qdd, gravity=grav)
        for i in range(3):
            v, a, g = qd[i], qdd[i], grav
            fq = _central(lambda x, v=v, a=a, g=g: baxter.inverse_dynamics(x, v, a, gravity=g), q[i])
            qi = q[i]
            fv = _central(lambda x, qi=qi, a=a, g=g: baxter.inverse_dynamics(qi, x, a, gravity=g), qd[i])
            np.testing.assert_allclose(dq[i], fq, atol=1e-7)
            np.testing.assert_allclose(dqd[i], fv, atol=1e-7)


def test_mass_matrix_is_the_qdd_derivative_and_positive_definite(baxter):
    q, qd, qdd = _rng_state(baxter, 5, 9)
    M = baxter.mass_matrix(q)
    np.testing.assert_allclose(M, np.swapaxes(M, 1, 2), atol=0)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # tau is affine in qdd with slope M.
    t1 = baxter.inverse_dynamics(q, qd, qdd)
    t0 = baxter.inverse_dynamics(q, qd, np.zeros_like(qdd))
    np.testing.assert_allclose(t1 - t0, np.einsum("nij,nj->ni", M, qdd), atol=1e-12)
    # Gravity torque: derivative of the potential energy m g z_com is checked via the shift.
    g = baxter.gravity_torque(q)
    np.testing.assert_allclose(g, baxter.inverse_dynamics(q, 0 * qd, 0 * qdd), atol=0)
    assert np.abs(g).max() > 1.0


def test_batch_single_and_threads_agree(baxter):
    q, qd, qdd = _rng_state(baxter, 33, 10)
    M1 = baxter.mass_matrix(q, threads=1)
    M2 = baxter.mass_matrix(q, threads=2)
    np.testing.assert_array_equal(M1, M2)
    np.testing.assert_array_equal(M1[7], baxter.mass_matrix(q[7]))
    D1 = baxter.mass_times_derivative(q, qdd, threads=1)[1]
    np.testing.assert_array_equal(D1, baxter.mass_times_derivative(q, qdd, threads=2)[1])
    np.testing.assert_array_equal(baxter.jacobian(q)[3], baxter.jacobian(q[3]))
    np.testing.assert_array_equal(baxter.inverse_dynamics(q, qd, qdd)[5], baxter.inverse_dynamics(q[5], qd[5], qdd[5]))


def test_tip_offset_moves_the_tool_point(baxter):
    off = np.array([0.01, -0.02, 0.05])
    arm = Arm.baxter_right(tip_offset=off)
    q = baxter.random_configurations(4, seed=11)
    p0, R0 = baxter.fk(q)
    p1, R1 = arm.fk(q)
    np.testing.assert_allclose(p1, p0 + R0 @ off, atol=1e-14)
    np.testing.assert_allclose(R1, R0, atol=0)
    T = np.eye(4)
    T[:3, 3] = off
    np.testing.assert_allclose(Arm.baxter_right(tip_offset=T).fk(q)[0], p1, atol=1e-15)
    c, sn = np.cos(0.4), np.sin(0.4)
    T[:3, :3] = [[c, -sn, 0], [sn, c, 0], [0, 0, 1]]
    p2, R2 = Arm.baxter_right(tip_offset=T).fk(q)
    np.testing.assert_allclose(p2, p1, atol=1e-15)
    np.testing.assert_allclose(R2, R0 @ T[:3, :3], atol=1e-15)
    bad = T.copy()
    bad[:3, :3] *= 2
    with pytest.raises(ValueError, match="rigid transform"):
        Arm.baxter_right(tip_offset=bad)
    # Dynamics do not depend on the tool point.
    np.testing.assert_allclose(arm.mass_matrix(q), baxter.mass_matrix(q), atol=0)


def test_pen_tip_is_39mm_beyond_the_gripper_base(baxter):
    hand = Arm.from_urdf(baxter_right_urdf(), "base", "right_gripper_base")
    q = baxter.random_configurations(3, seed=12)
    p_hand, R_hand = hand.fk(q)
    np.testing.assert_allclose(baxter.fk(q)[0], p_hand + R_hand[:, :, 2] * 0.039, atol=1e-14)


def test_arm_pickles(baxter):
    import pickle

    other = pickle.loads(pickle.dumps(Arm.baxter_right(tip_offset=np.array([0, 0, 0.01]))))
    q = baxter.random_configurations(3, seed=17)
    p0, R0 = baxter.fk(q)
    np.testing.assert_allclose(other.fk(q)[0], p0 + R0[:, :, 2] * 0.01, atol=1e-15)
    np.testing.assert_array_equal(other.mass_matrix(q), baxter.mass_matrix(q))


def test_limits_and_helpers(baxter):
    assert baxter.n_joints == 7
    np.testing.assert_allclose(baxter.lower[1], -2.147)
    np.testing.assert_allclose(baxter.upper[3], 2.618)
    q = baxter.random_configurations(50, seed=13)
    assert baxter.within_limits(q).all()
    bad = q[0].copy()
    bad[3] = 3.0
    assert not baxter.within_limits(bad)
    np.testing.assert_allclose(baxter.clip(bad)[3], 2.618)
    assert "7 joints" in repr(baxter)


# ----------------------------------------------------------------------------- URDF handling
_TEMPLATE = """<?xml version="1.0"?>
<robot name="t">
  <link name="a"/>
  <link name="b"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/>
    </inertial></link>
  <link name="c"><inertial><origin xyz="0.1 0 0"/><mass value="2"/>
    <inertia ixx="0.1" iyy="0.2" izz="0.3"/></inertial></link>
  <joint name="j1" type="{t1}"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>{lim}</joint>
  <joint name="j2" type="revolute"><origin xyz="0 0 0.5" rpy="0.3 0 0"/>
    <parent link="b"/><child link="c"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1"/></joint>
  {extra}
</robot>"""


def _write(tmp_path, t1="revolute", lim='<limit lower="-2" upper="2"/>', extra=""):
    p = tmp_path / "t.urdf"
    p.write_text(_TEMPLATE.format(t1=t1, lim=lim, extra=extra))
    return p


def test_continuous_joint_is_unlimited_revolute(tmp_path):
    arm = Arm.from_urdf(_write(tmp_path, "continuous", ""), "a", "c")
    assert arm.n_joints == 2
    assert arm.lower[0] == -math.inf and arm.upper[0] == math.inf
    assert arm.lower[1] == -1.0
    q = np.array([4.0, 0.5])
    p, R = arm.fk(q)
    # Tip = origin of c: rotated by j1 about z, then (0, 0, 0.5).
    np.testing.assert_allclose(p, [0, 0, 0.5], atol=1e-15)
    qn, rep = arm.ik(p + [0.0, 0.0, 0.0], None, np.array([0.1, 0.0]))
    assert rep.ok


def test_urdf_errors(tmp_path, baxter_urdf):
    with pytest.raises(URDFError, match="'nowhere' not found"):
        Arm.from_urdf(baxter_urdf, "base", "nowhere")
    with pytest.raises(URDFError, match="base_link"):
        Arm.from_urdf(baxter_urdf, "nobase", "right_gripper")
    with pytest.raises(URDFError, match="not below"):  # two branches of the tree
        Arm.from_urdf(baxter_urdf, "right_arm_mount", "left_gripper")
    with pytest.raises(URDFError, match="not below"):  # reversed
        Arm.from_urdf(baxter_urdf, "right_gripper", "base")
    with pytest.raises(URDFError, match="no revolute"):
        Arm.from_urdf(baxter_urdf, "base", "right_arm_mount")
    with pytest.raises(URDFError, match="prismatic"):
        Arm.from_urdf(_write(tmp_path, "prismatic"), "a", "c")
    with pytest.raises(URDFError, match="two joints"):
        Arm.from_urdf(
            _write(
                tmp_path,
                extra='<joint name="j3" type="fixed"><parent link="a"/><child link="c"/></joint>',
            ),
            "a",
            "c",
        )
    with pytest.raises(URDFError, match="not defined"):
        Arm.from_urdf(
            _write(
                tmp_path,
                extra='<joint name="j3" type="fixed"><parent link="c"/><child link="zz"/></joint>',
            ),
            "a",
            "c",
        )
    with pytest.raises(URDFError, match="needs a <limit>"):
        Arm.from_urdf(_write(tmp_path, lim=""), "a", "c")
    with pytest.raises(URDFError, match="floating"):
        Arm.from_urdf(_write(tmp_path, "floating", ""), "a", "c")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'>")
    with pytest.raises(URDFError, match="well-formed"):
        Arm.from_urdf(bad, "a", "b")
    bad.write_text("<model/>")
    with pytest.raises(URDFError, match="expected <robot>"):
        Arm.from_urdf(bad, "a", "b")
    with pytest.raises(FileNotFoundError):
        Arm.from_urdf(tmp_path / "missing.urdf", "a", "b")
    with pytest.raises(ValueError, match="tip_offset"):
        Arm.baxter_right(tip_offset=np.zeros(2))


def test_off_chain_links_are_lumped(tmp_path):
    extra = (
        '<link name="d"><inertial><mass value="3"/><inertia ixx="0" iyy="0" izz="0"/>'
        "</inertial></link>"
        '<joint name="j3" type="prismatic"><origin xyz="0.2 0 0"/>'
        '<parent link="c"/><child link="d"/>'
        '<axis xyz="1 0 0"/><limit lower="0" upper="1"/></joint>'
    )
    with_d = Arm.from_urdf(_write(tmp_path, extra=extra), "a", "c")
    without = Arm.from_urdf(_write(tmp_path), "a", "c")
    assert with_d.moving_mass == pytest.approx(without.moving_mass + 3.0)
    q = np.array([0.3, -0.4])
    assert not np.allclose(with_d.mass_matrix(q), without.mass_matrix(q))


def test_bad_state_input(baxter):
    with pytest.raises(ValueError, match=r"q: expected shape \(7,\)"):
        baxter.fk(np.zeros(6))
    with pytest.raises(ValueError, match="NaN"):
        baxter.mass_matrix(np.full(7, np.nan))
    with pytest.raises(ValueError, match="qd"):
        baxter.inverse_dynamics(np.zeros((3, 7)), np.zeros((2, 7)), np.zeros((3, 7)))
    with pytest.raises(ValueError, match="u"):
        baxter.mass_times_derivative(np.zeros(7), np.zeros(5))
    with pytest.raises(TypeError):
        baxter.jacobian("abc")
    with pytest.raises(TypeError):
        baxter.inverse_dynamics(np.zeros(7), np.zeros(7), np.zeros(7), gravity="yes")
    with pytest.raises(ValueError):
        baxter.fk(np.zeros((2, 3, 7)))
    with pytest.raises(ValueError, match="threads"):
        baxter.fk(np.zeros(7), threads=-1)
    # The compiled layer checks too.
    with pytest.raises(ValueError):
        baxter.model.fk(np.zeros((1, 6)), 0)
    with pytest.raises(ValueError, match="NaN"):
        baxter.model.mass_matrix(np.full((3, 7), np.inf), 0)


# ----------------------------------------------------------------------------- IK
def test_ik_reaches_reachable_poses(baxter):
    q_true = baxter.random_configurations(8, seed=14, margin=0.3)
    p, R = baxter.fk(q_true)
    for i in range(8):
        seed = np.clip(q_true[i] + 0.3, baxter.lower, baxter.upper)
        q, rep = baxter.ik(p[i], R[i], seed)
        assert rep.ok, rep.summary()
        p2, R2 = baxter.fk(q)
        assert np.linalg.norm(p2 - p[i]) < 1e-6
        assert np.abs(R2 - R[i]).max() < 1e-5
        assert baxter.within_limits(q)


def test_ik_respects_joint_limits_and_reports_unreachable(baxter):
    p0, R0 = baxter.fk(WRITING_Q0)
    targets = np.array([p0, p0 + [0.01, 0, 0], p0 + [2.0, 0, 0], p0 + [0.02, 0, 0], p0 + [0, 0, -3.0]])
    q, rep = baxter.ik_path(targets, R0, WRITING_Q0, max_iterations=100)
    assert q.shape == (5, 7)
    assert baxter.within_limits(q).all()
    np.testing.assert_array_equal(rep.failed, [2, 4])
    assert rep.position_error_mm[2] > 1000.0  # ~2 m beyond reach
    assert rep.position_error_mm[[0, 1, 3]].max() < 1e-3
    msg = rep.summary()
    assert "2 of 5 targets unreachable" in msg and "point 2 misses by" in msg and "point 4" in msg
    with pytest.raises(UnreachableTargetError, match="point 2 misses by"):
        baxter.ik_path(targets, R0, WRITING_Q0, raise_on_failure=True, max_iterations=50)
    # A target that needs the elbow beyond its limit: the limit holds.
    q_lim, rep_lim = baxter.ik(baxter.fk(np.array([0, 0, 0, 3.1, 0, 0, 0]))[0], None, np.zeros(7))
    assert baxter.within_limits(q_lim)


def test_ik_bad_input(baxter):
    R0 = writing_orientation(baxter)
    with pytest.raises(ValueError, match="targets"):
        baxter.ik_path(np.zeros((4, 2)), R0, WRITING_Q0)
    with pytest.raises(ValueError, match="NaN"):
        baxter.ik_path(np.full((4, 3), np.nan), R0, WRITING_Q0)
    with pytest.raises(ValueError, match="orientation"):
        baxter.ik_path(np.zeros((4, 3)), np.ones((3, 3)), WRITING_Q0)
    with pytest.raises(ValueError, match="q_seed"):
        baxter.ik_path(np.zeros((4, 3)), R0, np.zeros(6))
    with pytest.raises(ValueError, match="max_iterations"):
        baxter.ik_path(np.zeros((4, 3)), R0, WRITING_Q0, max_iterations=0)


# ----------------------------------------------------------------------------- writing plane
def test_writing_targets_mapping():
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.5, 1.5]])
    P = writing_targets(uv)
    np.testing.assert_allclose(P[0], [0.844, -0.357, 0.257])
    np.testing.assert_allclose(P[1], [0.844, -0.357 - 0.03, 0.257])  # u -> -y
    np.testing.assert_allclose(P[2], [0.844 - 0.03, -0.357, 0.257])  # v -> -x
    np.testing.assert_allclose(P[3], [0.844 - 0.045, -0.357 + 0.045, 0.257])
    assert writing_targets(np.zeros((3, 5, 2))).shape == (3, 5, 3)
    with pytest.raises(ValueError, match="uv"):
        writing_targets(np.zeros((5, 3)))


def test_writing_ik_holds_orientation_on_a_letter(baxter):
    t = np.linspace(0, 1, 100)
    uv = np.stack([1.2 * np.sin(2 * np.pi * t), 1.5 * np.cos(np.pi * t)], axis=1)
    q, rep = writing_ik(uv, baxter)
    assert rep.ok, rep.summary()
    assert rep.max_position_error_mm < 1e-3
    p, R = baxter.fk(q)
    np.testing.assert_allclose(p, writing_targets(uv), atol=1e-6)
    np.testing.assert_allclose(R, np.broadcast_to(writing_orientation(baxter), R.shape), atol=1e-5)
    # Seeded by the previous point: the joint path is continuous.
    assert np.abs(np.diff(q, axis=0)).max() < 0.1
    # Batched over letters, the same answer.
    qb, reps = writing_ik(np.stack([uv, uv[::-1]]), baxter, threads=2)
    np.testing.assert_array_equal(qb[0], q)
    assert all(r.ok for r in reps)
