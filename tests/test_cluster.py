"""Ray: motions on a local instance and a two-node loopback cluster equal the local path; the sweep.

Everything that needs Ray skips with a message where it is not installed (the
optional extra ``cluster``: ``pip install '.[cluster]'``). The package itself
and its commands must work, or say how to install Ray, without it.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import assocvae
import numpy as np
import pytest

# Subprocesses and Ray's workers import the package this test imported (the installed one in CI,
# the source tree with its in-place module in a development checkout), never another copy.
_PKG_PARENT = Path(assocvae.__file__).resolve().parents[1]
ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join([str(_PKG_PARENT), os.environ.get("PYTHONPATH", "")]),
    "RAY_USAGE_STATS_ENABLED": "0",
}

try:
    import ray
except ImportError:
    ray = None
needs_ray = pytest.mark.skipif(ray is None, reason="Ray is not installed (the extra: pip install '.[cluster]')")


def members(path: Path) -> dict:
    """Every member of an .npz file, as bytes (the zip's own timestamps aside, the whole content)."""
    with zipfile.ZipFile(path) as z:
        return {name: z.read(name) for name in sorted(z.namelist())}


def assert_same_bytes(a: Path, b: Path) -> None:
    ma, mb = members(a), members(b)
    assert list(ma) == list(mb)
    for name in ma:
        assert ma[name] == mb[name], f"{name} differs between {a} and {b}"


@pytest.fixture(scope="module")
def letters(tmp_path_factory):
    from assocvae.data import build_set

    hs = build_set("synthetic", per_class=30, classes="0123abcdeo", seed=0, progress=False)  # 300 letters, 20 writers
    folder = tmp_path_factory.mktemp("letters")
    return hs, hs.save(folder / "hs.npz")


@pytest.fixture(scope="module")
def local_pairs(letters, tmp_path_factory):
    from assocvae.motions_gen import generate_motions

    out = tmp_path_factory.mktemp("local") / "pairs.npz"
    generate_motions(letters[0], out=out, chunk_size=64, threads=2, progress=False, keep_parts=True)
    return out


@pytest.fixture(scope="module")
def ray_local():
    """One local Ray instance (2 CPUs) for the module; generate_motions_ray and run_sweep use it as it is."""
    if ray is None:
        pytest.skip("Ray is not installed (the extra: pip install '.[cluster]')")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        object_store_memory=300 * 2**20,
        _node_ip_address="127.0.0.1",
        runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}},
    )
    yield ray
    ray.shutdown()


# ---------------------------------------------------------------------- without Ray
BLOCK_RAY = (
    "import sys, importlib.abc\n"
    "class B(importlib.abc.MetaPathFinder):\n"
    "    def find_spec(self, name, path=None, target=None):\n"
    "        if name == 'ray' or name.startswith('ray.'):\n"
    "            raise ImportError('No module named ' + repr(name))\n"
    "sys.meta_path.insert(0, B())\n"
)


def test_package_and_commands_work_without_ray(tmp_path, letters):
    code = BLOCK_RAY + (
        "import assocvae, assocvae.cluster, assocvae.sweep, assocvae.pipeline\n"
        "from assocvae.cli import main\n"
        f"sys.exit(main(['motions', 'generate', {str(letters[1])!r}, '--out', {str(tmp_path / 'p.npz')!r}, '--ray']))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stderr
    assert "needs Ray" in r.stderr and "pip install 'assocvae[cluster]'" in r.stderr
    sweep = tmp_path / "s.toml"
    sweep.write_text('[data]\npairs = "p.npz"\n')
    code = BLOCK_RAY + f"from assocvae.cli import main\nsys.exit(main(['sweep', {str(sweep)!r}]))\n"
    r = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "pip install 'assocvae[cluster]'" in r.stderr, r.stderr


@pytest.mark.parametrize(
    "text, message",
    [
        ("[data\npairs = 1", "not valid TOML"),
        ('[data]\npairs = "p.npz"\nfoo = 1\n', "unknown setting(s) foo"),
        ('[data]\npairs = "p.npz"\n[params]\nlearning_rate = [1e-3]\n', "unknown setting 'learning_rate'"),
        ('[data]\npairs = "p.npz"\n[params]\nlr = {loguniform = [1e-4, 1e-2]}\n', 'kind = "random"'),
        ('[data]\npairs = "p.npz"\n[params]\nz = [0, 4]\n', "latent_dim = 0 is out of range"),
        ('[data]\npairs = "p.npz"\n[search]\nmetric = "accuracy"\n', "metric 'accuracy' unknown"),
        ('[data]\npairs = "p.npz"\nsplit = [0.5, 0.1, 0.1]\n', "split must sum to 1"),
        ("[search]\nkind = 'grid'\n", "needs pairs = FILE"),
        ('[data]\npairs = "p.npz"\n[search]\nasha = {grace_period = 2}\n', 'early_stopping is not "asha"'),
        ('[data]\npairs = "p.npz"\n[params]\nscaling = "mine"\n', "scaling must be one of 'paper', 'authors'"),
        ('[data]\npairs = "p.npz"\n[params]\nstandardise = 1\n', "standardise must be true or false"),
        ('[data]\npairs = "p.npz"\n[params]\naugment = [false, true]\n', "augment = true needs the letters"),
        ('[data]\npairs = "p.npz"\n[vary]\nlambda = [0.0]\n', 'kind is not "one_at_a_time"'),
        ('[data]\npairs = "p.npz"\n[search]\nkind = "one_at_a_time"\n', "needs the factors to vary"),
        (
            '[data]\npairs = "p.npz"\n[search]\nkind = "one_at_a_time"\n[vary]\nlr_max = [1]\n',
            "unknown setting 'lr_max'",
        ),
        ('[data]\npairs = "p.npz"\n[search]\nkind = "one_at_a_time"\n[vary]\nlambda = 0.0\n', "non-empty list"),
        ('[data]\npairs = "p.npz"\n[search]\nkind = "one_at_a_time"\n[vary]\nz = [16]\n', "z = 16 is the base"),
        (
            '[data]\npairs = "p.npz"\n[search]\nkind = "one_at_a_time"\n[params]\nz = [2, 4]\n[vary]\nz = [8]\n',
            "list in [params] too",
        ),
        (
            '[data]\npairs = "p.npz"\n[search]\nkind = "one_at_a_time"\n[params]\nlr = {uniform = [0.1, 0.2]}\n'
            "[vary]\nz = [8]\n",
            'kind = "random"',
        ),
        ('[data]\npairs = "p.npz"\n[search]\nkind = "random"\n[params]\nscaling = {uniform = [1, 2]}\n', "numeric"),
    ],
)
def test_bad_sweep_files_name_the_problem(tmp_path, text, message):
    from assocvae.sweep import load_sweep_config

    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=None) as info:
        load_sweep_config(path)
    assert message in str(info.value) and str(path) in str(info.value)


def test_sweep_file_with_aliases_and_defaults(tmp_path):
    from assocvae.sweep import load_sweep_config

    path = tmp_path / "ok.toml"
    path.write_text(
        'name = "t"\n[data]\nsource = "synthetic"\nper_class = 5\n[search]\nkind = "random"\nsamples = 3\n'
        "early_stopping = 'asha'\n[params]\nlambda = [0, 8]\nz = {randint = [2, 8]}\nlr = {loguniform = [1e-4, 1e-2]}\n"
    )
    cfg = load_sweep_config(path)
    assert cfg.params["assoc_weight"] == [0.0, 8.0] and cfg.params["latent_dim"] == {"randint": [2, 8]}
    assert cfg.params["epochs"] == 30 and cfg.mode == "min" and cfg.asha == {"grace_period": 5, "reduction_factor": 2}
    assert cfg.params["scaling"] == "paper" and cfg.params["standardise"] is True and cfg.params["augment"] is False
    assert cfg.cells() == [("", cfg.params)]


def test_one_factor_at_a_time_design(tmp_path):
    from assocvae.sweep import load_sweep_config

    path = tmp_path / "ooat.toml"
    path.write_text(
        '[data]\npairs = "p.npz"\n[search]\nkind = "one_at_a_time"\n'
        "[params]\nlambda = 8.0\nseed = [0, 1]\n"
        '[vary]\nlambda = [0.0, 50.0]\nscaling = ["authors"]\nstandardise = [false]\n'
    )
    cfg = load_sweep_config(path)
    cells = cfg.cells()
    assert [label for label, _ in cells] == [
        "base",
        "assoc_weight=0.0",
        "assoc_weight=50.0",
        "scaling=authors",
        "standardise=False",
    ]
    assert all(c["seed"] == [0, 1] for _, c in cells)  # crossed with every cell
    assert [c["assoc_weight"] for _, c in cells] == [8.0, 0.0, 50.0, 8.0, 8.0]
    assert [c["scaling"] for _, c in cells] == ["paper"] * 3 + ["authors", "paper"]
    assert [c["standardise"] for _, c in cells] == [True] * 4 + [False]
    # the fingerprint of a sweep file without the later settings is what it was before they existed
    plain = tmp_path / "plain.toml"
    plain.write_text('[data]\npairs = "p.npz"\n[params]\nlambda = [0.0, 8.0]\n')
    assert load_sweep_config(plain).fingerprint() == "572cc5f29c83c89c"
    plain.write_text('[data]\npairs = "p.npz"\n[params]\nlambda = [0.0, 8.0]\nstandardise = false\n')
    assert load_sweep_config(plain).fingerprint() != "572cc5f29c83c89c"


def _load_benchmark(name: str):
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_quality_real_sweep_file_has_the_studys_cells():
    """examples/sweeps/quality_real.toml is benchmarks/quality_real.py's study: the same cells and seeds."""
    from assocvae.sweep import load_sweep_config

    study = _load_benchmark("quality_real")
    cfg = load_sweep_config(Path(__file__).resolve().parents[1] / "examples" / "sweeps" / "quality_real.toml")
    names = {  # quality_real.py's factor -> the sweep setting
        "scaling": "scaling",
        "kl": "kl_weight",
        "lambda": "assoc_weight",
        "latent": "latent_dim",
        "size": "train_size",
        "epochs": "epochs",
        "standardise": "standardise",
        "augment": "augment",
    }
    assert set(names) == set(study.BASE) == set(study.LEVELS)

    def as_study(settings: dict) -> dict:
        return {f: settings[s] for f, s in names.items()}

    def typed(cell: dict) -> list:  # True is not 1, 8 is 8.0: compare values with their kind
        return sorted((k, type(v).__name__ if isinstance(v, (bool, str)) else "number", v) for k, v in cell.items())

    theirs = study.cell_list(list(study.LEVELS))
    ours = cfg.cells()
    assert len(ours) == len(theirs) == 1 + sum(len(v) for v in study.LEVELS.values())
    assert sorted(typed(as_study(c)) for _, c in ours) == sorted(typed(c) for _, c in theirs)
    assert as_study(dict(ours)["base"]) == study.BASE
    # each cell under the study's label (the sweep names the setting, the study the factor)
    back = {s: f for f, s in names.items()}
    relabelled = {}
    for label, c in ours:
        k, _, v = label.partition("=")
        relabelled["base" if label == "base" else f"{back[k]}={v}"] = as_study(c)
    assert relabelled == dict(theirs)
    # what every cell shares: quality_real.py's defaults and the constants of its run_cell
    args = study.build_parser().parse_args([])
    assert cfg.params["seed"] == [int(s) for s in args.seeds.split(",")]
    assert cfg.params["patience"] == args.patience and cfg.data["max_per_class"] == args.max_per_class
    assert (cfg.params["lr"], cfg.params["batch_size"], cfg.params["w_v"], cfg.params["w_m"]) == (1e-3, 64, 50.0, 1.0)
    assert cfg.params["split_seed"] == 0 and cfg.split == (0.8, 0.1, 0.1) and cfg.data["source"] == "unipen"
    assert cfg.kind == "one_at_a_time" and cfg.max_epochs() == 300


# ---------------------------------------------------------------------- a local Ray instance
@needs_ray
def test_unreachable_address_is_a_clear_error():
    from assocvae.cluster import ClusterError, ray_session

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ClusterError, match=f"cannot reach a Ray cluster at 127.0.0.1:{port}"):
        with ray_session(f"127.0.0.1:{port}"):
            pass
    with pytest.raises(ValueError, match="expected 'local', 'auto', HOST:PORT"):
        with ray_session("no-port-here"):
            pass


@needs_ray
@pytest.mark.parametrize("chunk_size", [37, 300])
def test_local_ray_instance_equals_local_path_byte_for_byte(ray_local, letters, local_pairs, tmp_path, chunk_size):
    from assocvae.cluster import generate_motions_ray

    out = tmp_path / "pairs.npz"
    pairs = generate_motions_ray(letters[0], ray="local", out=out, chunk_size=chunk_size, progress=False)
    assert len(pairs) + len(pairs.failed_index) == 300
    assert_same_bytes(out, local_pairs)
    assert not (tmp_path / "pairs.npz.parts").exists()


@needs_ray
def test_ray_and_local_runs_resume_each_others_chunks(ray_local, letters, local_pairs, tmp_path, monkeypatch):
    from assocvae import motions_gen
    from assocvae.cluster import generate_motions_ray

    # a stopped local run: its chunks 0, 2 and 4 on disk -> Ray solves only 1 and 3
    parts = tmp_path / "pairs.npz.parts"
    shutil.copytree(local_pairs.parent / "pairs.npz.parts", parts)
    for c in (1, 3):
        (parts / f"chunk-{c:05d}.npz").unlink()
    kept = {p.name: p.stat().st_mtime_ns for p in parts.iterdir()}
    out = tmp_path / "pairs.npz"
    generate_motions_ray(letters[0], ray="local", out=out, chunk_size=64, progress=False, keep_parts=True)
    assert_same_bytes(out, local_pairs)
    assert all(parts.joinpath(n).stat().st_mtime_ns == t for n, t in kept.items())  # reused, not rewritten
    # and the other way round: the local path finds every chunk of the Ray run and solves nothing
    out.unlink()

    def no_solve(*args, **kwargs):
        raise AssertionError("a chunk was solved again")

    monkeypatch.setattr(motions_gen, "_solve_chunk", no_solve)
    motions_gen.generate_motions(letters[0], out=out, chunk_size=64, progress=False)
    assert_same_bytes(out, local_pairs)


def _cli(args, timeout=600, **kw):
    return subprocess.run(
        [sys.executable, "-m", "assocvae", *args], env=ENV, capture_output=True, text=True, timeout=timeout, **kw
    )


@needs_ray
def test_cli_starts_a_local_instance(letters, local_pairs, tmp_path):
    from assocvae.data import HandwritingSet

    # the first 64 letters: the first chunk of the local run
    hs = HandwritingSet.load(letters[1]).subset(np.arange(64))
    hs.save(tmp_path / "hs64.npz")
    r = _cli(["motions", "generate", str(tmp_path / "hs64.npz"), "--out", str(tmp_path / "p.npz"), "--ray"])
    r.check_returncode()
    assert "motions (ray)" in r.stderr and "wrote" in r.stdout
    from assocvae.motions_gen import MotionPairs

    mine, full = MotionPairs.load(tmp_path / "p.npz"), MotionPairs.load(local_pairs)
    first = full.index < 64
    assert np.array_equal(mine.q, full.q[first]) and np.array_equal(mine.xm, full.xm[first])


@needs_ray
def test_tiny_sweep_writes_its_table(ray_local, local_pairs, tmp_path):
    from assocvae.sweep import run_sweep

    (tmp_path / "s.toml").write_text(
        f'name = "tiny"\n[data]\npairs = "{local_pairs}"\n'
        '[search]\nreport_every = 2\nmetric = "shape_mm"\n'
        "[params]\nassoc_weight = [0.0, 8.0]\nlatent_dim = [2, 4]\nepochs = 4\nlr = 1e-3\n"
    )
    result = run_sweep(tmp_path / "s.toml", tmp_path / "out", progress=False)
    assert len(result.rows) == 4 and all(r["status"] == "done" for r in result.rows)
    assert all(r["epochs_trained"] == 4 for r in result.rows)
    shapes = [r["shape_mm"] for r in result.rows]
    seconds = [r["seconds"] for r in result.rows]
    assert shapes == sorted(shapes) and all(np.isfinite(shapes))
    csv_text = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(csv_text) == 5 and csv_text[0].startswith("trial,assoc_weight,latent_dim")
    md = (tmp_path / "out" / "results.md").read_text()
    assert "| trial | assoc_weight | latent_dim | status |" in md and md.count("| done |") == 4
    # coherence beside the letter reader's two ceilings
    assert "reader_real_images | reader_true_paths |" in md
    assert all(0 <= r["reader_real_images"] <= 1 and 0 <= r["reader_true_paths"] <= 1 for r in result.rows)
    assert (tmp_path / "out" / "sweep.png").stat().st_size > 10_000
    # the same file again: the finished sweep is restored, nothing retrained
    t0 = time.perf_counter()
    again = run_sweep(tmp_path / "s.toml", tmp_path / "out", progress=False)
    assert [r["shape_mm"] for r in again.rows] == shapes
    assert time.perf_counter() - t0 < 60
    # Tune's state lost (a driver killed before it was written): the finished trials' records are
    # reported again, nothing is trained, the table is the same
    records = {p: p.stat().st_mtime_ns for p in (tmp_path / "out" / "trials").glob("*.json")}
    assert len(records) == 4 and len(list((tmp_path / "out" / "trials").iterdir())) == 4
    shutil.rmtree(tmp_path / "out" / "tune")
    again = run_sweep(tmp_path / "s.toml", tmp_path / "out", progress=False)
    assert [r["shape_mm"] for r in again.rows] == shapes and [r["seconds"] for r in again.rows] == seconds
    assert {p: p.stat().st_mtime_ns for p in records} == records
    # another file into the same folder is refused
    (tmp_path / "s.toml").write_text((tmp_path / "s.toml").read_text().replace("epochs = 4", "epochs = 6"))
    with pytest.raises(ValueError, match="holds a sweep of other settings"):
        run_sweep(tmp_path / "s.toml", tmp_path / "out", progress=False)


# ---------------------------------------------------------------------- a trial stopped and continued (no Ray)
def _trial_inputs(local_pairs, out, report_every, samples=None):
    from assocvae.motions_gen import MotionPairs
    from assocvae.sweep import PARAMS, _trial_data, parse_sweep_config

    cfg = parse_sweep_config({"data": {"pairs": str(local_pairs)}, "search": {"report_every": report_every}}, "t.toml")
    settings = {k: default for k, (_, default) in PARAMS.items()}
    return settings, _trial_data(cfg, MotionPairs.load(local_pairs), samples, out)


def _rungs(settings, data, folder, stop_after=None):
    """Every report of a trial trained in ``folder``; ``stop_after`` rungs: the driver goes away there."""
    from assocvae.sweep import _train_in_rungs

    seen = []

    def report(metrics, done, reports):
        seen.append((dict(metrics), done, [dict(r) for r in reports]))
        if stop_after is not None and len(seen) == stop_after:
            raise KeyboardInterrupt  # after the rung was saved: what a kill between two rungs leaves

    try:
        _train_in_rungs(settings, data, 1, folder, report)
    except KeyboardInterrupt:
        pass
    return seen


TIMING = ("seconds", "resumed_from_epoch")  # what differs between a continued and an uninterrupted trial


def _without_timing(reports):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in reports]


def test_a_stopped_trial_continues_from_its_last_rung_to_the_same_result(local_pairs, tmp_path):
    settings, data = _trial_inputs(local_pairs, tmp_path, 2)
    settings.update(latent_dim=4, epochs=7, seed=1)
    whole = _rungs(settings, data, tmp_path / "whole")
    assert [m["epochs_trained"] for m, _, _ in whole] == [2, 4, 6, 7]
    assert [done for _, done, _ in whole] == [False, False, False, True]
    assert all(m["resumed_from_epoch"] == 0 for m, _, _ in whole)
    part = _rungs(settings, data, tmp_path / "stopped", stop_after=2)
    assert [m["epochs_trained"] for m, _, _ in part] == [2, 4]
    assert sorted(p.name for p in (tmp_path / "stopped").iterdir()) == ["rung-0000004.json", "rung-0000004.npz"]
    rest = _rungs(settings, data, tmp_path / "stopped")
    assert [m["epochs_trained"] for m, _, _ in rest] == [6, 7]  # continued, not started over
    assert [m["resumed_from_epoch"] for m, _, _ in rest] == [4, 4]
    assert rest[-1][1] and len(rest[-1][2]) == 4  # the reports of every rung, those before the stop too
    # bit for bit the uninterrupted trial's metrics, every rung (all but the clock)
    assert _without_timing(rest[-1][2]) == _without_timing(whole[-1][2])
    assert rest[-1][2][-1]["seconds"] > 0 and np.isfinite(whole[-1][0]["shape_mm"])
    # a finished trial's folder continues to nothing new: it reports its last rung again
    again = _rungs(settings, data, tmp_path / "stopped")
    assert len(again) == 1 and _without_timing([again[0][0]]) == _without_timing([whole[-1][0]])
    # another seed is another run
    other = _rungs(dict(settings, seed=2, epochs=2), data, tmp_path / "other")
    assert other[0][0]["shape_mm"] != whole[0][0]["shape_mm"]


def test_trial_settings_scaling_prior_weight_and_standardisation(local_pairs, tmp_path):
    from assocvae.sweep import _trial_split, _vae
    from assocvae.vae import AssociativeVAE, _read_checkpoint

    settings, data = _trial_inputs(local_pairs, tmp_path, 2)
    settings.update(latent_dim=4, epochs=2, assoc_weight=8.0, kl_weight=0.1, batch_size=32)
    authors = _vae(dict(settings, scaling="authors"), 30, 1).config
    expect = AssociativeVAE.authors_scaling(32, assoc_weight=8.0)
    assert authors["w_m"] == expect["w_m"] == 32.0 and authors["assoc_weight"] == expect["assoc_weight"] == 256.0
    assert authors["kl_weight_v"] == pytest.approx(0.1) and authors["kl_weight_m"] == pytest.approx(0.1 / 32)
    paper = _vae(settings, 30, 1).config
    assert (paper["w_v"], paper["w_m"], paper["assoc_weight"]) == (50.0, 1.0, 8.0)
    assert paper["kl_weight_v"] == paper["kl_weight_m"] == pytest.approx(0.1)
    results = {}
    for name, change in {"base": {}, "authors": {"scaling": "authors"}, "raw": {"standardise": False}}.items():
        results[name] = _rungs(dict(settings, **change), data, tmp_path / name)[-1][0]
        arrays, _ = _read_checkpoint(next((tmp_path / name).glob("rung-*.npz")))
        if name == "raw":  # the motions as they are: mean 0, std 1
            assert not arrays["motion_mean"].any() and np.all(arrays["motion_std"] == 1.0)
        else:
            tr, _ = _trial_split(data["writers"], data["split"], settings["seed"], "all")
            assert np.allclose(arrays["motion_mean"], data["xm"][tr].mean(axis=0))  # the training rows' statistics
    assert len({r["basis_error"] for r in results.values()}) == 3


def test_augment_adds_resyntheses_of_the_training_letters(letters, local_pairs, tmp_path):
    from assocvae.data import build_samples
    from assocvae.motions_gen import MotionPairs
    from assocvae.sweep import _training_pairs, _trial_split

    samples, _ = build_samples("synthetic", per_class=30, classes="0123abcdeo", seed=0, progress=False)
    assert [s.label for s in samples] == letters[0].labels.tolist()  # build_set's letters, row for row
    pairs = MotionPairs.load(local_pairs)
    settings, data = _trial_inputs(local_pairs, tmp_path, 2, samples=[samples[int(i)] for i in pairs.index])
    settings.update(augment=True, train_size=20, seed=3)
    tr, _ = _trial_split(data["writers"], data["split"], 3, 20)
    t0 = time.perf_counter()
    X, M = _training_pairs(settings, data, tr, 2)
    first = time.perf_counter() - t0
    classes = len(set(data["labels"][tr]))
    assert len(X) == len(M) >= 20 + classes * int(np.ceil(2 * 20 / classes)) - 5  # a few may fail their solve
    assert np.array_equal(X[:20], data["images"][tr]) and np.array_equal(M[:20], data["xm"][tr])
    assert not any(np.array_equal(a, b) for a in X[20:] for b in data["images"][tr])  # new letters
    cached = list((tmp_path / "augmented").glob("*.npz"))
    assert len(cached) == 1
    t0 = time.perf_counter()
    X2, M2 = _training_pairs(settings, data, tr, 2)  # made once per training part, then read
    assert np.array_equal(X, X2) and np.array_equal(M, M2) and time.perf_counter() - t0 < first
    assert _training_pairs(dict(settings, augment=False), data, tr, 2)[0].shape == (20, X.shape[1])
    with pytest.raises(ValueError, match="no raw letters"):
        _training_pairs(settings, dict(data, samples=None), tr, 2)


def test_dataset_samples_are_the_runs_letters_row_for_row():
    from assocvae import pipeline as p
    from assocvae.data import preprocess

    cfg = p.RunConfig(source="synthetic", per_class=7, classes="0ab", max_per_class=5, progress=False)
    hs = p._build_dataset(cfg.validate(), int(cfg.seeds[0]))
    samples = p.dataset_samples(cfg)
    assert len(samples) == len(hs) == 15
    assert [s.label for s in samples] == hs.labels.tolist() and [s.writer for s in samples] == hs.writers.tolist()
    assert np.array_equal(preprocess(samples, 100), hs.strokes)


@needs_ray
def test_one_factor_at_a_time_sweep(ray_local, local_pairs, tmp_path):
    from assocvae.sweep import run_sweep

    (tmp_path / "s.toml").write_text(
        f'name = "ooat"\n[data]\npairs = "{local_pairs}"\n[search]\nkind = "one_at_a_time"\nreport_every = 2\n'
        '[params]\nz = 2\nepochs = 2\nseed = [0, 1]\n[vary]\nscaling = ["authors"]\nstandardise = [false]\n'
    )
    result = run_sweep(tmp_path / "s.toml", tmp_path / "out", progress=False)
    assert len(result.rows) == 6 and all(r["status"] == "done" for r in result.rows)
    got = sorted((r["cell"], r["seed"], r["scaling"], r["standardise"]) for r in result.rows)
    assert got == sorted(
        (c, seed, sc, st)
        for c, sc, st in (
            ("base", "paper", True),
            ("scaling=authors", "authors", True),
            ("standardise=False", "paper", False),
        )
        for seed in (0, 1)
    )
    assert len({r["basis_error"] for r in result.rows}) == 6
    header = (tmp_path / "out" / "results.csv").read_text().splitlines()[0]
    assert header.startswith("trial,cell,assoc_weight,") and "scaling,standardise,augment" in header
    md = (tmp_path / "out" / "results.md").read_text()
    assert "| trial | cell | seed | scaling | standardise | status |" in md and "one-at-a-time search" in md


def _kill_session(sid: int, timeout: float = 30.0) -> None:
    """SIGKILL every process of the session ``sid`` (one this test started) until none is left."""
    deadline = time.time() + timeout
    while True:
        left = []
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
                except OSError:
                    continue
                if int(fields[3]) == sid and fields[0] != "Z":  # the session id; zombies are gone already
                    left.append(int(d.name))
        if not left:
            return
        assert time.time() < deadline, f"processes of session {sid} left: {left}"
        for pid in left:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        time.sleep(0.2)


@needs_ray
def test_a_sweep_that_augments_gets_the_raw_letter_of_every_pair(ray_local, tmp_path):
    from assocvae.data import preprocess
    from assocvae.sweep import _load_pairs, parse_sweep_config

    doc = {
        "data": {"source": "synthetic", "per_class": 8, "classes": "0a", "max_per_class": 6},
        "search": {"kind": "one_at_a_time"},
        "vary": {"augment": [True]},
    }
    pairs, samples = _load_pairs(parse_sweep_config(doc, "a.toml"), tmp_path, tmp_path, ray_local, False)
    assert len(samples) == len(pairs) == 12  # 2 classes, 6 letters each (capped from 8)
    assert [s.label for s in samples] == pairs.labels.tolist() and [s.writer for s in samples] == pairs.writers.tolist()
    assert np.allclose(preprocess(samples, pairs.strokes.shape[1]), pairs.strokes)
    doc["vary"] = {"augment": [False]}
    doc["params"] = {"augment": True}
    assert _load_pairs(parse_sweep_config(doc, "b.toml"), tmp_path, tmp_path, ray_local, False)[1] is not None
    doc["vary"] = {"lambda": [0.0]}
    doc["params"] = {}
    assert _load_pairs(parse_sweep_config(doc, "c.toml"), tmp_path, tmp_path, ray_local, False)[1] is None


def _csv_rows(path: Path) -> list[dict]:
    import csv

    with open(path) as f:
        return list(csv.DictReader(f))


@needs_ray
@pytest.mark.slow
def test_sweep_killed_in_the_middle_of_a_trial_resumes_to_the_uninterrupted_table(ray_local, local_pairs, tmp_path):
    """``assocvae sweep`` SIGKILLed (with its local Ray instance) while a trial trains, then started again."""
    from assocvae.sweep import run_sweep

    (tmp_path / "s.toml").write_text(
        f'name = "kill"\n[data]\npairs = "{local_pairs}"\n[search]\nreport_every = 4\n'
        "[params]\nlambda = [0.0, 8.0]\nz = [2, 4]\nepochs = 32\n"
    )
    # the reference: uninterrupted, in this process (one CPU per trial, like the command's)
    ref = run_sweep(tmp_path / "s.toml", tmp_path / "ref", progress=False)
    assert len(ref.rows) == 4 and all(r["status"] == "done" for r in ref.rows)
    out = tmp_path / "out"
    args = ["sweep", str(tmp_path / "s.toml"), "--out", str(out), "--ray-cpus", "1", "--no-progress"]
    run = subprocess.Popen(
        [sys.executable, "-m", "assocvae", *args],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    trials = out / "trials"

    def mid_trial() -> bool:  # a trial finished, another one past its second rung and not finished
        done = {p.stem for p in trials.glob("*.json")}
        running = [d for d in trials.glob("*-*") if d.name.split("-")[0] not in done]
        return bool(done) and any(int(j.stem[5:]) >= 8 for d in running for j in d.glob("rung-*.json"))

    deadline = time.time() + 300
    while time.time() < deadline and run.poll() is None and not mid_trial():
        time.sleep(0.02)
    assert run.poll() is None, "the sweep finished before it could be stopped"
    os.killpg(run.pid, signal.SIGKILL)  # the driver and its local Ray instance, in the middle of a trial
    run.wait(60)
    _kill_session(run.pid)  # and the Ray workers, which have process groups of their own
    finished = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in trials.glob("*.json")}
    stopped = {}
    for d in trials.glob("*-*"):
        if d.is_dir() and d.name.split("-")[0] not in {p.stem for p in finished}:
            rungs = sorted(int(j.stem[5:]) for j in d.glob("rung-*.json"))
            if rungs:
                stopped[d.name.split("-")[0]] = rungs[-1]
    assert 1 <= len(finished) < 4 and stopped and max(stopped.values()) >= 8
    assert not (out / "results.csv").exists()

    r = _cli(args)
    assert r.returncode == 0, r.stderr[-3000:]
    # finished trials were not trained again: their records are untouched
    for p, (mtime, content) in finished.items():
        assert p.stat().st_mtime_ns == mtime and p.read_bytes() == content
    # the interrupted trials continued from their last rung
    for key, epoch in stopped.items():
        reports = json.loads((trials / f"{key}.json").read_text())["reports"]
        assert [m["epochs_trained"] for m in reports] == list(range(4, 33, 4))
        assert reports[-1]["resumed_from_epoch"] == epoch
    assert sorted(p.suffix for p in trials.iterdir()) == [".json"] * 4  # the rungs of finished trials are gone
    # the table: the uninterrupted sweep's, every column but Tune's trial id and the seconds
    mine, theirs = _csv_rows(out / "results.csv"), _csv_rows(tmp_path / "ref" / "results.csv")
    drop = ("trial", "seconds")
    assert [{k: v for k, v in row.items() if k not in drop} for row in mine] == [
        {k: v for k, v in row.items() if k not in drop} for row in theirs
    ]
    assert all(row["status"] == "done" for row in mine)
    md = (out / "results.md").read_text().splitlines()
    strip = [line.split(" | ", 1)[-1] for line in md if line.startswith("| ")]
    assert strip == [
        line.split(" | ", 1)[-1]
        for line in (tmp_path / "ref" / "results.md").read_text().splitlines()
        if line.startswith("| ")
    ]


# ---------------------------------------------------------------------- a two-node cluster on loopback
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_bin() -> str:
    exe = Path(sys.executable).with_name("ray")
    return str(exe) if exe.exists() else "ray"


def _start_node(args: list, temp: str) -> subprocess.Popen:
    return subprocess.Popen(
        [_ray_bin(), "start", "--num-cpus", "1", "--block", "--disable-usage-stats", "--temp-dir", str(temp), *args],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def _stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGTERM)
        try:
            p.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(30)


def _wait_cpus(address: str, want: int, timeout: float = 120) -> None:
    code = (
        "import ray, sys, time\n"
        f"ray.init(address={address!r}, log_to_driver=False, _node_ip_address='127.0.0.1')\n"
        f"t = time.time()\nwhile ray.cluster_resources().get('CPU', 0) < {want} and time.time() - t < {timeout}:\n"
        "    time.sleep(0.5)\n"
        "print(json.dumps(ray.cluster_resources()))\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", "import json\n" + code], env=ENV, capture_output=True, text=True, timeout=timeout + 60
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout.strip().splitlines()[-1]).get("CPU", 0) >= want, r.stdout


def _alive_in_group(pgid: int) -> list[int]:
    """The processes of group ``pgid`` that still run (zombies aside)."""
    alive = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()  # state, ppid, pgrp, ...
            if int(fields[2]) == pgid and fields[0] != "Z":
                alive.append(int(d.name))
    return alive


@pytest.fixture
def two_nodes(tmp_path):
    if ray is None:
        pytest.skip("Ray is not installed (the extra: pip install '.[cluster]')")
    port = _free_port()
    # short temp dirs: Ray's Unix sockets live there, and their paths are limited to 107 characters
    temps = [tempfile.mkdtemp(prefix="ray-head-", dir="/tmp"), tempfile.mkdtemp(prefix="ray-node-", dir="/tmp")]
    head = _start_node(["--head", "--port", str(port), "--node-ip-address", "127.0.0.1"], temps[0])
    nodes = [head]
    try:
        address = f"127.0.0.1:{port}"
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert head.poll() is None, "ray start --head exited"
                time.sleep(0.5)
        second = _start_node(["--address", address, "--node-ip-address", "127.0.0.1"], temps[1])
        nodes.append(second)
        _wait_cpus(address, 2)
        yield address, second
    finally:
        for p in reversed(nodes):
            _stop(p)
        for t in temps:
            shutil.rmtree(t, ignore_errors=True)


@needs_ray
@pytest.mark.slow
def test_two_node_cluster_equals_local_path_also_when_a_node_dies(two_nodes, letters, local_pairs, tmp_path):
    address, second = two_nodes
    out = tmp_path / "pairs.npz"
    args = ["motions", "generate", str(letters[1]), "--out", str(out), "--chunk-size", "16", "--no-progress"]
    r = _cli([*args, "--ray", address])
    assert r.returncode == 0, r.stderr[-3000:]
    assert_same_bytes(out, local_pairs)
    # again from nothing, and the second node is killed once the first chunks are saved
    out.unlink()
    run = subprocess.Popen(
        [sys.executable, "-m", "assocvae", *args, "--ray", address, "--restart"],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        parts = tmp_path / "pairs.npz.parts"
        deadline = time.time() + 300
        while time.time() < deadline and run.poll() is None and len(list(parts.glob("chunk-*.npz"))) < 3:
            time.sleep(0.2)
        assert run.poll() is None, "the run finished before the node could be killed"
        os.killpg(second.pid, signal.SIGKILL)  # the node's raylet and workers die with their session
        second.wait(30)
        gone = time.time() + 30
        while time.time() < gone and _alive_in_group(second.pid):
            time.sleep(0.2)
        assert not _alive_in_group(second.pid), "the second node's processes outlived SIGKILL"
        assert run.poll() is None, "the run finished before the node died"
        _, stderr = run.communicate(timeout=600)
    finally:
        if run.poll() is None:  # a failed check above: leave nothing running
            run.kill()
            run.communicate()
    assert run.returncode == 0, stderr[-3000:]
    assert_same_bytes(out, local_pairs)


@needs_ray
def test_pipeline_stage_with_ray_equals_local(ray_local, tmp_path):
    from assocvae import pipeline as p

    cfg = p.RunConfig.quick(progress=False)
    data = p.prepare_data(cfg, tmp_path / "local")
    local = p.generate_pairs(cfg, tmp_path / "local", data)
    on_ray = p.generate_pairs(p.RunConfig.quick(progress=False, ray="local"), tmp_path / "ray", data)
    assert local.quality == on_ray.quality
    assert_same_bytes(tmp_path / "local" / "pairs.npz", tmp_path / "ray" / "pairs.npz")
    with pytest.raises(ValueError, match="ray_cpus"):
        p.RunConfig(ray="local", ray_cpus=0).validate()


@needs_ray
@pytest.mark.slow
def test_stopped_ray_driver_resumes_to_the_same_output(letters, local_pairs, tmp_path):
    out = tmp_path / "pairs.npz"
    args = ["motions", "generate", str(letters[1]), "--out", str(out), "--chunk-size", "16", "--no-progress"]
    args += ["--ray", "--ray-cpus", "2"]
    run = subprocess.Popen(
        [sys.executable, "-m", "assocvae", *args],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    parts = tmp_path / "pairs.npz.parts"
    deadline = time.time() + 300
    while time.time() < deadline and run.poll() is None and len(list(parts.glob("chunk-*.npz"))) < 4:
        time.sleep(0.2)
    assert run.poll() is None, "the run finished before it could be stopped"
    os.killpg(run.pid, signal.SIGKILL)  # the driver and its local Ray instance
    run.wait(60)
    saved = {p.name: p.stat().st_mtime_ns for p in parts.glob("chunk-*.npz")}
    assert 4 <= len(saved) < 19 and not out.exists()
    r = _cli(args)
    assert r.returncode == 0, r.stderr[-3000:]
    assert_same_bytes(out, local_pairs)


@needs_ray
@pytest.mark.slow
def test_random_sweep_with_asha_on_built_data(tmp_path):
    from assocvae.sweep import run_sweep

    (tmp_path / "s.toml").write_text(
        'name = "asha"\n[data]\nsource = "synthetic"\nper_class = 12\nclasses = "0123abcdeo"\n'
        '[search]\nkind = "random"\nsamples = 4\nmetric = "basis_error"\nreport_every = 2\nearly_stopping = "asha"\n'
        "[search.asha]\ngrace_period = 2\nreduction_factor = 2\n"
        "[params]\nlr = {loguniform = [3e-4, 3e-3]}\nz = {choice = [2, 4]}\nepochs = 6\n"
    )
    result = run_sweep(tmp_path / "s.toml", tmp_path / "out", ray="local", ray_cpus=2, progress=False)
    assert len(result.rows) == 4
    assert {r["status"] for r in result.rows} <= {"done", "stopped by ASHA"}
    assert any(r["status"] == "done" for r in result.rows)
    assert all(3e-4 <= r["lr"] <= 3e-3 and r["latent_dim"] in (2, 4) for r in result.rows)
    assert (tmp_path / "out" / "data" / "pairs.npz").is_file() and (tmp_path / "out" / "results.md").is_file()
