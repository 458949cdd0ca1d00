"""benchmarks/bench_gmm.py and gmm_full_before_after.py on their smallest full-covariance case."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"

pytest.importorskip("sklearn", reason="scikit-learn is the benchmark's peer (extra test)")

# a minute or more on 2 cores (data, four subprocesses): benchmarks, not the engine's tests
pytestmark = pytest.mark.slow


def _run(*args: str) -> str:
    out = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def test_full_joint_case_agrees_with_scikit_learn_from_the_same_start():
    # 931 raw dimensions with full covariances, the case the triangular products serve
    text = _run(str(BENCH / "bench_gmm.py"), "--quick", "--case", "full-joint", "--max-iter", "2")
    assert "full-joint: N=3000 D=931 K=3" in text
    line = next(s for s in text.splitlines() if s.startswith("speed-up"))
    diff = float(line.split("final loglik ours - sklearn = ")[1].split(";")[0])
    assert abs(diff) < 1e-6


def test_before_after_script_reports_the_same_bits_for_the_same_engine():
    # this checkout against itself: both columns are one engine, so the bits must agree
    text = _run(
        str(BENCH / "gmm_full_before_after.py"),
        "--old",
        str(ROOT / "python"),
        "--quick",
        "--max-iter",
        "1",
        "--rounds",
        "1",
    )
    assert "lower bounds the same bits" in text
    assert "old / new" in text
