"""Table of bad inputs for every public function of the package.

Each :class:`Case` names a public callable, a set of good keyword arguments
and which of them are arrays, integer counts or real numbers. :func:`run_module`
derives the bad variants of every argument (wrong shape, strings, objects,
complex, booleans, NaN, Inf, empty, huge, None) and the layouts that must be
accepted (Fortran order, non-contiguous views: same result as C order), calls
the function and classifies the outcome. Used by ``tests/test_bad_inputs.py``
(one subprocess per module, so a crash of the interpreter is caught) and by
``scripts/bad_input_table.py`` (prints the markdown table).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

MODULES = (
    "data",
    "robot",
    "motion",
    "ilqr",
    "motions_gen",
    "vae",
    "gmm",
    "baselines",
    "cem",
    "inkmatch",
    "inference",
    "reader",
    "imageio",
    "pipeline",
    "experiments",
    "plots",
    "app",
)

HUGE_INT = 10**12


@dataclass
class Case:
    func: str  # label "module.name" or "module.Class.method"
    call: Callable  # call(**kwargs)
    good: dict  # good keyword arguments
    arrays: tuple = ()  # names of array arguments
    ints: tuple = ()  # names of integer count / size arguments
    floats: tuple = ()  # names of real-number arguments
    fixed: tuple = ()  # array arguments whose last axis has a fixed width
    bool_ok: tuple = ()  # array arguments where booleans are meaningful (masks)
    empty_ok: tuple = ()  # array arguments where an empty array is valid
    names: dict = field(default_factory=dict)  # argument -> name(s) accepted in the message
    huge_ok: tuple = ()  # int arguments with no size meaning (indices, chunk sizes): huge is fine
    none_ok: tuple = ()  # arguments whose default is None (None is a valid input)
    paths_ok: tuple = ()  # array arguments that also take file paths (a string is a missing file)
    blobs: tuple = ()  # arguments holding the bytes of an uploaded file (PNG / JPEG)


# ---------------------------------------------------------------- fixtures
_CACHE: dict = {}


def _fx(name):
    if name in _CACHE:
        return _CACHE[name]
    import assocvae.data as data
    import assocvae.robot as robot

    rng = np.random.default_rng(0)
    if name == "arm":
        v = robot.Arm.baxter_right()
    elif name == "samples":
        v = data.generate_synthetic(2, classes="abc", n_writers=2, n_times=60, threads=1)
    elif name == "hset":
        v = data.HandwritingSet.from_samples(_fx("samples"), progress=False, threads=1)
    elif name == "vae":
        from assocvae.vae import AssociativeVAE

        v = AssociativeVAE(
            image_dim=784, motion_dim=147, latent_dim=2, image_hidden=(8,), motion_hidden=(8,), threads=1, seed=0
        )
        v.fit(
            rng.random((16, 784), dtype=np.float32), rng.normal(size=(16, 147)), epochs=1, batch_size=8, progress=False
        )
    elif name == "gmm":
        from assocvae.gmm import GaussianMixture

        v = GaussianMixture(2, seed=0).fit(np.r_[rng.normal(size=(30, 3)), rng.normal(size=(30, 3)) + 4])
    elif name == "pca":
        from assocvae.gmm import PCA

        v = PCA(n_components=2).fit(rng.normal(size=(30, 4)))
    elif name == "gmr":
        from assocvae.gmm import GMR

        v = GMR(_fx("gmm"), [0, 1], [2])
    elif name == "basis":
        from assocvae.motion import BasisFeatures

        v = BasisFeatures(n_basis=20, n_steps=100)
    elif name == "std":
        from assocvae.motion import Standardizer

        v = Standardizer().fit(rng.normal(size=(10, 4)))
    elif name == "baseline":
        from assocvae.baselines import fit_paper_baselines

        v = fit_paper_baselines(
            rng.random((40, 6)),
            rng.normal(size=(40, 3)),
            variants=("full",),
            candidates_full=(2,),
            candidates_diag=(2,),
            progress=False,
            threads=1,
        )["full"]
    elif name == "tmp":
        v = Path(tempfile.mkdtemp(prefix="assocvae-bad-"))
    else:  # pragma: no cover
        raise KeyError(name)
    _CACHE[name] = v
    return v


def _letters(n=2, t=100):
    s = np.linspace(0, 1, t)
    return np.stack(
        [
            np.stack([0.8 * np.sin(2 * np.pi * s * (k + 1)) * 0.5, 0.8 * np.cos(2 * np.pi * s) * 0.5], 1)
            for k in range(n)
        ]
    )


# ------------------------------------------------------------------ cases
def _cases(module: str) -> list[Case]:

    rng = np.random.default_rng(1)
    C = []
    add = C.append
    if module == "data":
        from assocvae import data

        st = [np.cumsum(rng.normal(size=(30, 2)), 0)]
        add(
            Case(
                "data.resample",
                lambda **k: data.resample(k["strokes"], k["n_points"], threads=1),
                dict(strokes=st[0], n_points=50),
                arrays=("strokes",),
                ints=("n_points",),
                fixed=("strokes",),
            )
        )
        add(Case("data.normalize", data.normalize, dict(points=st[0]), arrays=("points",), fixed=("points",)))
        add(
            Case(
                "data.render",
                lambda **k: data.render(k["strokes"], k["size"], line_width=k["line_width"], threads=1),
                dict(strokes=st[0], size=28, line_width=12.0),
                arrays=("strokes",),
                ints=("size",),
                floats=("line_width",),
                fixed=("strokes",),
            )
        )
        add(
            Case(
                "data.parse_uji",
                data.parse_uji,
                dict(text="WORD a trn_UJI-W01-01\n  NUMSTROKES 1\n  POINTS 3 # 1 2 3 4 5 6\n"),
            )
        )
        add(
            Case(
                "data.parse_unipen",
                data.parse_unipen,
                dict(text='.X_POINTS_PER_INCH 1000\n.PEN_DOWN\n1 2\n3 4\n.PEN_UP\n.SEGMENT CHARACTER 0 ? "a"\n'),
            )
        )
        add(Case("data.load_uji", data.load_uji, dict(path=_fx("tmp") / "missing.txt")))
        add(Case("data.load_unipen", data.load_unipen, dict(root=_fx("tmp") / "missing")))
        add(
            Case(
                "data.synthesize",
                lambda **k: data.synthesize([k["params"]], k["n_times"], threads=1),
                dict(params=data.template_params("a"), n_times=50),
                arrays=("params",),
                ints=("n_times",),
                fixed=("params",),
                names={"params": "params"},
            )
        )
        add(Case("data.template_params", data.template_params, dict(label="a", tempo=1.0), floats=("tempo",)))
        vel_pts = data.synthesize([data.template_params("a")], 80, threads=1)[0]
        add(
            Case(
                "data.stroke_velocity",
                data.stroke_velocity,
                dict(points=vel_pts, rate=100.0, smooth=1.0),
                arrays=("points",),
                floats=("rate", "smooth"),
                fixed=("points",),
            )
        )
        add(
            Case(
                "data.lognormal_velocity",
                data.lognormal_velocity,
                dict(params=data.template_params("a"), t=np.linspace(0, 1, 20)),
                arrays=("params", "t"),
                fixed=("params",),
            )
        )
        add(
            Case(
                "data.extract",
                lambda **k: data.extract(
                    [k["strokes"]], k["rates"], max_components=k["max_components"], max_iterations=5, threads=1
                ),
                dict(strokes=vel_pts, rates=np.array([100.0]), max_components=4),
                arrays=("strokes", "rates"),
                ints=("max_components",),
                fixed=("strokes",),
                names={"strokes": "strokes"},
            )
        )
        add(
            Case(
                "data.perturb",
                lambda **k: data.perturb(k["params"], np.random.default_rng(0), d_range=k["d_range"]),
                dict(params=data.template_params("a"), d_range=0.2),
                arrays=("params",),
                floats=("d_range",),
                fixed=("params",),
            )
        )
        add(
            Case(
                "data.preprocess",
                lambda **k: data.preprocess(_fx("samples")[:2], k["n_points"], threads=1),
                dict(n_points=50),
                ints=("n_points",),
            )
        )
        add(
            Case(
                "data.generate_synthetic",
                lambda **k: data.generate_synthetic(
                    k["per_class"],
                    classes="a",
                    n_writers=k["n_writers"],
                    variation=k["variation"],
                    n_times=k["n_times"],
                    threads=1,
                ),
                dict(per_class=1, n_writers=1, variation=0.5, n_times=40),
                ints=("per_class", "n_writers", "n_times"),
                floats=("variation",),
            )
        )
        add(
            Case(
                "data.build_set",
                lambda **k: data.build_set(
                    "synthetic",
                    per_class=k["per_class"],
                    augment_per_class=k["augment_per_class"],
                    classes="a",
                    threads=1,
                    progress=False,
                ),
                dict(per_class=1, augment_per_class=0),
                ints=("per_class", "augment_per_class"),
            )
        )
        add(
            Case(
                "data.build_samples",
                lambda **k: np.stack(
                    [
                        s.strokes[0]
                        for s in data.build_samples(
                            "synthetic", per_class=k["per_class"], classes="a", threads=1, progress=False
                        )[0]
                    ]
                ),
                dict(per_class=1),
                ints=("per_class",),
            )
        )
        untimed = [data.Sample("a", "w1", (vel_pts,), "test")]
        add(
            Case(
                "data.timed",
                lambda **k: np.array([s.rate for s in data.timed(untimed, k["rate"])]),
                dict(rate=100.0),
                floats=("rate",),
            )
        )
        rated = [data.Sample("a", "w1", (vel_pts,), "test", rate=100.0)]
        add(
            Case(
                "data.augment",
                lambda **k: data.augment(rated, k["per_class"], progress=False, threads=1),
                dict(per_class=2),
                ints=("per_class",),
            )
        )
        hs = _fx("hset")
        add(
            Case(
                "data.HandwritingSet",
                lambda **k: data.HandwritingSet(k["strokes"], k["images"], hs.labels, hs.writers),
                dict(strokes=hs.strokes, images=hs.images),
                arrays=("strokes", "images"),
                fixed=("strokes",),
                empty_ok=("strokes", "images"),
            )
        )
        add(
            Case(
                "data.HandwritingSet.subset",
                lambda **k: hs.subset(k["indices"]),
                dict(indices=np.array([0, 2])),
                arrays=("indices",),
                empty_ok=("indices",),
            )
        )
        add(
            Case(
                "data.HandwritingSet.split_by_writer",
                lambda **k: hs.split_by_writer(k["fractions"]),
                dict(fractions=np.array([0.5, 0.5])),
                arrays=("fractions",),
            )
        )
        add(
            Case(
                "data.writer_split_indices",
                lambda **k: data.writer_split_indices(hs.writers, k["fractions"]),
                dict(fractions=np.array([0.5, 0.5])),
                arrays=("fractions",),
            )
        )
        add(Case("data.HandwritingSet.load", data.HandwritingSet.load, dict(path=None)))
    elif module == "robot":
        from assocvae import robot

        arm = _fx("arm")
        q = arm.random_configurations(4, seed=1)
        for meth in (
            "fk",
            "position",
            "jacobian",
            "position_jacobian",
            "position_jacobian_derivative",
            "mass_matrix",
            "gravity_torque",
        ):
            add(
                Case(
                    f"robot.Arm.{meth}",
                    (lambda m: lambda **k: getattr(arm, m)(k["q"], threads=1))(meth),
                    dict(q=q),
                    arrays=("q",),
                    fixed=("q",),
                )
            )
        add(
            Case(
                "robot.Arm.inverse_dynamics",
                lambda **k: arm.inverse_dynamics(k["q"], k["qd"], k["qdd"], threads=1),
                dict(q=q, qd=q * 0.1, qdd=q * 0.2),
                arrays=("q", "qd", "qdd"),
                fixed=("q", "qd", "qdd"),
            )
        )
        add(
            Case(
                "robot.Arm.inverse_dynamics_derivatives",
                lambda **k: arm.inverse_dynamics_derivatives(k["q"], k["qd"], k["qdd"], threads=1),
                dict(q=q, qd=q * 0.1, qdd=q * 0.2),
                arrays=("q", "qd", "qdd"),
                fixed=("q", "qd", "qdd"),
            )
        )
        add(
            Case(
                "robot.Arm.mass_times",
                lambda **k: arm.mass_times(k["q"], k["u"], threads=1),
                dict(q=q, u=q * 0.5),
                arrays=("q", "u"),
                fixed=("q", "u"),
            )
        )
        add(
            Case(
                "robot.Arm.mass_times_derivative",
                lambda **k: arm.mass_times_derivative(k["q"], k["u"], threads=1),
                dict(q=q, u=q * 0.5),
                arrays=("q", "u"),
                fixed=("q", "u"),
            )
        )
        add(
            Case(
                "robot.Arm.link_positions",
                lambda **k: arm.link_positions(k["q"]),
                dict(q=q),
                arrays=("q",),
                fixed=("q",),
            )
        )
        add(
            Case(
                "robot.Arm.within_limits",
                lambda **k: arm.within_limits(k["q"], k["tol"]),
                dict(q=q, tol=0.0),
                arrays=("q",),
                floats=("tol",),
                fixed=("q",),
            )
        )
        add(Case("robot.Arm.clip", lambda **k: arm.clip(k["q"]), dict(q=q), arrays=("q",), fixed=("q",)))
        add(
            Case(
                "robot.Arm.random_configurations",
                lambda **k: arm.random_configurations(k["n"], 0, k["margin"]),
                dict(n=3, margin=0.0),
                ints=("n",),
                floats=("margin",),
            )
        )
        p0 = arm.position(robot.WRITING_Q0)
        add(
            Case(
                "robot.Arm.ik",
                lambda **k: arm.ik(k["target"], q_seed=k["q_seed"], max_iterations=50),
                dict(target=p0 + 0.01, q_seed=np.asarray(robot.WRITING_Q0)),
                arrays=("target", "q_seed"),
                fixed=("target", "q_seed"),
                none_ok=("q_seed",),
            )
        )
        add(
            Case(
                "robot.Arm.ik_path",
                lambda **k: arm.ik_path(
                    k["targets"], q_seed=robot.WRITING_Q0, max_iterations=50, progress=False, threads=1
                ),
                dict(targets=p0 + np.linspace(0, 0.01, 5)[:, None]),
                arrays=("targets",),
                fixed=("targets",),
            )
        )
        add(
            Case(
                "robot.Arm.ik_paths",
                lambda **k: arm.ik_paths(
                    k["targets"], q_seed=robot.WRITING_Q0, max_iterations=50, progress=False, threads=1
                ),
                dict(targets=(p0 + np.linspace(0, 0.01, 5)[:, None])[None].repeat(2, 0)),
                arrays=("targets",),
                fixed=("targets",),
            )
        )
        add(
            Case(
                "robot.Arm",
                lambda **k: robot.Arm(arm.model, k["tip_offset"]) if False else robot.Arm.baxter_right(k["tip_offset"]),
                dict(tip_offset=np.array([0.0, 0.0, 0.1])),
                arrays=("tip_offset",),
                fixed=("tip_offset",),
                none_ok=("tip_offset",),
            )
        )
        add(
            Case(
                "robot.read_chain",
                lambda **k: robot.read_chain(k["path"], k["base_link"], k["tip_link"]),
                dict(path=robot.baxter_right_urdf(), base_link="right_arm_mount", tip_link="right_hand"),
            )
        )
        add(
            Case(
                "robot.writing_targets",
                robot.writing_targets,
                dict(uv=_letters(1, 20)[0]),
                arrays=("uv",),
                fixed=("uv",),
            )
        )
        add(
            Case(
                "robot.writing_ik",
                lambda **k: robot.writing_ik(k["uv"], arm, progress=False, threads=1),
                dict(uv=_letters(1, 10)[0]),
                arrays=("uv",),
                fixed=("uv",),
            )
        )
        add(
            Case(
                "robot.WritingPlane",
                lambda **k: np.concatenate(
                    [
                        (plane := robot.WritingPlane("test", k["origin"], k["scale"], k["q0"])).origin_array,
                        plane.q0_array,
                        [plane.scale],
                    ]
                ),
                dict(origin=np.array([0.5, 0.0, 0.1]), scale=0.03, q0=np.asarray(robot.WRITING_Q0)),
                arrays=("origin", "q0"),
                floats=("scale",),
                fixed=("origin",),
            )
        )
        add(
            Case(
                "robot.letter_coordinates",
                lambda **k: robot.letter_coordinates(k["p"], robot.PANDA_PLANE),
                dict(p=robot.PANDA_PLANE.targets(_letters(1, 20)[0])),
                arrays=("p",),
                fixed=("p",),
            )
        )
    elif module == "motion":
        from assocvae.motion import BasisFeatures, Standardizer, weight_index

        bf = _fx("basis")
        qs = np.cumsum(rng.normal(size=(2, 100, 7)) * 0.01, 1)
        add(
            Case(
                "motion.BasisFeatures",
                lambda **k: BasisFeatures(k["kind"], k["n_basis"], k["n_steps"]).design,
                dict(kind="sigmoid", n_basis=5, n_steps=30),
                ints=("n_basis", "n_steps"),
            )
        )
        add(Case("motion.BasisFeatures.fit", lambda **k: bf.fit(k["q"], threads=1), dict(q=qs), arrays=("q",)))
        w = bf.fit(qs, threads=1)
        add(Case("motion.BasisFeatures.evaluate", lambda **k: bf.evaluate(k["w"], threads=1), dict(w=w), arrays=("w",)))
        add(
            Case(
                "motion.BasisFeatures.reconstruct",
                lambda **k: bf.reconstruct(k["q"], threads=1),
                dict(q=qs),
                arrays=("q",),
            )
        )
        x = rng.normal(size=(10, 4))
        st = _fx("std")
        add(
            Case(
                "motion.Standardizer.fit",
                lambda **k: Standardizer().fit(k["x"], k["min_std"]).std,
                dict(x=x, min_std=1e-12),
                arrays=("x",),
                floats=("min_std",),
            )
        )
        add(
            Case(
                "motion.Standardizer",
                lambda **k: Standardizer(k["mean"], k["std"]).std,
                dict(mean=x.mean(0), std=x.std(0)),
                arrays=("mean", "std"),
                fixed=("std",),
            )
        )
        add(
            Case(
                "motion.Standardizer.transform",
                lambda **k: st.transform(k["x"]),
                dict(x=x),
                arrays=("x",),
                fixed=("x",),
            )
        )
        add(
            Case(
                "motion.Standardizer.inverse_transform",
                lambda **k: st.inverse_transform(k["z"]),
                dict(z=x),
                arrays=("z",),
                fixed=("z",),
            )
        )
        add(
            Case(
                "motion.weight_index",
                weight_index,
                dict(joint=1, basis=2, n_basis=20),
                ints=("joint", "basis", "n_basis"),
                huge_ok=("joint", "basis", "n_basis"),
            )
        )
        add(Case("motion.Standardizer.load", Standardizer.load, dict(path=None)))
    elif module == "ilqr":
        from assocvae import ilqr, robot

        arm = _fx("arm")
        q0 = np.asarray(robot.WRITING_Q0, dtype=float)
        P = arm.position(np.repeat(q0[None], 6, 0) + np.linspace(0, 0.05, 6)[:, None])
        Q = np.repeat(q0[None], 6, 0) + np.linspace(0, 0.05, 6)[:, None]
        fast = ilqr.SolverOptions(max_iterations=2)
        add(
            Case(
                "ilqr.solve_writing",
                lambda **k: ilqr.solve_writing(arm, k["targets"], k["q_init"], options=fast, threads=1).q,
                dict(targets=P, q_init=Q),
                arrays=("targets", "q_init"),
                fixed=("targets", "q_init"),
            )
        )
        add(
            Case(
                "ilqr.write_letters",
                lambda **k: (
                    ilqr.write_letters(
                        k["uv"],
                        arm,
                        options=fast,
                        n_basis=k["n_basis"],
                        threads=1,
                        ik_max_iterations=k["ik_max_iterations"],
                    ).q
                ),
                dict(uv=_letters(1, 8)[0], n_basis=5, ik_max_iterations=50),
                arrays=("uv",),
                ints=("n_basis", "ik_max_iterations"),
                fixed=("uv",),
            )
        )
        x = np.r_[q0, np.zeros(7)]
        add(
            Case(
                "ilqr.writing_step",
                lambda **k: ilqr.writing_step(arm, k["targets"], k["t"], k["x"], k["u"], h=k["h"])["x_next"],
                dict(targets=P, t=1, x=x, u=np.zeros(7) + 0.1, h=1e-6),
                arrays=("targets", "x", "u"),
                ints=("t",),
                floats=("h",),
                fixed=("targets", "x", "u"),
            )
        )
        add(
            Case(
                "ilqr.WritingCost",
                lambda **k: (
                    ilqr.solve_writing(
                        arm,
                        P,
                        Q,
                        cost=ilqr.WritingCost(weights=k["weights"], effort=k["effort"], dt=k["dt"]),
                        options=fast,
                        threads=1,
                    ).q
                ),
                dict(weights=np.array([10.0, 10.0, 50.0]), effort=0.01, dt=0.01),
                arrays=("weights",),
                floats=("effort", "dt"),
                fixed=("weights",),
            )
        )
        add(
            Case(
                "ilqr.SolverOptions",
                lambda **k: (
                    ilqr.solve_writing(
                        arm,
                        P,
                        Q,
                        options=ilqr.SolverOptions(
                            max_iterations=k["max_iterations"], cost_tol=k["cost_tol"], mu_factor=k["mu_factor"]
                        ),
                        threads=1,
                    ).q
                ),
                dict(max_iterations=2, cost_tol=1e-7, mu_factor=1.6),
                ints=("max_iterations",),
                floats=("cost_tol", "mu_factor"),
            )
        )
    elif module == "motions_gen":
        from assocvae import data as data_mod
        from assocvae import motions_gen

        hs = _fx("hset").subset([0])
        add(
            Case(
                "motions_gen.generate_motions",
                lambda **k: (
                    motions_gen.generate_motions(
                        hs,
                        arm=_fx("arm"),
                        n_basis=k["n_basis"],
                        chunk_size=k["chunk_size"],
                        progress=False,
                        threads=1,
                        options=__import__("assocvae.ilqr").ilqr.SolverOptions(max_iterations=1),
                    ).xm
                ),
                dict(n_basis=20, chunk_size=4),
                ints=("n_basis", "chunk_size"),
                huge_ok=("chunk_size",),
            )
        )
        add(Case("motions_gen.MotionPairs.load", motions_gen.MotionPairs.load, dict(path=None)))
        one = data_mod.generate_synthetic(1, classes="a", seed=0, threads=1)
        add(
            Case(
                "motions_gen.augmented_pairs",
                lambda **k: (
                    motions_gen.augmented_pairs(
                        one, per_letter=k["per_letter"], seed=k["seed"], threads=1, progress=False
                    ).xm
                ),
                dict(per_letter=1, seed=0),
                ints=("per_letter", "seed"),
                huge_ok=("seed",),
            )
        )
        add(Case("motions_gen.load_handwriting", motions_gen.load_handwriting, dict(path=None)))
    elif module == "vae":
        from assocvae.vae import AssociativeVAE

        m = _fx("vae")
        xi = rng.random((5, 784), dtype=np.float32)
        xm = rng.normal(size=(5, 147))
        z = rng.normal(size=(5, 2)).astype(np.float32)
        add(
            Case(
                "vae.AssociativeVAE",
                lambda **k: (
                    AssociativeVAE(
                        image_dim=k["image_dim"],
                        latent_dim=k["latent_dim"],
                        image_hidden=(4,),
                        motion_hidden=(4,),
                        lr=k["lr"],
                        w_v=k["w_v"],
                        threads=1,
                    ).config
                ),
                dict(image_dim=784, latent_dim=2, lr=1e-3, w_v=50.0),
                ints=("image_dim", "latent_dim"),
                floats=("lr", "w_v"),
            )
        )
        add(
            Case(
                "vae.AssociativeVAE.fit",
                lambda **k: AssociativeVAE(
                    image_dim=784, motion_dim=147, latent_dim=2, image_hidden=(4,), motion_hidden=(4,), threads=1
                ).fit(k["images"], k["motions"], epochs=k["epochs"], batch_size=k["batch_size"], progress=False)[
                    "train"
                ],
                dict(images=xi, motions=xm, epochs=1, batch_size=4),
                arrays=("images", "motions"),
                ints=("epochs", "batch_size"),
                fixed=("images", "motions"),
                none_ok=("images", "motions"),
            )
        )
        for mod, x in (("image", xi), ("motion", xm)):
            nm = {"x": ("x", "motions")}  # the motion check after standardisation says "motions"
            add(
                Case(
                    f"vae.AssociativeVAE.encode[{mod}]",
                    (lambda md: lambda **k: m.encode(k["x"], md))(mod),
                    dict(x=x),
                    arrays=("x",),
                    fixed=("x",),
                    names=nm,
                )
            )
            add(
                Case(
                    f"vae.AssociativeVAE.reconstruct[{mod}]",
                    (lambda md: lambda **k: m.reconstruct(k["x"], md, k["n_samples"]))(mod),
                    dict(x=x, n_samples=0),
                    arrays=("x",),
                    ints=("n_samples",),
                    fixed=("x",),
                    names=nm,
                )
            )
            add(
                Case(
                    f"vae.AssociativeVAE.elbo[{mod}]",
                    (lambda md: lambda **k: m.elbo(k["x"], md, k["n_samples"]))(mod),
                    dict(x=x, n_samples=1),
                    arrays=("x",),
                    ints=("n_samples",),
                    fixed=("x",),
                    names=nm,
                )
            )
            add(
                Case(
                    f"vae.AssociativeVAE.decode[{mod}]",
                    (lambda md: lambda **k: m.decode(k["z"], md))(mod),
                    dict(z=z),
                    arrays=("z",),
                    fixed=("z",),
                )
            )
        add(
            Case(
                "vae.AssociativeVAE.image_to_motion",
                lambda **k: m.image_to_motion(k["images"], k["n_samples"]),
                dict(images=xi, n_samples=0),
                arrays=("images",),
                ints=("n_samples",),
                fixed=("images",),
            )
        )
        add(
            Case(
                "vae.AssociativeVAE.motion_to_image",
                lambda **k: m.motion_to_image(k["motions"], k["n_samples"]),
                dict(motions=xm, n_samples=0),
                arrays=("motions",),
                ints=("n_samples",),
                fixed=("motions",),
            )
        )
        add(
            Case(
                "vae.AssociativeVAE.evaluate",
                lambda **k: m.evaluate(k["images"], k["motions"]),
                dict(images=xi, motions=xm),
                arrays=("images", "motions"),
                fixed=("images", "motions"),
                none_ok=("images", "motions"),
                names={"motions": ("motions", "x")},
            )
        )
        add(Case("vae.AssociativeVAE.sample", lambda **k: m.sample(k["n"]), dict(n=3), ints=("n",)))
        add(Case("vae.AssociativeVAE.load", AssociativeVAE.load, dict(path=None)))
    elif module == "gmm":
        from assocvae.gmm import GMR, PCA, GaussianMixture, select_by_bic

        g, p, r = _fx("gmm"), _fx("pca"), _fx("gmr")
        X = rng.normal(size=(20, 3))
        add(
            Case(
                "gmm.GaussianMixture.fit",
                lambda **k: (
                    GaussianMixture(
                        k["n_components"], max_iter=k["max_iter"], tol=k["tol"], reg_covar=k["reg_covar"], seed=0
                    )
                    .fit(k["X"])
                    .means_
                ),
                dict(X=X, n_components=2, max_iter=20, tol=1e-3, reg_covar=1e-6),
                arrays=("X",),
                ints=("n_components", "max_iter"),
                floats=("tol", "reg_covar"),
            )
        )
        add(
            Case(
                "gmm.GaussianMixture(means_init)",
                lambda **k: (
                    GaussianMixture(
                        2,
                        means_init=k["means_init"],
                        weights_init=k["weights_init"],
                        covariances_init=k["covariances_init"],
                        seed=0,
                        max_iter=5,
                    )
                    .fit(X)
                    .means_
                ),
                dict(
                    means_init=X[:2],
                    weights_init=np.array([0.5, 0.5]),
                    covariances_init=np.stack([np.eye(3), np.eye(3)]),
                ),
                arrays=("means_init", "weights_init", "covariances_init"),
                fixed=("means_init", "weights_init", "covariances_init"),
            )
        )
        for meth in ("score_samples", "score", "predict_proba", "predict", "bic", "aic"):
            add(
                Case(
                    f"gmm.GaussianMixture.{meth}",
                    (lambda mt: lambda **k: getattr(g, mt)(k["X"]))(meth),
                    dict(X=X),
                    arrays=("X",),
                    fixed=("X",),
                )
            )
        add(
            Case(
                "gmm.GaussianMixture.sample",
                lambda **k: g.sample(k["n_samples"], seed=0),
                dict(n_samples=4),
                ints=("n_samples",),
            )
        )
        add(
            Case(
                "gmm.select_by_bic",
                lambda **k: select_by_bic(k["X"], [1, 2], progress=False, seed=0, max_iter=5)[1],
                dict(X=X),
                arrays=("X",),
            )
        )
        X4 = rng.normal(size=(20, 4))
        add(
            Case(
                "gmm.PCA.fit",
                lambda **k: PCA(k["variance"]).fit(k["X"]).components_,
                dict(X=X4, variance=0.9),
                arrays=("X",),
                floats=("variance",),
            )
        )
        add(Case("gmm.PCA.transform", lambda **k: p.transform(k["X"]), dict(X=X4), arrays=("X",), fixed=("X",)))
        add(
            Case(
                "gmm.PCA.inverse_transform",
                lambda **k: p.inverse_transform(k["Z"]),
                dict(Z=X4[:, :2]),
                arrays=("Z",),
                fixed=("Z",),
            )
        )
        add(
            Case(
                "gmm.GMR",
                lambda **k: GMR(g, k["in_dims"], k["out_dims"]).predict(X[:, :2]),
                dict(in_dims=np.array([0, 1]), out_dims=np.array([2])),
                arrays=("in_dims", "out_dims"),
            )
        )
        add(
            Case(
                "gmm.GMR.predict",
                lambda **k: r.predict(k["X_in"]),
                dict(X_in=X[:, :2]),
                arrays=("X_in",),
                fixed=("X_in",),
            )
        )
        add(
            Case(
                "gmm.GMR.predict_covariance",
                lambda **k: r.predict_covariance(k["X_in"]),
                dict(X_in=X[:, :2]),
                arrays=("X_in",),
                fixed=("X_in",),
            )
        )
        add(Case("gmm.GaussianMixture.load", GaussianMixture.load, dict(path=None)))
        add(Case("gmm.PCA.load", PCA.load, dict(path=None)))
    elif module == "baselines":
        from assocvae.baselines import PaperBaseline, fit_paper_baselines

        b = _fx("baseline")
        add(
            Case(
                "baselines.PaperBaseline.predict",
                lambda **k: b.predict(k["images"]),
                dict(images=rng.random((4, 6))),
                arrays=("images",),
                fixed=("images",),
            )
        )
        add(
            Case(
                "baselines.fit_paper_baselines",
                lambda **k: fit_paper_baselines(
                    k["images"],
                    k["motions"],
                    variants=("diag",),
                    candidates_diag=(2,),
                    max_iter=k["max_iter"],
                    progress=False,
                    threads=1,
                )["diag"].predict(k["images"][:3]),
                dict(images=rng.random((30, 5)), motions=rng.normal(size=(30, 2)), max_iter=10),
                arrays=("images", "motions"),
                ints=("max_iter",),
            )
        )
        add(Case("baselines.PaperBaseline.load", PaperBaseline.load, dict(path=None)))
        from assocvae.baselines import ClassMeanOracle, NearestNeighbourBaseline, nearest_neighbours

        ref = rng.random((12, 5))
        add(
            Case(
                "baselines.nearest_neighbours",
                lambda **k: nearest_neighbours(k["query"], k["reference"], k["k"]),
                dict(query=rng.random((3, 5)), reference=ref, k=2),
                arrays=("query", "reference"),
                ints=("k",),
                fixed=("query",),
            )
        )
        add(
            Case(
                "baselines.NearestNeighbourBaseline.fit",
                lambda **k: NearestNeighbourBaseline(k["k"]).fit(k["images"], k["motions"]).predict(k["images"][:2]),
                dict(images=ref, motions=rng.normal(size=(12, 3)), k=2),
                arrays=("images", "motions"),
                ints=("k",),
            )
        )
        nnb = NearestNeighbourBaseline(3, weights="distance").fit(ref, rng.normal(size=(12, 3)))
        add(
            Case(
                "baselines.NearestNeighbourBaseline.predict",
                lambda **k: nnb.predict(k["images"]),
                dict(images=rng.random((4, 5))),
                arrays=("images",),
                fixed=("images",),
            )
        )
        add(Case("baselines.NearestNeighbourBaseline.load", NearestNeighbourBaseline.load, dict(path=None)))
        add(
            Case(
                "baselines.ClassMeanOracle.fit",
                lambda **k: ClassMeanOracle().fit(k["motions"], list("aabbccddeeff")).means_,
                dict(motions=rng.normal(size=(12, 3))),
                arrays=("motions",),
                names={"motions": ("motions", "labels")},
            )
        )
        add(Case("baselines.ClassMeanOracle.load", ClassMeanOracle.load, dict(path=None)))
    elif module == "inkmatch":
        from assocvae import inkmatch

        m = _fx("vae")
        imgs = (rng.random((3, 784)) > 0.8).astype(np.float32)
        add(
            Case(
                "inkmatch.ink_distance",
                lambda **k: inkmatch.ink_distance(k["images_a"], k["images_b"], threshold=k["threshold"]),
                dict(images_a=imgs, images_b=imgs[::-1].copy(), threshold=0.5),
                arrays=("images_a", "images_b"),
                floats=("threshold",),
            )
        )
        add(
            Case(
                "inkmatch.match_ink",
                lambda **k: (
                    inkmatch.match_ink(
                        m,
                        k["images"],
                        _fx("basis"),
                        _fx("arm"),
                        iterations=k["iterations"],
                        samples=k["samples"],
                        spread=k["spread"],
                        threads=1,
                    ).motions
                ),
                dict(images=imgs, iterations=1, samples=4, spread=2.0),
                arrays=("images",),
                ints=("iterations", "samples"),
                floats=("spread",),
            )
        )
    elif module == "cem":
        from assocvae import cem

        m = _fx("vae")
        img = rng.random(784).astype(np.float32)
        mask = cem.quarter_mask(1).astype(np.float32).reshape(-1)
        add(
            Case(
                "cem.complete",
                lambda **k: (
                    cem.complete(
                        m,
                        k["image"],
                        k["mask"],
                        iterations=k["iterations"],
                        samples=k["samples"],
                        eta=k["eta"],
                        motion=False,
                    ).latent
                ),
                dict(image=img, mask=mask, iterations=2, samples=6, eta=10.0),
                arrays=("image", "mask"),
                ints=("iterations", "samples"),
                floats=("eta",),
                bool_ok=("mask",),
            )
        )
        add(
            Case(
                "cem.complete_batch",
                lambda **k: [
                    r.latent
                    for r in cem.complete_batch(
                        m, k["images"], k["masks"], iterations=2, samples=6, motion=False, threads=1
                    )
                ],
                dict(images=np.stack([img, img[::-1]]), masks=np.stack([mask, mask])),
                arrays=("images", "masks"),
                bool_ok=("masks",),
            )
        )
        add(
            Case(
                "cem.occlude",
                lambda **k: cem.occlude(k["images"], k["quarter"], fill=k["fill"]),
                dict(images=rng.random((3, 784)), quarter=np.array([0, 1, 2]), fill=0.0),
                arrays=("images", "quarter"),
                floats=("fill",),
                none_ok=("quarter",),
            )
        )
        add(
            Case(
                "cem.minimize",
                lambda **k: (
                    cem.minimize(
                        lambda x: (x**2).sum(1), k["mean0"], k["std0"], iterations=k["iterations"], samples=k["samples"]
                    ).x
                ),
                dict(mean0=np.ones(3), std0=np.ones(3), iterations=5, samples=8),
                arrays=("mean0", "std0"),
                ints=("iterations", "samples"),
                fixed=("mean0", "std0"),
            )
        )
        add(Case("cem.quarter_mask", cem.quarter_mask, dict(quarter=1, side=28), ints=("quarter", "side")))
    elif module == "inference":
        from assocvae import inference
        from assocvae.inference import trace

        m = _fx("vae")
        imgs = np.asarray(_fx("hset").images[:2], np.float32).reshape(2, 784)
        start = trace.rule_path(imgs)
        add(
            Case(
                "inference.trace.fit_path",
                lambda **k: trace.fit_path(
                    k["images"], k["start"], iterations=k["iterations"], radius=k["radius"], points=k["points"]
                ),
                dict(images=imgs, start=start, iterations=2, radius=0.8, points=50),
                arrays=("images", "start"),
                fixed=("images", "start"),
                ints=("iterations", "points"),
                floats=("radius",),
            )
        )
        add(
            Case(
                "inference.trace.path_ink_cost",
                lambda **k: trace.path_ink_cost(k["paths"], k["images"]),
                dict(paths=start, images=imgs),
                arrays=("paths", "images"),
                fixed=("paths", "images"),
            )
        )
        add(
            Case(
                "inference.trace.ink_points",
                lambda **k: trace.ink_points(k["images"], threshold=k["threshold"]).count,
                dict(images=imgs, threshold=0.15),
                arrays=("images",),
                fixed=("images",),
                floats=("threshold",),
            )
        )
        add(
            Case(
                "inference.follow_ink",
                lambda **k: (
                    inference.follow_ink(
                        k["images"], k["prior"], _fx("basis"), _fx("arm"), iterations=k["iterations"], threads=1
                    ).motions
                ),
                dict(images=imgs, prior=m.image_to_motion(imgs), iterations=2),
                arrays=("images", "prior"),
                fixed=("images", "prior"),
                ints=("iterations",),
            )
        )
        add(
            Case(
                "inference.trace_without_model",
                lambda **k: (
                    inference.trace_without_model(
                        k["images"], _fx("basis"), _fx("arm"), iterations=k["iterations"], threads=1
                    ).motions
                ),
                dict(images=imgs, iterations=2),
                arrays=("images",),
                fixed=("images",),
                ints=("iterations",),
            )
        )
        add(
            Case(
                "inference.image_to_motion",
                lambda **k: (
                    inference.image_to_motion(
                        k["images"], m, arm=_fx("arm"), features=_fx("basis"), trace=k["trace"], threads=1
                    ).xm
                ),
                dict(images=imgs, trace=2),
                arrays=("images",),
                paths_ok=("images",),
                names={"images": ("images", "image")},
            )
        )
    elif module == "reader":
        from assocvae import reader

        imgs = np.asarray(_fx("hset").images, np.float32).reshape(len(_fx("hset").images), 784)
        labels = np.asarray(_fx("hset").labels)
        fitted = reader.LetterReader(hidden=8, epochs=1, seed=0).fit(imgs, labels)
        add(
            Case(
                "reader.LetterReader.fit",
                lambda **k: (
                    reader.LetterReader(hidden=k["hidden"], epochs=k["epochs"]).fit(k["images"], labels).classes_
                ),
                dict(images=imgs, hidden=8, epochs=1),
                arrays=("images",),
                fixed=("images",),
                ints=("hidden", "epochs"),
            )
        )
        add(
            Case(
                "reader.LetterReader.predict",
                lambda **k: fitted.predict(k["images"]),
                dict(images=imgs[:3]),
                arrays=("images",),
                fixed=("images",),
            )
        )
        add(
            Case(
                "reader.hog_features",
                lambda **k: reader.hog_features(k["images"], blur=k["blur"]),
                dict(images=imgs[:3], blur=0.8),
                arrays=("images",),
                fixed=("images",),
                floats=("blur",),
            )
        )
        add(Case("reader.glyph", lambda **k: reader.glyph(k["labels"]), dict(labels=labels[:3])))
    elif module == "imageio":
        from assocvae import imageio

        img = np.zeros((40, 30), dtype=np.float32)
        img[10:30, 12:16] = 1.0
        add(
            Case(
                "imageio.preprocess_image",
                lambda **k: imageio.preprocess_image(k["image"], size=k["size"]),
                dict(image=img, size=28),
                arrays=("image",),
                ints=("size",),
            )
        )
        add(Case("imageio.training_stroke_width", imageio.training_stroke_width, dict(size=28), ints=("size",)))
        add(Case("imageio.load_image", imageio.load_image, dict(path=None)))
        add(
            Case(
                "imageio.decode_image",
                lambda **k: imageio.decode_image(k["data"]),
                dict(data=_letter_png()),
                blobs=("data",),
                names={"data": "image"},
            )
        )
        add(Case("imageio.load_letter_images", imageio.load_letter_images, dict(paths=None)))
    elif module == "pipeline":
        from assocvae import pipeline

        m = _fx("vae")
        add(
            Case(
                "pipeline.image_to_motion",
                lambda **k: (
                    pipeline.image_to_motion(k["images"], m, arm=_fx("arm"), features=_fx("basis"), threads=1).xm
                ),
                dict(images=np.random.default_rng(2).random((2, 784), dtype=np.float32)),
                arrays=("images",),
                paths_ok=("images",),
                names={"images": ("images", "image")},
            )
        )
        add(
            Case(
                "pipeline.RunConfig.validate",
                lambda **k: pipeline.RunConfig(
                    per_class=k["per_class"], epochs=k["epochs"], lr=k["lr"], latent_dim=k["latent_dim"]
                ).validate(),
                dict(per_class=2, epochs=1, lr=1e-3, latent_dim=2),
                ints=("per_class", "epochs", "latent_dim"),
                floats=("lr",),
            )
        )
        add(Case("pipeline.load_skill", pipeline.load_skill, dict(path=None)))
    elif module == "experiments":
        from assocvae import experiments

        arm, bf = _fx("arm"), _fx("basis")
        xm = rng.normal(size=(3, 147)) * 0.01
        paths = experiments.motion_paths(xm, bf, arm, threads=1)
        add(
            Case(
                "experiments.basis_error",
                experiments.basis_error,
                dict(pred_xm=xm, true_xm=xm + 0.1),
                arrays=("pred_xm", "true_xm"),
                fixed=("pred_xm", "true_xm"),
            )
        )
        add(
            Case(
                "experiments.motion_paths",
                lambda **k: experiments.motion_paths(k["xm"], bf, arm, threads=1),
                dict(xm=xm),
                arrays=("xm",),
                fixed=("xm",),
            )
        )
        add(
            Case(
                "experiments.cartesian_error_mm",
                lambda **k: experiments.cartesian_error_mm(k["pred_xm"], k["true_paths"], bf, arm, threads=1),
                dict(pred_xm=xm, true_paths=paths),
                arrays=("pred_xm", "true_paths"),
                fixed=("pred_xm", "true_paths"),
            )
        )
        add(
            Case(
                "experiments.score_predictions",
                lambda **k: experiments.score_predictions(
                    "m", k["pred_xm"], k["true_xm"], k["true_paths"], bf, arm
                ).to_dict(),
                dict(pred_xm=xm, true_xm=xm + 0.01, true_paths=paths),
                arrays=("pred_xm", "true_xm", "true_paths"),
                fixed=("pred_xm", "true_xm", "true_paths"),
            )
        )
        add(
            Case(
                "experiments.shape_error_mm",
                experiments.shape_error_mm,
                dict(pred_paths=paths, true_paths=paths + 0.001),
                arrays=("pred_paths", "true_paths"),
                fixed=("pred_paths", "true_paths"),
            )
        )
        add(
            Case(
                "experiments.dtw_mm",
                lambda **k: experiments.dtw_mm(k["pred_paths"], k["true_paths"], points=k["points"]),
                dict(pred_paths=paths, true_paths=paths + 0.001, points=50),
                arrays=("pred_paths", "true_paths"),
                fixed=("pred_paths", "true_paths"),
                ints=("points",),
            )
        )
        add(
            Case(
                "experiments.writing_plane_mm",
                experiments.writing_plane_mm,
                dict(paths=paths),
                arrays=("paths",),
                fixed=("paths",),
            )
        )
        add(
            Case(
                "experiments.letter_size_mm",
                experiments.letter_size_mm,
                dict(paths=paths),
                arrays=("paths",),
                fixed=("paths",),
            )
        )
        add(
            Case(
                "experiments.render_paths",
                lambda **k: experiments.render_paths(k["paths"], threads=1),
                dict(paths=paths),
                arrays=("paths",),
                fixed=("paths",),
            )
        )
        imgs = rng.random((3, 784))
        add(
            Case(
                "experiments.ink_iou",
                experiments.ink_iou,
                dict(images_a=imgs, images_b=imgs[::-1].copy()),
                arrays=("images_a", "images_b"),
                fixed=("images_a", "images_b"),
            )
        )
        add(
            Case(
                "experiments.blur_images",
                lambda **k: experiments.blur_images(k["images"], k["sigma"]),
                dict(images=imgs, sigma=1.5),
                arrays=("images",),
                floats=("sigma",),
            )
        )
        add(
            Case(
                "experiments.LetterClassifier.fit",
                lambda **k: (
                    experiments.LetterClassifier(k["k"], embedding="pixels")
                    .fit(k["images"], list("abcabc"))
                    .predict(k["images"][:2])
                ),
                dict(images=rng.random((6, 784)), k=2),
                arrays=("images",),
                ints=("k",),
                names={"images": ("images", "labels", "k")},
            )
        )
    elif module == "plots":
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from assocvae import plots

        def closing(f):
            def run(**k):
                fig = f(**k)
                out = [np.asarray(a.images[0].get_array()) if a.images else None for a in fig.axes[:1]]
                plt.close(fig)
                return out

            return run

        imgs = rng.random((4, 784)).astype(np.float32)
        paths = rng.normal(size=(4, 20, 3))
        add(
            Case(
                "plots.image_grid",
                closing(lambda **k: plots.image_grid(k["images"], ncols=k["ncols"])),
                dict(images=imgs, ncols=2),
                arrays=("images",),
                ints=("ncols",),
            )
        )
        add(
            Case(
                "plots.motion_from_images_figure",
                closing(lambda **k: plots.motion_from_images_figure(k["images"], {"vae": k["paths"]})),
                dict(images=imgs, paths=paths),
                arrays=("images", "paths"),
                fixed=("paths",),
                names={"paths": "paths_by_model"},
            )
        )
        add(
            Case(
                "plots.model_comparison_figure",
                closing(lambda **k: plots.model_comparison_figure({"vae": k["errors"]})),
                dict(errors=rng.random(5)),
                arrays=("errors",),
                names={"errors": "errors_by_model"},
            )
        )
        add(
            Case(
                "plots.latent_grid_figure",
                closing(lambda **k: plots.latent_grid_figure(k["images"], k["paths"], nrows=2, ncols=2)),
                dict(images=imgs, paths=paths),
                arrays=("images", "paths"),
                fixed=("paths",),
            )
        )
        add(
            Case(
                "plots.latent_scatter_figure",
                closing(lambda **k: plots.latent_scatter_figure({"image": k["codes"]}, ["a", "b", "c", "d"])),
                dict(codes=rng.normal(size=(4, 2))),
                arrays=("codes",),
                names={"codes": "codes_by_modality"},
            )
        )
        add(
            Case(
                "plots.training_curve_figure",
                closing(lambda **k: plots.training_curve_figure({"train": {"total": k["total"]}})),
                dict(total=rng.random(5) + 1),
                arrays=("total",),
                names={"total": "history"},
            )
        )
        add(
            Case(
                "plots.principal_plane",
                lambda **k: plots.principal_plane(k["codes"], n=k["n"]),
                dict(codes=rng.normal(size=(6, 3)), n=3),
                arrays=("codes",),
                ints=("n",),
            )
        )
        add(
            Case(
                "plots.occlusion_figure",
                closing(
                    lambda **k: plots.occlusion_figure(k["occluded"], k["snapshots"], k["paths"], iterations=(0, 1))
                ),
                dict(occluded=imgs[:2], snapshots=rng.random((2, 2, 784)).astype(np.float32), paths=paths[:2]),
                arrays=("occluded", "snapshots", "paths"),
            )
        )
    elif module == "app":
        from assocvae import app
        from assocvae.cem import quarter_mask

        svc = app.MotionService(_fx("vae"), _fx("basis"), _fx("arm"), threads=1)
        png = _letter_png()
        mask = quarter_mask(1)
        add(
            Case(
                "app.image_from_upload",
                lambda **k: app.image_from_upload(k["data"]),
                dict(data=png),
                blobs=("data",),
                names={"data": "image"},
            )
        )
        add(
            Case(
                "app.parse_mask",
                lambda **k: app.parse_mask(k["mask"]),
                dict(mask=mask),
                arrays=("mask",),
                fixed=("mask",),
                bool_ok=("mask",),
            )
        )
        add(
            Case(
                "app.MotionService.motion",
                lambda **k: svc.motion(k["data"])["path"],
                dict(data=png),
                blobs=("data",),
                names={"data": "image"},
            )
        )
        add(
            Case(
                "app.MotionService.complete",
                lambda **k: svc.complete(k["data"], k["mask"], iterations=k["iterations"], samples=k["samples"])[
                    "path"
                ],
                dict(data=png, mask=mask, iterations=3, samples=4),
                blobs=("data",),
                arrays=("mask",),
                fixed=("mask",),
                bool_ok=("mask",),
                ints=("iterations", "samples"),
                names={"data": "image"},
            )
        )
    else:  # pragma: no cover
        raise KeyError(module)
    return C


def _letter_png() -> bytes:
    """A drawn ring as the web app receives it (PNG, black ink on white)."""
    import cv2

    img = np.full((64, 64), 255, np.uint8)
    cv2.ellipse(img, (32, 32), (16, 20), 0, 30, 330, 0, 3)
    return cv2.imencode(".png", img)[1].tobytes()


# Public names with no numeric input to corrupt (records, exceptions, constants) or
# whose only inputs are paths / parsed text (covered by the loaders' corrupt-file rows
# and by the fuzz harnesses in tests/fuzz).
EXEMPT = {
    "data": {
        "Sample": "record",
        "Item": "record",
        "single_stroke": "takes Sample records",
        "download_uji": "network; url/opener are not numeric",
        "UJI_URL": "constant",
        "UNIPEN_CATEGORIES": "constant",
        "TEMPLATES": "constant",
        "SYNTHETIC_CLASSES": "constant",
        "D_RANGE": "constant",
        "ANGLE_RANGE": "constant",
        "SPAN_RANGE": "constant",
    },
    "robot": {
        "IKReport": "record",
        "UnreachableTargetError": "exception",
        "baxter_right_urdf": "no arguments",
        "Chain": "record",
        "Segment": "record",
        "URDFError": "exception",
        "WRITING_Q0": "constant",
        "WRITING_ORIGIN": "constant",
        "WRITING_SCALE": "constant",
        "writing_orientation": "takes an Arm",
        "MissingRobotDataError": "exception",
        "ArmMismatchError": "exception",
        "panda_urdf": "no arguments",
        "PANDA_TIP_OFFSET": "constant",
        "ROBOTS": "constant",
        "DEFAULT_ROBOT": "constant",
        "BAXTER_PLANE": "constant",
        "PANDA_PLANE": "constant",
        "arm_for": "takes a robot name: another is a ValueError naming the known ones (tests/test_panda.py)",
        "arm_record": "takes an Arm (anything else: TypeError)",
        "check_arm": "takes an arm record and an Arm (tests/test_panda.py)",
        "recorded_arm": "takes a file's metadata: malformed records are ValueErrors (tests/test_panda.py)",
        "robot_name_of": "takes a file's metadata (as recorded_arm)",
        "legacy_record": "no arguments",
    },
    "motion": {},
    "ilqr": {"WritingSolution": "record", "STOP_REASONS": "constant", "LETTER_UNITS": "constant"},
    "motions_gen": {},
    "vae": {
        "ModelLock": "a lock: no numeric inputs (tests/test_vae.py covers its refusals)",
        "TrainingDiverged": "exception",
        "MODALITIES": "constant",
        "FILE_KIND": "constant",
        "FILE_VERSION": "constant",
    },
    "gmm": {"ConvergenceWarning": "warning", "RegularizationWarning": "warning"},
    "baselines": {"VARIANTS": "constant"},
    "cem": {
        "CompletionResult": "record",
        "MinimizeResult": "record",
        "IMAGE_SIDE": "constant",
        "DEFAULT_ETA": "constant",
        "CompletionSettings": "the keyword settings' type; an unknown name is a TypeError (tests/test_cem_vae.py)",
        "COMPLETION_DEFAULTS": "constant",
    },
    "inkmatch": {
        "InkMatch": "record",
        "DEFAULT_ITERATIONS": "constant",
        "DEFAULT_HEIGHT": "constant",
    },
    "inference": {
        "follow": "submodule: its names are the cases inference.follow_ink / trace_without_model",
        "InkTrace": "record",
        "MotionFromImage": "record",
    },
    "reader": {"GLYPH_GROUPS": "constant"},
    "imageio": {
        "image_size": "reads a header from file bytes; unknown or truncated ones give None (tests/test_imageio.py)",
        "MAX_PIXELS": "constant",
        "WORK_SIDE": "constant",
    },
    "pipeline": {
        "DataSettings": "a section of RunConfig: checked by RunConfig.validate (row)",
        "ModelSettings": "a section of RunConfig: checked by RunConfig.validate (row)",
        "BaselineSettings": "a section of RunConfig: checked by RunConfig.validate (row)",
        "EvaluationSettings": "a section of RunConfig: checked by RunConfig.validate (row)",
        "RuntimeSettings": "a section of RunConfig: checked by RunConfig.validate (row)",
        "SECTIONS": "constant",
        "RunResult": "record",
        "run_main_job": "whole run; its RunConfig is validated (row)",
        "MotionFromImage": "record",
        "save_skill": "takes a model; file kind checked on load",
        "skill_meta": "takes a basis configuration and an Arm or robot name (as load_skill's arm)",
        "dataset_samples": "takes a RunConfig (validated: row); tests/test_cluster.py checks its rows",
        **{
            name: "a stage of run_main_job: takes a RunConfig (validated: row) and stage records"
            for name in (
                "prepare_data",
                "generate_pairs",
                "fit_models",
                "evaluate_models",
                "complete_occluded",
                "make_figures",
            )
        },
        **{
            name: "record"
            for name in ("DataStage", "MotionsStage", "FittedModel", "ModelsStage", "EvaluationStage", "CemStage")
        },
        "RUN_LATENT_DIM": "constant",
    },
    "experiments": {"ModelScore": "record", "figure5_table": "takes ModelScore records"},
    "plots": {"save_figure": "takes a figure", "plot_letter_3d": "takes an axes; same checks as paths"},
    "app": {
        "create_app": "the HTTP layer (needs the app extra): its bad requests are tests/test_app_api.py::BAD",
        "EmptyDrawingError": "exception",
        "MAX_IMAGE_SIDE": "constant",
        "CEM_LIMITS": "constant",
    },
}


def uncovered(module: str, cases: list[Case]) -> list[str]:
    """Public names of ``module`` with neither a case nor an exemption."""
    import importlib

    mod = importlib.import_module(f"assocvae.{module}")
    labels = {c.func.split("[")[0].split("(")[0] for c in cases}
    have = {lab.split(".")[1] for lab in labels}
    return [n for n in mod.__all__ if n not in have and n not in EXEMPT[module]]


# --------------------------------------------------------------- variants
def _strings(g):
    return np.full(g.shape, "x", dtype=object if g.size == 0 else "<U1")


def _variants(case: Case):
    """Yield (arg, label, value, expectation) with expectation 'error', 'same' or 'huge'."""
    for a in case.blobs:
        g = bytes(case.good[a])
        yield a, "None", None, "error"
        yield a, "string", "abc", "error"
        yield a, "integer", 123, "error"
        yield a, "array of the bytes", np.frombuffer(g, np.uint8).copy(), "error"
        yield a, "empty bytes", b"", "error"
        yield a, "garbage bytes", bytes(range(256)) * 4, "error"
        yield a, "text", b"not an image\n", "error"
        yield a, "truncated file", g[: len(g) // 2], "error"
        yield a, "file header only", g[:24], "error"
        yield a, "bytearray", bytearray(g), "same"
        yield a, "memoryview", memoryview(g), "same"
    for a in case.arrays:
        g = np.asarray(case.good[a])
        yield a, "None", None, "same" if a in case.none_ok else "error"
        yield a, "string", "abc", "missing" if a in case.paths_ok else "error"
        yield a, "strings array", _strings(g), "error"
        yield a, "object array", np.array([object()] * max(g.size, 1), dtype=object), "error"
        yield a, "ragged list", [[1.0, 2.0], [3.0]], "error"
        yield a, "complex", g.astype(np.complex128) + 1j, "error"
        if a not in case.bool_ok:
            yield a, "bool", g.astype(bool), "error"
        yield a, "extra dims", g.reshape(g.shape + (1, 1)), "error"
        if a in case.fixed and g.ndim >= 1:
            yield a, "last axis +1", np.concatenate([g, g[..., :1]], axis=-1), "error"
        if g.dtype.kind == "f":
            for lab, v in (("NaN", np.nan), ("+Inf", np.inf), ("-Inf", -np.inf)):
                b = g.copy()
                b.flat[b.size // 2] = v
                yield a, lab, b, "error"
            yield a, "huge (1e300)", np.full_like(g, 1e300, dtype=np.float64), "error"
        if a not in case.empty_ok:
            yield a, "empty", np.zeros((0,) + g.shape[1:], dtype=g.dtype), "error"
        if g.ndim >= 1 and g.size > 1:
            yield a, "Fortran order", np.asfortranarray(g), "same"
            big = np.repeat(g[..., None], 2, axis=-1)
            big[..., 1] = 0  # interleaved garbage
            yield a, "non-contiguous view", big[..., 0], "same"
            if g.ndim >= 2:
                yield a, "reversed strides", g[::-1][::-1], "same"
        if g.dtype != np.float32 and g.dtype.kind == "f":
            yield a, "float32 input", g.astype(np.float32), "close"
        elif g.dtype == np.float32:
            yield a, "float64 input", g.astype(np.float64), "close"
    for a in case.ints:
        yield a, "string", "3", "error"
        yield a, "float", 2.5, "error"
        yield a, "bool", True, "error"
        yield a, "None", None, "error"
        yield a, "negative", -1, "error"
        if a not in case.huge_ok:
            yield a, f"huge ({HUGE_INT:.0e})", HUGE_INT, "error"
        yield a, "numpy int", np.int64(case.good[a]), "same"
    for a in case.floats:
        yield a, "string", "0.5", "error"
        yield a, "NaN", float("nan"), "error"
        yield a, "Inf", float("inf"), "error"
        yield a, "complex", 1j, "error"
        yield a, "None", None, "error"
        yield a, "numpy float", np.float64(case.good[a]), "same"


def _flatten(x, out):
    if isinstance(x, np.ndarray):
        out.append(np.asarray(x))
    elif isinstance(x, dict):
        for k in sorted(x, key=str):
            _flatten(x[k], out)
    elif isinstance(x, (list, tuple)):
        for v in x:
            _flatten(v, out)
    elif dataclasses.is_dataclass(x):
        for f in dataclasses.fields(x):
            _flatten(getattr(x, f.name), out)
    elif isinstance(x, (int, float, np.number)):
        out.append(np.asarray(x))
    elif x is None or isinstance(x, (str, bool)):
        out.append(x)
    else:
        for _name, v in sorted(vars(x).items()) if hasattr(x, "__dict__") else ():
            if isinstance(v, (np.ndarray, float, int)):
                out.append(np.asarray(v))
    return out


def _same(a, b, close=False):
    fa, fb = _flatten(a, []), _flatten(b, [])
    if len(fa) != len(fb):
        return False
    for x, y in zip(fa, fb):
        if isinstance(x, np.ndarray) != isinstance(y, np.ndarray):
            return False
        if isinstance(x, np.ndarray):
            if x.shape != y.shape:
                return False
            if close:
                if x.dtype.kind in "fc" and not np.allclose(x, y, rtol=1e-3, atol=1e-4, equal_nan=True):
                    return False
            elif not np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"):
                return False
        elif x != y:
            return False
    return True


def _finite(x):
    return all(
        not isinstance(v, np.ndarray) or v.dtype.kind not in "fc" or np.all(np.isfinite(v)) for v in _flatten(x, [])
    )


def _call(case, kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return case.call(**kwargs)


def run_case(case: Case) -> list[dict]:
    """All rows of one case: {func, arg, input, expect, outcome, ok, detail}."""
    rows = []
    if not case.arrays and not case.ints and not case.floats and not case.blobs:  # file / text readers
        return _reader_rows(case)
    try:
        ref = _call(case, dict(case.good))
    except Exception as exc:  # the good call itself must work
        return [
            dict(
                func=case.func,
                arg="-",
                input="good arguments",
                expect="result",
                outcome=f"{type(exc).__name__}",
                ok=False,
                detail=str(exc)[:200],
            )
        ]
    for arg, label, value, expect in _variants(case):
        kw = dict(case.good)
        kw[arg] = value
        names = case.names.get(arg, arg)
        names = (names,) if isinstance(names, str) else tuple(names)
        if label in ("last axis +1", "empty"):  # a mismatch may rightly name the other argument
            names += tuple(case.arrays)
        try:
            out = _call(case, kw)
        except FileNotFoundError as exc:
            rows.append(
                dict(
                    func=case.func,
                    arg=arg,
                    input=label,
                    expect=expect,
                    outcome="FileNotFoundError",
                    ok=expect == "missing",
                    detail=str(exc)[:160],
                )
            )
            continue
        except (ValueError, TypeError) as exc:
            msg = str(exc)
            named = any(n in msg for n in names)
            ok = expect in ("error", "huge") and named
            outcome = f"{type(exc).__name__}" + ("" if named else " (argument not named)")
            if expect in ("same", "close"):
                outcome = f"refused: {type(exc).__name__}"
            rows.append(
                dict(func=case.func, arg=arg, input=label, expect=expect, outcome=outcome, ok=ok, detail=msg[:160])
            )
            continue
        except MemoryError:
            rows.append(
                dict(func=case.func, arg=arg, input=label, expect=expect, outcome="MemoryError", ok=False, detail="")
            )
            continue
        except Exception as exc:
            rows.append(
                dict(
                    func=case.func,
                    arg=arg,
                    input=label,
                    expect=expect,
                    outcome=type(exc).__name__,
                    ok=False,
                    detail=str(exc)[:160],
                )
            )
            continue
        if expect == "same" and label == "None":
            ok, outcome = True, "accepted (None is the default)"
        elif expect == "same":
            ok = _same(out, ref)
            outcome = "accepted, same result" if ok else "accepted, DIFFERENT result"
        elif expect == "close":
            ok = _same(out, ref, close=True)
            outcome = "accepted, same result (tol)" if ok else "accepted, DIFFERENT result"
        elif expect == "huge":
            ok = _finite(out)
            outcome = "accepted, finite result" if ok else "accepted, NaN/Inf result"
        else:
            ok, outcome = False, "accepted (should be refused)"
        rows.append(dict(func=case.func, arg=arg, input=label, expect=expect, outcome=outcome, ok=ok, detail=""))
    return rows


def _reader_rows(case: Case) -> list[dict]:
    """Text parsers and file loaders: wrong types, missing files, garbage, truncated, wrong kind."""
    rows = []
    key = next(iter(case.good))
    tmp = _fx("tmp")
    garbage = tmp / "garbage.npz"
    garbage.write_bytes(b"PK\x03\x04" + bytes(range(256)) * 4)
    text = tmp / "text.npz"
    text.write_text("not a model\n")
    empty = tmp / "empty.npz"
    empty.write_bytes(b"")
    # a valid bundle of another kind, and a truncated copy of it
    from assocvae import _io

    other = tmp / "other.npz"
    _io.save_bundle(other, {"a": np.zeros(3)}, kind="something-else", version=1)
    trunc = tmp / "trunc.npz"
    trunc.write_bytes(other.read_bytes()[: other.stat().st_size // 2])
    variants = [("integer", 123, "error"), ("list", [1, 2], "error")]
    if key in ("text",):
        variants += [("binary noise", bytes(range(256)), "parse"), ("empty", "", "parse"), ("None", None, "error")]
    else:
        variants += [
            ("missing file", tmp / "nope.npz", "missing"),
            ("empty file", empty, "error"),
            ("garbage bytes", garbage, "error"),
            ("text file", text, "error"),
            ("truncated bundle", trunc, "error"),
            ("other kind of bundle", other, "error"),
            ("directory", tmp, "error"),
        ]
        if case.good[key] is None:
            variants.append(("None", None, "error"))
        if case.func == "data.load_uji":  # a text format: an empty or foreign file may parse to nothing
            variants = [
                (lab, v, "parse" if lab in ("empty file", "garbage bytes", "text file") else e)
                for lab, v, e in variants
            ]
    for label, value, expect in variants:
        kw = dict(case.good)
        kw[key] = value
        try:
            out = _call(case, kw)
        except FileNotFoundError as exc:
            ok = expect == "missing" or (expect == "error" and key in ("root",))
            rows.append(
                dict(
                    func=case.func,
                    arg=key,
                    input=label,
                    expect=expect,
                    outcome="FileNotFoundError",
                    ok=ok or expect == "error" and isinstance(value, Path),
                    detail=str(exc)[:160],
                )
            )
            continue
        except (ValueError, TypeError, IsADirectoryError, PermissionError) as exc:
            ok = expect in ("error", "parse", "missing")
            rows.append(
                dict(
                    func=case.func,
                    arg=key,
                    input=label,
                    expect=expect,
                    outcome=type(exc).__name__,
                    ok=ok,
                    detail=str(exc)[:160],
                )
            )
            continue
        except Exception as exc:
            rows.append(
                dict(
                    func=case.func,
                    arg=key,
                    input=label,
                    expect=expect,
                    outcome=type(exc).__name__,
                    ok=False,
                    detail=str(exc)[:160],
                )
            )
            continue
        ok = expect == "parse"
        rows.append(
            dict(
                func=case.func,
                arg=key,
                input=label,
                expect=expect,
                outcome="accepted" + (f" ({len(out)} items)" if hasattr(out, "__len__") else ""),
                ok=ok,
                detail="",
            )
        )
    return rows


def run_module(module: str) -> dict:
    """Every row of ``module`` plus the public names left uncovered."""
    cases = _cases(module)
    rows = []
    for c in cases:
        rows.extend(run_case(c))
    return {"module": module, "rows": rows, "uncovered": uncovered(module, cases)}


if __name__ == "__main__":  # python tests/bad_inputs_cases.py <module> <out.json>
    result = run_module(sys.argv[1])
    Path(sys.argv[2]).write_text(json.dumps(result))
