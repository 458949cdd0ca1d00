"""Every setting has one definition: the engine's option structs.

Reads the defaults of the bound C++ structs and those of the Python layer
(dataclass fields, keyword defaults) and checks that they agree, and that a
bad setting is refused by the engine's validate() with its name.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import pickle

import numpy as np
import pytest
from assocvae import _core, cem, gmm, ilqr, pipeline
from assocvae._settings import engine_of
from assocvae.robot import Arm
from assocvae.vae import AssociativeVAE


def _fields(engine) -> dict:
    """Public data attributes of a bound settings object."""
    out = {}
    for name in dir(engine):
        if name.startswith("_"):
            continue
        v = getattr(engine, name)
        if not callable(v):
            out[name] = v
    return out


def _defaults(fn) -> dict:
    return {
        k: p.default for k, p in inspect.signature(fn).parameters.items() if p.default is not inspect.Parameter.empty
    }


def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return list(a) == list(b)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize(
    "py_cls,engine_cls", [(ilqr.SolverOptions, _core.ilqr.Options), (ilqr.WritingCost, _core.ilqr.WritingCost)]
)
def test_ilqr_dataclasses_are_the_engine_structs(py_cls, engine_cls):
    engine = _fields(engine_cls())
    py = dataclasses.asdict(py_cls())
    assert set(py) == set(engine)
    for k, v in engine.items():
        assert _same(py[k], v), (k, py[k], v)
    # the options reach the engine as given, and stay plain (picklable) values
    assert _fields(engine_of(py_cls(), engine_cls)) == engine
    assert pickle.loads(pickle.dumps(py_cls())) == py_cls()


def test_ilqr_defaults_are_the_papers():
    o = _core.ilqr.Options()
    assert o.max_iterations == 25 and o.regularisation == "state"
    assert o.mu_init == 1.0 and o.mu_factor == 1.2


def test_cem_keyword_defaults_are_the_engines():
    c = _core.cem.CompletionOptions()
    o = c.cem
    want = {k: v for k, v in _fields(o).items() if k not in ("elite", "elite_count")}
    want.update(eta=c.eta, initial_std=c.initial_std, distance=c.distance, snapshot=c.snapshot)
    # complete and complete_batch take these as keywords (CompletionSettings), defaults in one place
    d = cem.COMPLETION_DEFAULTS
    assert set(cem.CompletionSettings.__annotations__) == set(d) == set(want) | {"elite"}
    for k, v in want.items():
        assert _same(d[k], v), ("COMPLETION_DEFAULTS", k, d[k], v)
    assert d["elite"] is None and o.elite == 0  # both spell "samples // 4, at least 2"
    d = _defaults(cem.minimize)
    for k, v in want.items():
        if k in d:
            assert _same(d[k], v), ("minimize", k, d[k], v)
    assert cem.DEFAULT_ETA == c.eta


def test_vae_keyword_defaults_are_the_engines():
    d = _defaults(AssociativeVAE.__init__)
    arch, train = _fields(_core.vae.Architecture()), _fields(_core.vae.TrainOptions())
    for k, v in arch.items():
        assert _same(d[k], v), (k, d[k], v)
    for k, v in train.items():
        if k in d:
            assert _same(d[k], v), (k, d[k], v)
    assert _defaults(AssociativeVAE.fit)["batch_size"] == train["batch_size"]
    cfg = AssociativeVAE(image_hidden=(4,), motion_hidden=(4,)).config
    for k in ("w_v", "w_m", "assoc_weight", "assoc", "lr", "threads", "kl_weight_v", "kl_weight_m"):
        assert _same(cfg[k], train[k]), k


def test_gmm_keyword_defaults_are_the_engines():
    d = _defaults(gmm.GaussianMixture.__init__)
    for k, v in _fields(_core.gmm.FitOptions()).items():
        if k == "seed":  # None: a fresh seed per fit, as scikit-learn's random_state
            assert d[k] is None
            continue
        assert _same(d[k], v), (k, d[k], v)


def test_ik_defaults_are_the_engines():
    ik = _fields(_core.robot.IkOptions())
    d = _defaults(Arm.ik_paths)
    for k in ("max_iterations", "orientation_weight", "damping", "max_step"):
        assert _same(d[k], ik[k]), k
    assert math.isclose(d["position_tolerance_mm"] * 1e-3, ik["position_tolerance"])
    assert _defaults(ilqr.write_letters)["ik_max_iterations"] == ik["max_iterations"]


def test_run_config_defaults_are_the_engines():
    r = pipeline.RunConfig()
    train = _core.vae.TrainOptions()
    # the one setting the run chooses itself (docs/design.md §8); the paper preset keeps the engine's
    assert r.latent_dim == pipeline.RUN_LATENT_DIM == 16
    assert pipeline.RunConfig.paper().latent_dim == _core.vae.Architecture().latent_dim == 4
    assert (r.assoc_weight, r.w_v, r.w_m, r.lr, r.batch_size) == (
        train.assoc_weight,
        train.w_v,
        train.w_m,
        train.lr,
        train.batch_size,
    )
    assert r.gmm_max_iter == _core.gmm.FitOptions().max_iter
    assert (r.cem_iterations, r.cem_samples) == (_core.cem.Options().iterations, _core.cem.Options().samples)


def test_one_latent_size_limit():
    top = _core.vae.MAX_LATENT_DIM
    pipeline.RunConfig(latent_dim=top).validate()
    with pytest.raises(ValueError, match="latent_dim"):
        pipeline.RunConfig(latent_dim=top + 1).validate()
    with pytest.raises(ValueError, match="latent_dim"):
        AssociativeVAE(latent_dim=top + 1, image_hidden=(4,), motion_hidden=(4,))


@pytest.mark.parametrize(
    "make,name",
    [
        (lambda: ilqr.SolverOptions(mu_factor=1.0), "mu_factor"),
        (lambda: ilqr.SolverOptions(regularisation="neither"), "regularisation"),
        (lambda: ilqr.SolverOptions(max_iterations=10**12), "max_iterations"),
        (lambda: ilqr.SolverOptions(max_iterations="3"), "max_iterations"),
        (lambda: ilqr.WritingCost(weights=(1.0, -1.0, 1.0)), "weights"),
        (lambda: ilqr.WritingCost(dt=0.0), "dt"),
        (lambda: _core.ilqr.Options(no_such_setting=1), "no_such_setting"),
        (lambda: _core.cem.Options(samples=1), "samples"),
        (lambda: _core.vae.TrainOptions(lr=0.0), "lr"),
        (lambda: _core.vae.TrainOptions(assoc="both"), "assoc"),
        (lambda: _core.gmm.FitOptions(tol=-1.0), "tol"),
        (lambda: _core.gmm.FitOptions(init_params="nope"), "init_params"),
        (lambda: _core.robot.IkOptions(max_step=0.0), "max_step"),
        (lambda: gmm.GaussianMixture(2, max_iter=0).fit(np.zeros((4, 2))), "max_iter"),
    ],
)
def test_bad_settings_are_refused_by_the_engine_with_their_name(make, name):
    with pytest.raises((ValueError, TypeError), match=name):
        make()


def test_settings_objects_are_read_write():
    o = _core.ilqr.Options(max_iterations=7, regularisation="both")
    assert o.max_iterations == 7 and o.regularisation == "both"
    o.mu_init = 0.5
    o.validate()
    assert "mu_init=0.5" in repr(o)
    c = _core.cem.CompletionOptions(eta=3.0)
    c.cem.samples = 8
    assert c.cem.samples == 8 and c.eta == 3.0
