"""Interrupted work: SIGKILL'd subprocesses resume to the uninterrupted result, saves stay atomic."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest


def _env():
    """The environment of a child that imports the same assocvae as this process (installed or in place)."""
    import assocvae

    here = str(Path(assocvae.__file__).resolve().parents[1])
    return dict(os.environ, PYTHONPATH=os.pathsep.join([here, os.environ.get("PYTHONPATH", "")]))


def _handwriting(path, n=10):
    from assocvae.data import HandwritingSet

    s = np.linspace(0, 1, 100)
    strokes = np.array(
        [np.stack([1.2 * np.sin(2 * np.pi * (1 + 0.3 * k) * s), 1.3 * np.cos(2 * np.pi * s + k)], -1) for k in range(n)]
    )
    rng = np.random.default_rng(0)
    hs = HandwritingSet(
        strokes, rng.random((n, 784)).astype(np.float32), list("abcdefghijklmnop"[:n]), [f"w{k % 3}" for k in range(n)]
    )
    hs.save(path)
    return path


def _kill_when(cmd, pred, log_path, what, timeout=120.0):
    """Start ``cmd``, SIGKILL it as soon as ``pred()`` holds; fails if it never does or the kill missed."""
    log = open(log_path, "wb")
    proc = subprocess.Popen(cmd, env=_env(), stdout=log, stderr=log)
    try:
        assert _wait_for(pred, proc, timeout), f"{what}\n{log_path.read_text()[-3000:]}"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()
    assert proc.returncode == -signal.SIGKILL, log_path.read_text()


def _wait_for(pred, proc, timeout=120.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if pred():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.005)
    return False


def test_motions_generate_killed_after_first_chunk_resumes_to_same_result(tmp_path):
    from assocvae.motions_gen import MotionPairs

    ds = _handwriting(tmp_path / "set.npz")
    cmd = [
        sys.executable,
        "-m",
        "assocvae",
        "motions",
        "generate",
        str(ds),
        "--chunk-size",
        "2",
        "--threads",
        "1",
        "--iterations",
        "8",
        "--no-progress",
    ]
    out = tmp_path / "pairs.npz"
    parts = tmp_path / "pairs.npz.parts"
    _kill_when(
        cmd + ["--out", str(out)],
        lambda: parts.is_dir() and any(parts.glob("chunk-*.npz")),
        tmp_path / "killed.log",
        "no chunk file appeared before the run ended",
    )
    assert not out.exists()
    done = sorted(parts.glob("chunk-*.npz"))
    assert 1 <= len(done) < 5, f"killed too late: {len(done)} of 5 chunks"
    stamps = {p.name: p.stat().st_mtime_ns for p in done}

    resumed = subprocess.run(cmd + ["--out", str(out)], env=_env(), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    for p in done:  # the chunks finished before the kill were reused, not recomputed
        assert not (parts / p.name).exists() or (parts / p.name).stat().st_mtime_ns == stamps[p.name]

    ref_out = tmp_path / "ref.npz"
    ref = subprocess.run(cmd + ["--out", str(ref_out)], env=_env(), capture_output=True, text=True, timeout=600)
    assert ref.returncode == 0, ref.stderr
    a, b = MotionPairs.load(out), MotionPairs.load(ref_out)
    for key in ("q", "qd", "xm", "path", "index", "failed_index"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    print(f"motions generate: killed after {len(done)}/5 chunks, resumed; result identical to the uninterrupted run")


SAVER = r"""
import sys, numpy as np
from assocvae import _io
path = sys.argv[1]
big = np.zeros((200_000,), dtype=np.float64)
i = 0
while True:
    i += 1
    big[:] = i
    _io.save_bundle(path, {"x": big}, kind="k", version=1, meta={"i": i})
    print(i, flush=True)
"""


def test_kill_during_save_leaves_previous_file_intact(tmp_path):
    from assocvae import _io

    path = tmp_path / "model.npz"
    _io.save_bundle(path, {"x": np.zeros(200_000)}, kind="k", version=1, meta={"i": 0})
    rng = np.random.default_rng(0)
    seen = []
    for _trial in range(6):
        proc = subprocess.Popen(
            [sys.executable, "-c", SAVER, str(path)],
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            first = proc.stdout.readline()  # one save finished: the next one is under way
            assert first.strip(), proc.stderr.read()
            time.sleep(float(rng.uniform(0.0, 0.05)))
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            proc.stdout.close()
            proc.stderr.close()
        arrays, header = _io.load_bundle(path, kind="k", versions=(1,))  # complete and checksummed
        i = header["meta"]["i"]
        assert np.all(arrays["x"] == i) and i >= 1
        seen.append(i)
    # only temporary files (never the target) may be left behind by a killed save
    leftovers = [p.name for p in tmp_path.iterdir() if p.name != "model.npz"]
    assert all(n.startswith(".model.npz.") and n.endswith(".tmp") for n in leftovers), leftovers
    print(f"atomic save: 6 kills mid-save, file intact each time (versions {seen}), {len(leftovers)} temp files left")


def test_save_error_keeps_previous_file(tmp_path):
    from assocvae import _io

    path = tmp_path / "m.npz"
    _io.save_bundle(path, {"x": np.ones(3)}, kind="k", version=1)

    def boom(f):
        f.write(b"partial")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        _io.atomic_write(path, boom)
    arrays, _ = _io.load_bundle(path, kind="k", versions=(1,))
    np.testing.assert_array_equal(arrays["x"], np.ones(3))
    assert [p.name for p in tmp_path.iterdir()] == ["m.npz"]


# ------------------------------------------------------------ training checkpoints
def _pairs(n=120, seed=0):
    rng = np.random.default_rng(seed)
    return rng.random((n, 784), dtype=np.float32), rng.normal(size=(n, 147))


def _small(**kw):
    from assocvae.vae import AssociativeVAE

    cfg = dict(latent_dim=2, image_hidden=(16,), motion_hidden=(16,), threads=1, seed=7)
    cfg.update(kw)
    return AssociativeVAE(**cfg)


@pytest.mark.parametrize("early_stopping", [None, 2])
def test_fit_resume_from_checkpoint_equals_uninterrupted(tmp_path, early_stopping):
    x, y = _pairs()
    val = _pairs(30, 1)
    kw = dict(validation=val, batch_size=32, seed=3, early_stopping=early_stopping, progress=False)
    ref = _small()
    h_ref = ref.fit(x, y, epochs=6, **kw)
    ck = tmp_path / "ck.npz"
    part = _small()
    part.fit(x, y, epochs=3, checkpoint=ck, checkpoint_every=1, **kw)  # the run "stops" after epoch 3
    resumed = _small()
    h = resumed.fit(x, y, epochs=6, resume_from=ck, checkpoint=ck, **kw)
    assert h == h_ref
    for k, v in ref.core.get_params().items():
        np.testing.assert_array_equal(resumed.core.get_params()[k], v, err_msg=k)


def test_resume_refuses_another_run(tmp_path):
    x, y = _pairs()
    ck = tmp_path / "ck.npz"
    _small().fit(x, y, epochs=1, checkpoint=ck, progress=False)
    with pytest.raises(ValueError, match="another run.*seed"):
        _small().fit(x, y, epochs=2, seed=9, resume_from=ck, progress=False)
    with pytest.raises(ValueError, match="another run.*images"):
        _small().fit(x[::-1], y, epochs=2, resume_from=ck, progress=False)
    with pytest.raises(ValueError, match="another run.*config"):
        _small(latent_dim=3).fit(x, y, epochs=2, resume_from=ck, progress=False)
    ck.write_bytes(ck.read_bytes()[:200])
    with pytest.raises(ValueError, match="unreadable or truncated"):
        _small().fit(x, y, epochs=2, resume_from=ck, progress=False)


def test_train_cli_killed_mid_run_resumes_to_same_weights(tmp_path):
    from assocvae.vae import AssociativeVAE

    x, y = _pairs(600)
    data = tmp_path / "pairs.npz"
    np.savez(data, images=x, xm=y)
    base = [
        sys.executable,
        "-m",
        "assocvae",
        "train",
        str(data),
        "--epochs",
        "12",
        "--batch-size",
        "16",
        "--latent-dim",
        "2",
        "--threads",
        "1",
        "--seed",
        "5",
        "--no-progress",
    ]
    out = tmp_path / "model.npz"
    ck = tmp_path / "model.npz.ckpt.npz"
    _kill_when(
        base + ["--out", str(out), "--checkpoint-every", "1"],
        ck.exists,
        tmp_path / "killed.log",
        "no checkpoint appeared before the run ended",
    )
    assert not out.exists()
    from assocvae import _io
    from assocvae.vae import CHECKPOINT_KIND

    _, header = _io.load_bundle(ck, kind=CHECKPOINT_KIND, versions=(1,))
    killed_at = header["meta"]["history"]["epochs"]
    assert 1 <= killed_at < 12, killed_at
    resumed = subprocess.run(
        base + ["--out", str(out), "--resume"], env=_env(), capture_output=True, text=True, timeout=600
    )
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming from" in resumed.stdout
    ref_out = tmp_path / "ref.npz"
    ref = subprocess.run(base + ["--out", str(ref_out)], env=_env(), capture_output=True, text=True, timeout=600)
    assert ref.returncode == 0, ref.stderr
    a, b = AssociativeVAE.load(out).core.get_params(), AssociativeVAE.load(ref_out).core.get_params()
    for k in b:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    print(f"assocvae train: killed after epoch {killed_at}/12, resumed with --resume; weights identical")


def _quick_cmd(out):
    return [sys.executable, "-m", "assocvae", "run", "--quick", "--out", str(out), "--no-progress", "--threads", "1"]


def _run_quick(out):
    return subprocess.run(_quick_cmd(out), env=_env(), capture_output=True, text=True, timeout=1200)


@pytest.mark.slow
@pytest.mark.parametrize("stage", ["motions", "training", "gmm"])
def test_main_job_killed_in_a_stage_resumes_to_the_uninterrupted_result(tmp_path, stage):
    """`assocvae run` SIGKILL'd inside a stage continues from what that stage had saved, to the same figures."""
    import json

    out = tmp_path / "killed"
    marker = {
        "motions": lambda: any((out / "pairs.npz.parts").glob("chunk-*.npz")),
        "training": lambda: (out / "checkpoints" / "vae_seed0.npz").exists(),
        "gmm": lambda: any((out / "checkpoints" / "gmm").glob("*.npz")),
    }[stage]
    _kill_when(_quick_cmd(out), marker, tmp_path / "killed.log", f"the {stage} stage saved nothing", timeout=900)
    assert not (out / "report.md").exists()
    kept = {p: p.stat().st_mtime_ns for p in (out / "checkpoints").rglob("*.npz")} if stage != "motions" else {}
    resumed = _run_quick(out)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    if stage == "gmm":  # the candidates fitted before the kill were reused, not fitted again
        for p, t in kept.items():
            if p.parent.name == "gmm":
                assert p.stat().st_mtime_ns == t, p.name
    ref = _run_quick(tmp_path / "ref")
    assert ref.returncode == 0, ref.stderr[-3000:]
    got = json.loads((out / "results.json").read_text())["scores"]
    want = json.loads((tmp_path / "ref" / "results.json").read_text())["scores"]
    strip = ("seconds_fit",)
    for a, b in zip(got[0], want[0]):
        assert {k: v for k, v in a.items() if k not in strip} == {k: v for k, v in b.items() if k not in strip}, a[
            "name"
        ]
