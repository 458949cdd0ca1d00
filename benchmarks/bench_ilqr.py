"""Writing-motion benchmark: our IK + iLQR + features against Crocoddyl.

1. End to end (IK + iLQR + basis fit, all in C++): time per letter on one
   thread and throughput on every core (target: >= 50 letters/s on this
   machine, so 70,000 pairs take < 25 minutes).
2. The same writing problem in Crocoddyl (``crocoddyl`` + ``pinocchio``, the
   same URDF reduced to the right arm): state (q, v), control = joint
   acceleration through ``DifferentialActionModelFreeInvDynamics`` (gravity
   off, so its joint torque is M(q) a + C(q, v) v), the tracking term as a
   weighted ``ResidualModelFrameTranslation`` per time step (weights
   (s W)^2), the effort as ``ResidualModelJointEffort`` with weight R,
   semi-implicit Euler (``IntegratedActionModelEuler``, dt = 0.01; its
   running costs carry a factor dt, so every weight is divided by dt to keep
   the same objective), same IK initialisation, same 25 iterations (DDP).
   Crocoddyl's torque includes the Coriolis term C(q, v) v, which ours (the
   paper's R ||M(q) u||^2) does not: both solutions are therefore also
   scored with our cost. Time per solve and final cost side by side, and the
   ratios.

    python benchmarks/bench_ilqr.py [--letters 200] [--croc-letters 20] [--unipen]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from assocvae import ilqr
from assocvae.robot import Arm


def synthetic_letters(n: int, T: int = 100, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, T)
    out = []
    for _ in range(n):
        f1, f2 = rng.uniform(0.6, 2.0, 2)
        p1, p2 = rng.uniform(0, 2 * np.pi, 2)
        u = np.sin(2 * np.pi * f1 * s + p1) + 0.3 * np.sin(2 * np.pi * 3 * f2 * s)
        v = np.cos(2 * np.pi * f2 * s + p2) + 0.8 * (s - 0.5)
        uv = np.stack([u, v], -1)
        uv -= uv.mean(0)
        uv *= 1.5 / np.abs(uv).max()
        out.append(uv)
    return np.array(out)


def unipen_letters(n: int, seed: int = 0):
    root = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "unipen"
    if not (root / "data").is_dir():
        return None
    from assocvae import data

    samples = data.single_stroke(data.load_unipen(root, categories=("1a", "1b", "1c")))
    idx = np.random.default_rng(seed).choice(len(samples), n, replace=False)
    return data.preprocess([samples[i] for i in idx])


def bench_ours(uv: np.ndarray, arm) -> dict:
    ilqr.write_letters(uv[:2], arm, threads=1)  # warm-up
    t = time.perf_counter()
    c = time.process_time()
    one = ilqr.write_letters(uv[: max(1, len(uv) // 4)], arm, threads=1)
    t1 = (time.perf_counter() - t) / len(one)
    c1 = (time.process_time() - c) / len(one)
    t = time.perf_counter()
    sol = ilqr.write_letters(uv, arm, threads=0)
    tall = time.perf_counter() - t
    return {"per_letter_1thread_s": t1, "cpu_per_letter_s": c1, "throughput": len(uv) / tall, "solution": sol}


def crocoddyl_problem(targets: np.ndarray, q_init: np.ndarray, cost: ilqr.WritingCost):
    import crocoddyl
    import pinocchio as pin

    urdf = str(Path(__file__).resolve().parents[1].parent / "shared" / "data" / "baxter" / "baxter.urdf")
    # The same URDF with every joint outside the right arm held fixed at 0
    # (what assocvae.robot does when it folds side branches into the chain).
    import xml.etree.ElementTree as ET

    root = ET.parse(urdf).getroot()
    keep = {f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")}
    for j in root.findall("joint"):
        if j.get("type") != "fixed" and j.get("name") not in keep:
            j.set("type", "fixed")
    model = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
    assert model.nq == 7, model.nq
    model.gravity.linear[:] = 0.0
    frame = model.getFrameId("right_gripper")
    state = crocoddyl.StateMultibody(model)
    actuation = crocoddyl.ActuationModelFull(state)
    dt = cost.dt
    w2 = (cost.position_scale * np.asarray(cost.weights)) ** 2
    T = targets.shape[0]
    # Joint-limit guard as ours: c_lim * dist(q, [lo + m, hi - m])^2.
    lo = model.lowerPositionLimit + cost.limit_margin
    hi = model.upperPositionLimit - cost.limit_margin
    bounds = crocoddyl.ActivationBounds(np.concatenate([lo, np.full(7, -1e20)]), np.concatenate([hi, np.full(7, 1e20)]))

    def add_limits(costs, scale):
        if cost.limit_weight > 0:
            res = crocoddyl.ResidualModelState(state, np.zeros(14), actuation.nu)
            costs.addCost(
                "limits",
                crocoddyl.CostModelResidual(state, crocoddyl.ActivationModelQuadraticBarrier(bounds), res),
                2 * cost.limit_weight * scale,
            )

    running = []
    for t in range(T - 1):
        costs = crocoddyl.CostModelSum(state, actuation.nu)
        add_limits(costs, 1.0 / dt)
        track = crocoddyl.ResidualModelFrameTranslation(state, frame, targets[t], actuation.nu)
        # CostModelResidual with a weighted quadratic is 1/2 r^T diag(w) r, so 2 w2 / dt.
        costs.addCost(
            "track", crocoddyl.CostModelResidual(state, crocoddyl.ActivationModelWeightedQuad(2 * w2 / dt), track), 1.0
        )
        effort = crocoddyl.ResidualModelJointEffort(state, actuation, actuation.nu)
        costs.addCost("effort", crocoddyl.CostModelResidual(state, effort), 2 * cost.effort / dt)
        dam = crocoddyl.DifferentialActionModelFreeInvDynamics(state, actuation, costs)
        running.append(crocoddyl.IntegratedActionModelEuler(dam, dt))
    costs = crocoddyl.CostModelSum(state, actuation.nu)
    track = crocoddyl.ResidualModelFrameTranslation(state, frame, targets[-1], actuation.nu)
    costs.addCost(
        "track", crocoddyl.CostModelResidual(state, crocoddyl.ActivationModelWeightedQuad(2 * w2), track), 1.0
    )
    add_limits(costs, 1.0)
    terminal = crocoddyl.IntegratedActionModelEuler(
        crocoddyl.DifferentialActionModelFreeInvDynamics(state, actuation, costs), 0.0
    )
    x0 = np.concatenate([q_init[0], np.zeros(7)])
    problem = crocoddyl.ShootingProblem(x0, running, terminal)
    # Initial controls: finite differences of the IK path (reproduce it exactly).
    us = np.empty((T - 1, 7))
    us[0] = (q_init[1] - q_init[0]) / dt**2
    us[1:] = (q_init[2:] - 2 * q_init[1:-1] + q_init[:-2]) / dt**2
    return problem, [u.copy() for u in us]


def bench_crocoddyl(
    sol: ilqr.WritingSolution, k: int, arm, cost: ilqr.WritingCost, iterations: int, variant: str = "ddp"
):
    """From the rollout of the IK controls (what our iLQR does): ``ddp`` DDP
    told the start is feasible; ``ddp-nf`` DDP told it is not (its first
    step is then taken without a cost test); ``fddp`` feasibility-driven DDP
    (also told infeasible)."""
    import crocoddyl

    times, croc_costs, our_cost_of_croc, q_croc = [], [], [], []
    for i in range(k):
        problem, us = crocoddyl_problem(sol.targets[i], sol.q_init[i], cost)
        solver = (crocoddyl.SolverFDDP if variant == "fddp" else crocoddyl.SolverDDP)(problem)
        xs = problem.rollout(us)
        feasible = variant == "ddp"
        t = time.perf_counter()
        solver.solve(xs, us, iterations, feasible, 1e-9)
        times.append(time.perf_counter() - t)
        croc_costs.append(solver.cost)
        q = np.array([x[:7] for x in solver.xs])
        q_croc.append(q)
    q_croc = np.array(q_croc)
    # Score Crocoddyl's motion with our cost: zero iterations from its own joint path.
    ours_eval = ilqr.solve_writing(
        arm, sol.targets[:k], q_croc, cost=cost, options=ilqr.SolverOptions(max_iterations=0), threads=1
    )
    our_cost_of_croc = ours_eval.cost
    return np.array(times), np.array(croc_costs), our_cost_of_croc, ours_eval


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--letters", type=int, default=200)
    ap.add_argument("--croc-letters", type=int, default=20)
    ap.add_argument("--unipen", action="store_true", help="UniPen single strokes instead of synthetic letters")
    ap.add_argument("--strokes", help="letters from an .npy file (N, 100, 2) instead")
    args = ap.parse_args()
    arm = Arm.baxter_right()
    uv = None
    source = "synthetic letters"
    if args.strokes:
        uv = np.load(args.strokes)[: args.letters]
        source = f"letters from {args.strokes}"
    elif args.unipen:
        uv = unipen_letters(args.letters)
        source = "UniPen single strokes"
    if uv is None:
        uv = synthetic_letters(args.letters)
    cost = ilqr.WritingCost()
    print(f"# {len(uv)} {source}, T = 100, 25 iterations, position_scale = {cost.position_scale} (mm)")
    r = bench_ours(uv, arm)
    sol = r["solution"]
    print(
        f"ours  end to end (IK + iLQR + features): {r['per_letter_1thread_s'] * 1e3:.1f} ms/letter on 1 thread, "
        f"{r['throughput']:.1f} letters/s on all cores (target >= 50)"
    )
    import os

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"ours  CPU time {r['cpu_per_letter_s'] * 1e3:.1f} ms/letter (1 thread) -> "
        f"{os.cpu_count() / r['cpu_per_letter_s']:.1f} letters/s on {os.cpu_count()} idle cores; "
        f"load average during the run {load:.1f}"
    )
    print(f"ours  quality: {sol.summary()}")
    k = min(args.croc_letters, len(uv))
    if k == 0:
        return
    try:
        import crocoddyl
        import pinocchio
    except ImportError:
        print("crocoddyl not installed: skipping the side-by-side solve")
        return
    if pinocchio.__version__.startswith("4.") and crocoddyl.__version__ == "3.2.1":
        print(
            f"crocoddyl {crocoddyl.__version__} with pinocchio {pinocchio.__version__} crashes (binary mismatch); "
            "run this in an environment with pin==3.9.0 crocoddyl==3.2.0"
        )
        return
    # Our iLQR alone (from the same IK paths), one thread, per solve.
    ilqr.solve_writing(arm, sol.targets[:1], sol.q_init[:1], threads=1)
    t = time.perf_counter()
    mine = ilqr.solve_writing(arm, sol.targets[:k], sol.q_init[:k], cost=cost, threads=1)
    t_ours = (time.perf_counter() - t) / k
    print(f"\n# the same problem on {k} letters, one thread, 25 iterations from the same IK paths;")
    print("# costs: ours as defined (cpp/ilqr/writing.hpp); Crocoddyl's motions re-scored with it")
    print(f"{'':34s}{'time/solve ms':>14s}{'median cost':>13s}{'mean cost':>12s}{'ours <= 1.01x':>15s}")
    print(f"{'ours iLQR':34s}{t_ours * 1e3:14.2f}{np.median(mine.cost):13.3f}{mine.cost.mean():12.3f}")
    for variant, label in (
        ("ddp", "crocoddyl DDP"),
        ("ddp-nf", "crocoddyl DDP, is_feasible=False"),
        ("fddp", "crocoddyl FDDP, is_feasible=False"),
    ):
        times, croc_cost, ours_of_croc, _ = bench_crocoddyl(sol, k, arm, cost, 25, variant)
        wins = int((mine.cost <= 1.01 * ours_of_croc).sum())
        print(
            f"{label:34s}{times.mean() * 1e3:14.2f}{np.median(ours_of_croc):13.4g}{ours_of_croc.mean():12.4g}"
            f"{wins:>10d}/{k}"
        )
        print(
            f"{'  ratio ours / this':34s}{t_ours / times.mean():14.3f}"
            f"{np.median(mine.cost / ours_of_croc):13.4g}{mine.cost.mean() / ours_of_croc.mean():12.4g}"
        )


if __name__ == "__main__":
    main()
