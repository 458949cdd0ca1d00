"""Kinematics / dynamics calls per second: assocvae.robot against Pinocchio's
Python API in the same run, single calls and batches; IK path time per letter.

    PYTHONPATH=python python benchmarks/bench_robot.py [--robot baxter|panda] [--batch 20000] [--repeat 3]

Both sides use the same URDF: the Baxter right arm shipped with the package
(default) or, with ``--robot panda``, the Franka Panda of example-robot-data
(7 joints each; the tool frame: ``right_gripper``, ``panda_hand_tcp``).
Single calls: one configuration per Python call (ours through the public
``Arm`` API, which validates its arguments, and through the compiled
``ArmModel``). Batches: ours is one call over N configurations
(threads=1 and all cores); Pinocchio has no batched Python API, so its batch is
the Python loop a user would write. Pinocchio's d(Mu)/dq is
computeRNEADerivatives(q, 0, u) with gravity off (it also returns dtau/dv and
M); its crba fills only the upper triangle (ours returns the full matrix).
"d(Mu)/dq dual" is our dual-number cross-check implementation. "effort terms"
is the fused tip position + Jacobian + M(q) + M(q)u + d(M(q)u)/dq call (for
Pinocchio: the frame Jacobian, crba and computeRNEADerivatives(q, 0, u)).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from assocvae.robot import ROBOTS, arm_for, writing_ik

#: The Pinocchio frame of each arm's tool point (Arm.fk's frame).
TOOL_FRAME = {"baxter": "right_gripper", "panda": "panda_hand_tcp"}


def rate(fn, n_calls: int, repeat: int) -> float:
    """Best-of-`repeat` calls per second of fn() called n_calls times."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n_calls):
            fn()
        best = min(best, time.perf_counter() - t0)
    return n_calls / best


def batch_rate(fn, n_items: int, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n_items / best


def letters(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, 100)
    out = []
    for _ in range(n):
        a, b, c = rng.uniform(0.5, 1.5, 3)
        ph = rng.uniform(0, 2 * np.pi)
        f = rng.integers(1, 4)
        out.append(
            np.stack(
                [a * np.sin(2 * np.pi * f * t + ph) * np.cos(np.pi * t), b * np.cos(np.pi * c * t)],
                1,
            )
        )
    return np.clip(np.stack(out), -1.5, 1.5)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=20000, help="configurations per batch")
    ap.add_argument("--calls", type=int, default=20000, help="single calls per measurement")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--letters", type=int, default=200)
    ap.add_argument("--robot", choices=ROBOTS, default="baxter", help="the arm (default baxter)")
    args = ap.parse_args()

    arm = arm_for(args.robot)
    model = arm.model
    n = arm.n_joints
    Q = arm.random_configurations(args.batch, seed=0)
    rng = np.random.default_rng(1)
    QD = rng.normal(size=Q.shape)
    QDD = rng.normal(size=Q.shape)
    q, qd, qdd = Q[0], QD[0], QDD[0]
    q1, qd1, qdd1 = Q[:1], QD[:1], QDD[:1]
    import os

    cores = os.cpu_count() or 1
    ours_single = {
        "FK": lambda: arm.fk(q),
        "Jacobian": lambda: arm.jacobian(q),
        "M(q)": lambda: arm.mass_matrix(q),
        "RNEA": lambda: arm.inverse_dynamics(q, qd, qdd),
        "d(Mu)/dq": lambda: arm.mass_times_derivative(q, qdd),
        "d(Mu)/dq dual": lambda: arm.model.mass_times_derivative_dual(q1, qdd1, 1),
        "dRNEA/dq,dqd": lambda: arm.inverse_dynamics_derivatives(q, qd, qdd),
        "effort terms": lambda: arm.effort_terms(q, qdd),
    }
    core_single = {
        "FK": lambda: model.fk(q1, 1),
        "Jacobian": lambda: model.jacobian(q1, 1),
        "M(q)": lambda: model.mass_matrix(q1, 1),
        "RNEA": lambda: model.inverse_dynamics(q1, qd1, qdd1, True, 1),
        "d(Mu)/dq": lambda: model.mass_times_derivative(q1, qdd1, 1),
        "d(Mu)/dq dual": lambda: model.mass_times_derivative_dual(q1, qdd1, 1),
        "dRNEA/dq,dqd": lambda: model.inverse_dynamics_derivatives(q1, qd1, qdd1, True, 1),
        "effort terms": lambda: model.effort_terms(q1, qdd1, 1),
    }

    def ours_batch(threads):
        return {
            "FK": lambda: model.fk(Q, threads),
            "Jacobian": lambda: model.jacobian(Q, threads),
            "M(q)": lambda: model.mass_matrix(Q, threads),
            "RNEA": lambda: model.inverse_dynamics(Q, QD, QDD, True, threads),
            "d(Mu)/dq": lambda: model.mass_times_derivative(Q, QDD, threads),
            "d(Mu)/dq dual": lambda: model.mass_times_derivative_dual(Q, QDD, threads),
            "dRNEA/dq,dqd": lambda: model.inverse_dynamics_derivatives(Q, QD, QDD, True, threads),
            "effort terms": lambda: model.effort_terms(Q, QDD, threads),
        }

    pin_single = pin_batch = None
    try:
        import pinocchio as pin

        pm = pin.buildModelFromUrdf(str(arm.source))
        pd = pm.createData()
        fid = pm.getFrameId(TOOL_FRAME[args.robot])
        # the arm's joints in Pinocchio's configuration (the Panda's model also has its two finger joints, at 0)
        iq = [pm.joints[pm.getJointId(nm)].idx_q for nm in arm.joint_names]
        iv = [pm.joints[pm.getJointId(nm)].idx_v for nm in arm.joint_names]

        def full(x, index=iq, size=pm.nq):
            out = np.zeros(size)
            out[index] = x
            return out

        Q_p, QD_p, QDD_p = (np.stack([full(x, i, m) for x in X]) for X, i, m in
                            ((Q, iq, pm.nq), (QD, iv, pm.nv), (QDD, iv, pm.nv)))  # fmt: skip
        q_p, qd_p, qdd_p = Q_p[0], QD_p[0], QDD_p[0]
        zero = np.zeros(pm.nv)
        # Check once that both sides compute the same thing.
        pin.framesForwardKinematics(pm, pd, q_p)
        assert np.allclose(pd.oMf[fid].translation, arm.fk(q)[0], atol=1e-9)
        Mp = pin.crba(pm, pd, q_p)[np.ix_(iv, iv)]
        assert np.allclose(Mp[np.triu_indices(n)], arm.mass_matrix(q)[np.triu_indices(n)], atol=1e-9)

        def pfk(x):
            pin.framesForwardKinematics(pm, pd, x)
            return pd.oMf[fid]

        def pjac(x):
            return pin.computeFrameJacobian(pm, pd, x, fid, pin.LOCAL_WORLD_ALIGNED)

        def pcrba(x):
            return pin.crba(pm, pd, x)  # upper triangle only (ours returns the full matrix)

        pgrav = pm.gravity.copy()

        def pdmu(x, u):
            pm.gravity = pin.Motion.Zero()
            r = pin.computeRNEADerivatives(pm, pd, x, zero, u)[0]
            pm.gravity = pgrav
            return r

        def peffort(x, u):
            J = pjac(x)  # also places the tip frame
            return pd.oMf[fid].translation, J, pcrba(x), pdmu(x, u)

        pin_single = {
            "FK": lambda: pfk(q_p),
            "Jacobian": lambda: pjac(q_p),
            "M(q)": lambda: pcrba(q_p),
            "RNEA": lambda: pin.rnea(pm, pd, q_p, qd_p, qdd_p),
            "d(Mu)/dq": lambda: pdmu(q_p, qdd_p),
            "d(Mu)/dq dual": lambda: pdmu(q_p, qdd_p),
            "dRNEA/dq,dqd": lambda: pin.computeRNEADerivatives(pm, pd, q_p, qd_p, qdd_p),
            "effort terms": lambda: peffort(q_p, qdd_p),
        }
        nb = min(args.batch, 5000)
        pin_batch = (
            nb,
            {
                "FK": lambda: [pfk(x) for x in Q_p[:nb]],
                "Jacobian": lambda: [pjac(x) for x in Q_p[:nb]],
                "M(q)": lambda: [pcrba(x) for x in Q_p[:nb]],
                "RNEA": lambda: [pin.rnea(pm, pd, Q_p[i], QD_p[i], QDD_p[i]) for i in range(nb)],
                "d(Mu)/dq": lambda: [pdmu(Q_p[i], QDD_p[i]) for i in range(nb)],
                "d(Mu)/dq dual": lambda: [pdmu(Q_p[i], QDD_p[i]) for i in range(nb)],
                "dRNEA/dq,dqd": lambda: [
                    pin.computeRNEADerivatives(pm, pd, Q_p[i], QD_p[i], QDD_p[i]) for i in range(nb)
                ],
                "effort terms": lambda: [peffort(Q_p[i], QDD_p[i]) for i in range(nb)],
            },
        )
        pin_version = pin.__version__
    except ImportError:
        pin_version = None
        print("pinocchio not installed: printing our figures only")

    print(f"{arm!r}: {n} joints; {cores} cores; pinocchio {pin_version}")
    print("\nSingle calls (calls per second, one configuration per Python call)")
    print(f"{'':16s}{'Arm API':>12s}{'ArmModel':>12s}{'pinocchio':>12s}{'ratio':>8s}")
    for k in ours_single:
        a = rate(ours_single[k], args.calls, args.repeat)
        c = rate(core_single[k], args.calls, args.repeat)
        if pin_single:
            p = rate(pin_single[k], args.calls, args.repeat)
            print(f"{k:16s}{a:12.0f}{c:12.0f}{p:12.0f}{a / p:8.2f}")
        else:
            print(f"{k:16s}{a:12.0f}{c:12.0f}")
    print(
        f"\nBatched (configurations per second; ours: one call over {args.batch}; "
        f"pinocchio: Python loop over {pin_batch[0] if pin_batch else '-'})"
    )
    print(f"{'':16s}{'ours 1 thr':>12s}{'ours all':>12s}{'pinocchio':>12s}{'ratio':>8s}")
    b1, ball = ours_batch(1), ours_batch(0)
    for k in b1:
        r1 = batch_rate(b1[k], args.batch, args.repeat)
        ra = batch_rate(ball[k], args.batch, args.repeat)
        if pin_batch:
            p = batch_rate(pin_batch[1][k], pin_batch[0], args.repeat)
            print(f"{k:16s}{r1:12.0f}{ra:12.0f}{p:12.0f}{ra / p:8.1f}")
        else:
            print(f"{k:16s}{r1:12.0f}{ra:12.0f}")
    print("  (ratio = ours all cores / pinocchio; per-call cost in C++ ~ 1 / 'ours 1 thr')")

    uv = letters(args.letters)
    for threads in (1, 0):
        best = np.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            _, reps = writing_ik(uv, arm, threads=threads, progress=False)
            best = min(best, time.perf_counter() - t0)
        ok = sum(r.ok for r in reps)
        iters = np.mean([r.iterations.sum() for r in reps])
        print(
            f"\nIK path per letter (100 points, position + orientation), "
            f"threads={threads or cores}: "
            f"{best / len(uv) * 1e3:.3f} ms/letter, {len(uv) / best:.0f} letters/s, "
            f"{ok}/{len(uv)} letters fully reached, {iters:.0f} DLS iterations per letter"
        )


if __name__ == "__main__":
    main()
