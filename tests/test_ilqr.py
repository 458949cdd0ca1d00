"""Writing iLQR from Python: derivatives vs finite differences, quality, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae import ilqr
from assocvae.robot import WRITING_Q0, Arm, writing_targets


@pytest.fixture(scope="module")
def arm():
    return Arm.baxter_right()


def synthetic_letters(n: int = 6, T: int = 100) -> np.ndarray:
    """Smooth one-stroke letters spanning most of [-1.5, 1.5]^2 (9 cm on the plane)."""
    s = np.linspace(0.0, 1.0, T)
    out = []
    for k in range(n):
        u = 1.3 * np.sin(2 * np.pi * (1.0 + 0.25 * k) * s + 0.3 * k) * (1 - 0.2 * s)
        v = 1.4 * np.cos(2 * np.pi * (0.5 + 0.2 * k) * s) - 0.1 * k * s
        out.append(np.stack([u, v], -1))
    return np.clip(np.array(out), -1.5, 1.5)


@pytest.fixture(scope="module")
def solved(arm):
    return ilqr.write_letters(synthetic_letters(), arm, threads=2)


def _state(arm):
    rng = np.random.default_rng(3)
    q = WRITING_Q0 + 0.05 * rng.standard_normal(7)
    x = np.concatenate([q, 0.3 * rng.standard_normal(7)])
    u = 2.0 * rng.standard_normal(7)
    return x, u


@pytest.mark.parametrize("scale", [1.0, 1000.0])
def test_writing_derivatives_match_finite_differences(arm, scale):
    x, u = _state(arm)
    targets = writing_targets(synthetic_letters(1)[0])
    targets[7] = arm.position(x[:7]) + np.array([0.002, -0.001, 0.0015])  # residual of a few mm
    targets[-1] = targets[7] - 0.003
    cost = ilqr.WritingCost(position_scale=scale)
    a = ilqr.writing_step(arm, targets, 7, x, u, cost=cost)
    f = ilqr.writing_step(arm, targets, 7, x, u, cost=cost, numdiff=True, h=1e-5)
    for k in ("fx", "fu", "lx", "lu", "luu", "terminal_lx"):
        scale_k = max(1.0, np.abs(f[k]).max())
        assert np.abs(a[k] - f[k]).max() / scale_k < 1e-6, k
    assert a["cost"] == pytest.approx(f["cost"])
    # dynamics: semi-implicit Euler
    dt = cost.dt
    qd1 = x[7:] + dt * u
    np.testing.assert_allclose(a["x_next"], np.concatenate([x[:7] + dt * qd1, qd1]), atol=1e-15)


def test_gauss_newton_blocks_from_arm_derivatives(arm):
    """l_qq, l_uq against their definition with the arm's d(M u)/dq and Jacobian."""
    targets = writing_targets(synthetic_letters(1)[0])
    x, u = _state(arm)
    c = ilqr.WritingCost()
    a = ilqr.writing_step(arm, targets, 3, x, u, cost=c)
    q = x[:7]
    J = arm.position_jacobian(q)
    tau, D = arm.mass_times_derivative(q[None], u[None])
    M = arm.mass_matrix(q)
    WJ = c.position_scale * np.diag(c.weights) @ J
    Hqq = 2 * WJ.T @ WJ + 2 * c.effort * D[0].T @ D[0]
    np.testing.assert_allclose(a["lxx"][:7, :7], Hqq, rtol=1e-9, atol=1e-9 * np.abs(Hqq).max())
    np.testing.assert_allclose(a["lux"][:, :7], 2 * c.effort * M @ D[0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a["luu"], 2 * c.effort * M @ M, rtol=1e-9, atol=1e-12)


def test_synthetic_letters_meet_tracking_targets(solved):
    assert solved.ok.all(), solved.errors
    assert (solved.mean_error_mm <= 1.0).all()
    assert (solved.max_error_mm <= 3.0).all()
    assert solved.within_limits.all()
    assert (solved.iterations >= 1).all() and (solved.iterations <= 25).all()
    assert (solved.cost < solved.initial_cost).all()
    np.testing.assert_allclose(solved.tracking_cost + solved.effort_cost + solved.limit_cost, solved.cost, rtol=1e-9)
    assert solved.extra["xm"].shape == (len(solved), 147)
    assert solved.q.shape == (len(solved), 100, 7)


def test_path_is_forward_kinematics_of_q(arm, solved):
    p = arm.position(solved.q[0])
    np.testing.assert_allclose(p, solved.path[0], atol=1e-12)
    err = np.linalg.norm(p - solved.targets[0], axis=1) * 1000
    assert err.mean() == pytest.approx(solved.mean_error_mm[0], rel=1e-9)


def test_metres_trade_tracking_for_torque(arm):
    """The unit finding: with positions in metres the paper's weights miss the 1 mm bound."""
    uv = synthetic_letters(1)
    si = ilqr.write_letters(uv, arm, cost=ilqr.WritingCost(position_scale=1.0), threads=1)
    mm = ilqr.write_letters(uv, arm, threads=1)
    assert si.mean_error_mm[0] > 1.0
    assert mm.mean_error_mm[0] < 0.2
    assert si.effort_cost[0] < mm.effort_cost[0]


def test_solve_writing_from_ik_matches_write_letters(arm, solved):
    sol = ilqr.solve_writing(arm, solved.targets[:2], solved.q_init[:2], threads=1)
    np.testing.assert_array_equal(sol.q, solved.q[:2])
    np.testing.assert_array_equal(sol.cost, solved.cost[:2])


def test_deterministic_across_thread_counts(arm):
    uv = synthetic_letters(3)
    a = ilqr.write_letters(uv, arm, threads=1)
    b = ilqr.write_letters(uv, arm, threads=2)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.extra["xm"], b.extra["xm"])


def test_iteration_cap_and_report(arm):
    uv = synthetic_letters(1)
    sol = ilqr.write_letters(uv, arm, options=ilqr.SolverOptions(max_iterations=3), threads=1)
    assert sol.iterations[0] == 3
    assert not sol.converged[0]
    assert ilqr.STOP_REASONS[sol.reason[0]] == "iteration limit reached"
    assert "letters" in sol.summary()


def test_bad_input(arm):
    targets = writing_targets(synthetic_letters(1)[0])
    q = np.tile(WRITING_Q0, (100, 1))
    bad = targets.copy()
    bad[10, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ilqr.solve_writing(arm, bad, q)
    with pytest.raises(ValueError, match="q_init"):
        ilqr.solve_writing(arm, targets, q[:, :6])
    with pytest.raises(ValueError, match="x"):
        ilqr.writing_step(arm, targets, 0, np.zeros(13), np.zeros(7))
    with pytest.raises(ValueError, match="t"):
        ilqr.writing_step(arm, targets, 99, np.zeros(14), np.zeros(7))
    with pytest.raises(ValueError, match="uv"):
        ilqr.write_letters(np.zeros((100, 3)), arm)
    with pytest.raises(ValueError, match="dt"):
        ilqr.WritingCost(dt=0.0)
    with pytest.raises(ValueError, match="regularisation"):
        ilqr.SolverOptions(regularisation="neither")
    with pytest.raises(TypeError, match="arm"):
        ilqr.solve_writing("baxter", targets, q)
    with pytest.raises(TypeError, match="cost"):
        ilqr.solve_writing(arm, targets, q, cost={"effort": 1})


@pytest.mark.slow
def test_unipen_single_strokes_meet_tracking_targets(unipen_root, arm):
    from assocvae import data

    samples = data.single_stroke(data.load_unipen(unipen_root, categories=("1a", "1b", "1c")))
    rng = np.random.default_rng(0)
    idx = rng.choice(len(samples), 300, replace=False)
    uv = data.preprocess([samples[i] for i in idx])
    sol = ilqr.write_letters(uv, arm)
    assert sol.ok.all(), [e for e in sol.errors if e][:3]
    assert (sol.mean_error_mm <= 1.0).all(), sol.mean_error_mm.max()
    assert (sol.max_error_mm <= 3.0).all(), sol.max_error_mm.max()
    assert sol.within_limits.all()
