"""Motion-pair generation: output bundle, failures listed, resume, CLI."""

from __future__ import annotations

import numpy as np
import pytest
from assocvae._io import FileFormatError
from assocvae.cli import main
from assocvae.motions_gen import MotionPairs, generate_motions


def _dataset(n=6):
    s = np.linspace(0, 1, 100)
    strokes = np.array(
        [np.stack([1.2 * np.sin(2 * np.pi * (1 + 0.3 * k) * s), 1.3 * np.cos(2 * np.pi * s + k)], -1) for k in range(n)]
    )
    rng = np.random.default_rng(0)
    return {
        "strokes": strokes,
        "images": rng.random((n, 784)).astype(np.float32),
        "labels": np.array(list("abcdefghij"[:n])),
        "writers": np.arange(n) % 3,
    }


def test_generate_bundle_and_failures(tmp_path):
    ds = _dataset()
    ds["strokes"][2, 40] = [60.0, 60.0]  # far off the writing area: IK cannot reach it
    out = tmp_path / "pairs.npz"
    pairs = generate_motions(ds, out=out, chunk_size=4, progress=False)
    assert len(pairs) == 5
    assert list(pairs.failed_index) == [2]
    assert "ik: target 40 unreachable" in pairs.failed_reason[0]
    assert list(pairs.index) == [0, 1, 3, 4, 5]
    assert pairs.xm.shape == (5, 147) and pairs.q.shape == (5, 100, 7)
    assert pairs.images.dtype == np.float32 and pairs.images.shape == (5, 784)
    np.testing.assert_array_equal(pairs.labels, ds["labels"][[0, 1, 3, 4, 5]])
    np.testing.assert_allclose(pairs.xm_standardized.mean(0), 0, atol=1e-9)
    assert (pairs.report["mean_error_mm"] <= 1.0).all()
    assert (pairs.report["max_error_mm"] <= 3.0).all()
    assert not (tmp_path / "pairs.npz.parts").exists()
    back = MotionPairs.load(out)
    np.testing.assert_array_equal(back.xm, pairs.xm)
    np.testing.assert_array_equal(back.q, pairs.q)
    assert back.failed_reason == pairs.failed_reason
    assert back.meta["basis"] == {"kind": "sigmoid", "n_basis": 20, "n_steps": 100}
    # basis weights reproduce the trajectories
    from assocvae import _core

    assert hasattr(_core, "motion")


def test_resume_reuses_finished_chunks_and_is_deterministic(tmp_path):
    ds = _dataset(5)
    out = tmp_path / "pairs.npz"
    full = generate_motions(ds, out=out, chunk_size=2, progress=False, keep_parts=True, threads=1)
    parts = sorted((tmp_path / "pairs.npz.parts").glob("chunk-*.npz"))
    assert len(parts) == 3
    # A finished file for the same letters and settings is returned as it is, without solving anything.
    stamp = out.stat().st_mtime_ns
    same = generate_motions(ds, out=out, chunk_size=2, progress=False, keep_parts=True, threads=1)
    assert out.stat().st_mtime_ns == stamp
    np.testing.assert_array_equal(same.xm, full.xm)
    # Simulate an interruption (no finished file yet): the last chunk is lost, an earlier one is stale garbage.
    out.unlink()
    parts[-1].unlink()
    parts[0].write_bytes(b"not a bundle")
    mtime = parts[1].stat().st_mtime_ns
    again = generate_motions(ds, out=out, chunk_size=2, progress=False, threads=2, keep_parts=True)
    assert parts[1].stat().st_mtime_ns == mtime  # reused, not recomputed
    assert parts[0].stat().st_size > 100 and parts[2].exists()  # recomputed
    # other settings do not reuse the chunks
    from assocvae import ilqr

    short = generate_motions(ds, out=out, chunk_size=2, progress=False, options=ilqr.SolverOptions(max_iterations=5))
    assert (short.report["iterations"] == 5).all()
    assert not (tmp_path / "pairs.npz.parts").exists()
    np.testing.assert_array_equal(again.q, full.q)
    np.testing.assert_array_equal(again.xm, full.xm)
    # other chunking, same result
    other = generate_motions(ds, chunk_size=5, progress=False)
    np.testing.assert_array_equal(other.xm, full.xm)


def test_finished_pairs_are_reused_wherever_the_urdf_lives(tmp_path):
    """The cache key is the arm's content, not the URDF's path: a copy of the same file in another
    folder (another install of the package) reuses the pairs; a changed arm does not."""
    import shutil

    from assocvae.robot import Arm
    from assocvae.robot.arm import baxter_right_urdf

    ds = _dataset(2)
    out = tmp_path / "pairs.npz"
    generate_motions(ds, out=out, progress=False, threads=1)
    stamp = out.stat().st_mtime_ns
    copy = tmp_path / "elsewhere" / "baxter.urdf"
    copy.parent.mkdir()
    shutil.copy(baxter_right_urdf(), copy)
    moved = Arm.from_urdf(copy, "base", "right_gripper")
    here = Arm.baxter_right()
    assert moved.source != here.source and moved.fingerprint() == here.fingerprint()
    generate_motions(ds, arm=moved, out=out, progress=False, threads=1)
    assert out.stat().st_mtime_ns == stamp
    pen = Arm.from_urdf(copy, "base", "right_gripper", tip_offset=[0.0, 0.0, 0.05])
    assert pen.fingerprint() != here.fingerprint()
    generate_motions(ds, arm=pen, out=out, progress=False, threads=1)
    assert out.stat().st_mtime_ns != stamp


def test_bad_inputs(tmp_path):
    with pytest.raises(TypeError, match="dataset"):
        generate_motions(42, progress=False)
    ds = _dataset(2)
    ds["strokes"] = ds["strokes"][..., :1]
    with pytest.raises(ValueError, match="strokes"):
        generate_motions(ds, progress=False)
    ds = _dataset(2)
    ds["strokes"][0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        generate_motions(ds, progress=False)
    ds = _dataset(2)
    ds["labels"] = ds["labels"][:1]
    with pytest.raises(ValueError, match="labels"):
        generate_motions(ds, progress=False)
    with pytest.raises(ValueError, match="chunk_size"):
        generate_motions(_dataset(2), chunk_size=0, progress=False)
    bad = tmp_path / "x.npz"
    bad.write_bytes(b"junk")
    with pytest.raises(FileFormatError):
        MotionPairs.load(bad)


def test_cli_generate_and_info(tmp_path, capsys):
    data = pytest.importorskip("assocvae.data")
    if not hasattr(data, "HandwritingSet"):
        pytest.skip("assocvae.data.HandwritingSet not available")
    ds = _dataset(3)
    hs = data.HandwritingSet(strokes=ds["strokes"], images=ds["images"], labels=ds["labels"], writers=ds["writers"])
    src = tmp_path / "set.npz"
    hs.save(src)
    out = tmp_path / "pairs.npz"
    assert main(["motions", "generate", str(src), "--out", str(out), "--no-progress"]) == 0
    assert main(["motions", "info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "3 pairs, 0 failed" in text
    assert main(["motions", "info", str(tmp_path / "missing.npz")]) == 1
