"""Write a letter with the Baxter right arm: IK along the letter, motion
features (basis weights), and the Cartesian error of the round trip.

    PYTHONPATH=python python examples/robot_letter.py [--plot out.png]
"""

from __future__ import annotations

import argparse

import numpy as np
from assocvae.motion import BasisFeatures
from assocvae.robot import Arm, writing_ik, writing_targets


def letter_s(T: int = 100) -> np.ndarray:
    """A smooth 's'-like stroke in letter coordinates [-1.5, 1.5]^2."""
    t = np.linspace(0.0, 1.0, T)
    return np.stack([1.2 * np.sin(2 * np.pi * t), 1.5 * np.cos(np.pi * t)], axis=1)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plot", help="save a 3-D plot of the letter to this file")
    args = ap.parse_args(argv)

    arm = Arm.baxter_right()
    uv = letter_s()
    q, report = writing_ik(uv, arm)  # (100, 7), seeded from WRITING_Q0
    print(arm)
    print("IK:", report)

    features = BasisFeatures("sigmoid", n_basis=20, n_steps=100)
    x_m = features.fit(q)  # (147,) joint-major weights
    q_back = features.evaluate(x_m)
    target = writing_targets(uv)
    written = arm.position(q_back)
    err_mm = np.linalg.norm(written - target, axis=1) * 1e3
    print(
        f"x_m: {x_m.shape[0]} weights; round-trip Cartesian error mean {err_mm.mean():.3f} mm, "
        f"max {err_mm.max():.3f} mm"
    )
    tau = arm.inverse_dynamics(
        q_back[1:-1], np.gradient(q_back, 0.01, axis=0)[1:-1], np.diff(q_back, 2, axis=0) / 0.01**2
    )
    print(f"peak joint torque along the path (dt = 0.01 s): {np.abs(tau).max():.2f} N m")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig = plt.figure()
        ax = fig.add_subplot(projection="3d")
        ax.plot(*target.T, "k--", label="target")
        ax.plot(*written.T, "r", label="from x_m")
        ax.legend()
        fig.savefig(args.plot)
    return {"ik_ok": report.ok, "mean_error_mm": float(err_mm.mean()), "x_m": x_m}


if __name__ == "__main__":
    main()
