"""benchmarks/peers_multivae.py on its smallest configuration (torch and MultiVae needed: docs/peers.md)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _peers_available() -> str | None:
    for mod in ("torch", "multivae", "pythae"):
        if importlib.util.find_spec(mod) is None:
            return f"{mod} is not installed (the peers environment: scripts/setup_peers.sh, docs/peers.md)"
    return None


@pytest.fixture
def peers_multivae():
    """The benchmark module, imported from benchmarks/ (skips where torch or MultiVae is missing)."""
    why = _peers_available()
    if why:
        pytest.skip(why)
    sys.path.insert(0, str(BENCH))
    try:
        import peers_multivae as module
    finally:
        sys.path.remove(str(BENCH))
    return module


def test_the_shim_stands_in_and_refuses_use():
    sys.path.insert(0, str(BENCH))
    try:
        from peers_shim._stub import stub_module
    finally:
        sys.path.remove(str(BENCH))
    mod = stub_module("assocvae_test_shim_module")
    try:
        made = mod.ToTensor()  # what a default argument does when MultiVae defines its MNIST classes
        with pytest.raises(RuntimeError, match="not available"):
            made(np.zeros(3))
        with pytest.raises(RuntimeError, match="not available"):
            made.anything  # noqa: B018
    finally:
        del sys.modules["assocvae_test_shim_module"]


def test_smoke_run_compares_every_model(tmp_path, peers_multivae):
    out = tmp_path / "peers.json"
    assert peers_multivae.main(["--smoke", "--sets", "synthetic", "--work", str(tmp_path), "--json", str(out)]) == 0
    res = json.loads(out.read_text())["sets"]["synthetic"]
    rows = res["per_seed"][0]
    expected = {"associative VAE"} | {f"MultiVae {m}" for m in peers_multivae.PEERS}
    assert expected <= set(rows), set(rows)
    for name in expected:
        row = rows[name]
        for key in ("basis_error", "shape_mm", "motion_to_image_mae", "s_per_epoch", "us_one_image"):
            assert np.isfinite(row[key]) and row[key] > 0, (name, key, row[key])
        assert 0 <= row["image_iou"] <= 1 and 0 <= row["coherence"] <= 1
        assert row["epochs"] >= 1
    # the same test letters for every model
    assert len({rows[n]["n_test"] for n in expected}) == 1
    assert "| MultiVae JMVAE |" in res["table"] and any("JMVAE" in v for v in res["verdict"])


def test_unipen_is_skipped_with_a_message_when_absent(tmp_path, capsys, peers_multivae):
    out = tmp_path / "peers.json"
    nowhere = str(tmp_path / "nowhere")
    code = peers_multivae.main(
        ["--smoke", "--sets", "unipen", "--root", nowhere, "--work", str(tmp_path), "--json", str(out)]
    )
    assert code == 0
    assert "skipped: no UniPen copy" in capsys.readouterr().out
    assert "skipped" in json.loads(out.read_text())["sets"]["unipen"]
