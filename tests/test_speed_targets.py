"""benchmarks/speed_targets.py: the targets' verdicts, and one real smoke run of its three benchmarks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import speed_targets as st  # noqa: E402


def _figs(**over):
    base = dict(
        train_1=0.61,
        train_2=0.50,
        train_2_torch=2.4,
        cem_1_torch=1.7,
        cem_n_torch=None,
        cem_n_ms=5.2,
        gmm_diag=3.08,
    )
    return {**base, **over}


def test_each_target_is_judged_on_its_own_side_of_its_threshold():
    assert st.met("train_1", 0.61, 0.60) == "met"
    assert st.met("train_2", 0.50, 0.55) == "missed"
    assert st.met("cem_n_ms", 5.2, 5.0) == "missed"  # a latency: at most
    assert st.met("cem_n_ms", 4.9, 5.0) == "met"
    assert st.met("cem_n_torch", None, 2.0) == "not measured"
    assert st.met("cem_n_torch", 1.9974, 2.0) == "missed" and st.fmt("cem_n_torch", 1.9974) == "1.997x"


def test_table_has_a_row_per_target_and_a_column_pair_per_path():
    text = st.table(["avx512", "avx2"], {"avx512": _figs(), "avx2": _figs(train_1=0.3, gmm_diag=None)})
    rows = text.splitlines()
    assert len(rows) == 2 + len(st.TARGETS)
    assert rows[0].count("|") == 3 + 2 * 2
    train_1 = next(r for r in rows if "1 thread: share" in r)
    assert "61.0 % | met" in train_1 and "30.0 % | missed" in train_1
    gmm = next(r for r in rows if "GMM diag" in r)
    assert "3.080x | met" in gmm and "- | not measured" in gmm
    smoke = st.table(["avx2"], {"avx2": _figs()}, smoke=True)
    assert "met" not in smoke.replace("measured", "") and "smoke run" in smoke


def test_an_unknown_or_unsupported_path_is_refused_before_anything_runs(tmp_path):
    refused = ["sse9"] + (["avx512"] if st.default_paths()[0] != "avx512" else [])
    for isa in refused:
        with pytest.raises(SystemExit, match="--isa"):
            st.main(["--isa", isa, "--out", str(tmp_path / "t")])
        assert not (tmp_path / "t").exists()


@pytest.mark.slow
def test_smoke_run_measures_all_three_benchmarks_and_writes_the_table(tmp_path):
    pytest.importorskip("sklearn", reason="scikit-learn is the GMM benchmark's peer (extra test)")
    out = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "speed_targets.py"),
            "--isa",
            "generic",
            "--quick",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=900,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    figs = json.loads((tmp_path / "targets.json").read_text())["figures"]["generic"]
    assert 0 < figs["train_1"] < 1 and 0 < figs["train_2"] < 1  # shares of a measured peak
    assert figs["cem_n_ms"] > 0 and figs["gmm_diag"] > 0
    text = (tmp_path / "targets.md").read_text()
    assert "smoke run" in text and text.count("\n| ") == 2 + len(st.TARGETS)
    for name in ("vae", "cem", "gmm"):  # each benchmark ran on the path asked for, and said so
        assert "engine kernels: generic" in (tmp_path / f"{name}_generic.txt").read_text()


def test_paired_blocks_alternate_which_side_runs_first_after_the_settle():
    import bench_cem  # noqa: PLC0415  (benchmarks/ is on the path above)

    calls: list[str] = []
    a, b = bench_cem._paired(lambda: calls.append("ours"), lambda: calls.append("peer"), 8, 2, 0.0)
    assert len(a) == len(b) == 4
    # each block: one untimed call and two timed ones; pairs alternate ours-first and peer-first
    firsts = [calls[i] for i in range(0, len(calls), 6)]
    assert firsts == ["ours", "peer", "ours", "peer"]
    assert calls.count("ours") == calls.count("peer") == 12
    calls.clear()  # alternate=False (for measuring the order's effect): ours always first
    bench_cem._paired(lambda: calls.append("ours"), lambda: calls.append("peer"), 8, 2, 0.0, alternate=False)
    assert [calls[i] for i in range(0, len(calls), 6)] == ["ours"] * 4
