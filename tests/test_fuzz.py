"""Parsers and file readers under fuzzing.

Default tier: every seed and regression input in tests/fuzz/corpus/ is replayed
through its target (tests/fuzz/targets.py), plus direct regression tests for
what fuzzing found. Slow tier: each target runs under its coverage-guided
fuzzer for a bounded time (atheris for the Python readers, libFuzzer with
ASan/UBSan for the C++ UniPen parser, when clang is available).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "fuzz"))

import targets  # noqa: E402

FUZZ_SECONDS = int(os.environ.get("ASSOCVAE_FUZZ_SECONDS", "30"))


@pytest.mark.parametrize("name", sorted(targets.TARGETS))
def test_corpus_replays(name):
    files = targets.corpus_files(name)
    assert files, f"no seed corpus for {name}"
    for f in files:
        targets.TARGETS[name](f.read_bytes())  # raises on anything but a documented refusal


def test_cpp_corpus_replays_through_python_binding():
    for name in ("unipen", "unipen_include"):
        for f in targets.corpus_files(name):
            targets.unipen(f.read_bytes().replace(b"\x00", b"\n"))


# ---------------------------------------------------------------- regressions
def test_unipen_label_with_nul_byte_keeps_labels_aligned():
    from assocvae import data

    text = b'.PEN_DOWN\n1 2\n3 4\n.PEN_DOWN\n5 6\n.SEGMENT CHARACTER 0 ? "a\x00b"\n.SEGMENT CHARACTER 1 ? "c"\n'
    out = data.parse_unipen(text)
    assert [s.label for s in out] == ["a\x00b", "c"]
    np.testing.assert_array_equal(out[1].strokes[0], [[5.0, 6.0]])


def test_corrupt_compressed_bundle_is_a_format_error(tmp_path):
    from assocvae import _io

    p = _io.save_bundle(tmp_path / "b.npz", {"a": np.arange(2000.0)}, kind="k", version=1, compress=True)
    raw = bytearray(p.read_bytes())
    mid = len(raw) // 3
    raw[mid : mid + 40] = bytes(40)  # damage the deflate stream, not the zip directory
    p.write_bytes(bytes(raw))
    with pytest.raises(_io.FileFormatError):
        _io.load_bundle(p, kind="k", versions=(1,))


def test_header_without_meta_mapping_is_refused(tmp_path):
    from assocvae import _io
    from assocvae.gmm import GaussianMixture

    g = GaussianMixture(1, seed=0).fit(np.random.default_rng(0).normal(size=(20, 2)))
    p = tmp_path / "g.npz"
    g.save(p)
    with np.load(p) as z:
        arrays = {k: z[k] for k in z.files if k != "__header__"}
        header = json.loads(bytes(z["__header__"]).decode())
    for meta in ([1, 2], "x", None):
        h = dict(header, meta=meta)
        np.savez(p, **arrays, __header__=np.frombuffer(json.dumps(h).encode(), dtype=np.uint8))
        with pytest.raises(_io.FileFormatError, match="meta"):
            GaussianMixture.load(p)


def test_pca_file_with_wrong_array_shapes_is_refused():
    from assocvae.gmm import PCA

    p = PCA(n_components=2).fit(np.random.default_rng(0).normal(size=(20, 3)))
    arrays = p.to_arrays()
    for key, bad in (
        ("components", np.zeros(3)),
        ("mean", np.zeros(5)),
        ("total_variance", np.zeros(2)),
        ("explained_variance", np.array(["a", "b"])),
    ):
        with pytest.raises((ValueError, TypeError), match=key):
            PCA.from_arrays(dict(arrays, **{key: bad}))


def test_unipen_include_cannot_leave_the_root(tmp_path):
    from assocvae import data

    (tmp_path / "root").mkdir()
    secret = tmp_path / "secret.dat"
    secret.write_text(".PEN_DOWN\n1 2\n")
    for name in ("../secret.dat", str(secret), "a/../../secret.dat", "..", "x/.."):
        with pytest.raises(ValueError, match="leaves the include root"):
            data.parse_unipen(f".INCLUDE {name}\n", "t", tmp_path / "root")


# ----------------------------------------------------------------- slow tier
def _stats(log: str) -> tuple[int, int]:
    execs = re.findall(r"stat::number_of_executed_units: (\d+)", log)
    cov = re.findall(r"cov: (\d+)", log)
    return (int(execs[-1]) if execs else 0), (int(cov[-1]) if cov else 0)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(targets.TARGETS))
def test_atheris_finds_nothing(name, tmp_path):
    pytest.importorskip("atheris")
    import assocvae

    here = str(Path(assocvae.__file__).resolve().parents[1])  # the assocvae this process imports
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([here, os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "fuzz" / "run_atheris.py"), name, str(FUZZ_SECONDS), str(tmp_path)],
        env=env,
        capture_output=True,
        text=True,
        timeout=FUZZ_SECONDS + 300,
    )
    execs, cov = _stats(proc.stderr)
    print(f"atheris {name}: {FUZZ_SECONDS} s, {execs} executions, cov {cov}")
    crashes = sorted(tmp_path.glob("crash-*"))
    assert proc.returncode == 0 and not crashes, f"{name}: finding {crashes}\n{proc.stderr[-4000:]}"
    assert execs > 50


@pytest.mark.slow
@pytest.mark.parametrize("name", ["unipen", "unipen_include"])
def test_libfuzzer_finds_nothing(name):
    if shutil.which("clang++") is None:
        pytest.skip("clang++ not available for the libFuzzer build")
    proc = subprocess.run(
        ["bash", str(ROOT / "scripts" / "fuzz.sh"), str(FUZZ_SECONDS), name],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=FUZZ_SECONDS + 900,
    )
    print(proc.stdout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.search(rf"^{name}\s+\d+\s+\d+\s+\d+\s+\d+\s+\d+\s+ok", proc.stdout, re.M), proc.stdout


def test_unipen_include_of_a_folder_is_a_missing_include(tmp_path):
    from assocvae import data

    (tmp_path / "sub").mkdir()
    for name in (".", "sub", "sub/"):
        with pytest.raises(ValueError, match="missing include"):
            data.parse_unipen(f".INCLUDE {name}\n", "t", tmp_path)
