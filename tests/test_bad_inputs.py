"""Every public function refuses bad input by name, accepts any memory layout, never crashes.

The cases live in ``bad_inputs_cases.py`` (also printed as a table by
``scripts/bad_input_table.py``). Each module runs in its own interpreter, so a
segmentation fault or abort shows up as a failed module instead of killing
the test session.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from bad_inputs_cases import MODULES

HERE = Path(__file__).resolve().parent


def run_module_subprocess(module: str, out: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), *filter(None, [env.get("PYTHONPATH")])])
    proc = subprocess.run(
        [sys.executable, str(HERE / "bad_inputs_cases.py"), module, str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, f"{module}: interpreter exited with {proc.returncode}\n{proc.stderr[-3000:]}"
    return json.loads(out.read_text())


@pytest.mark.parametrize("module", MODULES)
def test_bad_inputs(module, tmp_path):
    result = run_module_subprocess(module, tmp_path / "rows.json")
    assert not result["uncovered"], f"public names without a bad-input case: {result['uncovered']}"
    rows = result["rows"]
    assert len(rows) >= 10
    bad = [f"{r['func']}({r['arg']}={r['input']}): {r['outcome']} {r['detail']}" for r in rows if not r["ok"]]
    assert not bad, "\n".join(bad)
    # every kind of corruption was tried somewhere in the module
    tried = {r["input"] for r in rows}
    if any(r["expect"] == "same" for r in rows if r["input"] == "Fortran order"):
        assert {"NaN", "empty", "Fortran order", "non-contiguous view"} <= tried


def test_refusal_happens_before_engine_work():
    """A refused argument leaves no trace: the model still gives its earlier result."""
    import numpy as np
    from assocvae.vae import AssociativeVAE

    m = AssociativeVAE(image_dim=784, motion_dim=147, latent_dim=2, image_hidden=(8,), motion_hidden=(8,), threads=1)
    x = np.random.default_rng(0).random((4, 784), dtype=np.float32)
    ref = m.encode(x, "image")
    bad = x.copy()
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match="x: contains NaN"):
        m.encode(bad, "image")
    with pytest.raises(ValueError, match="magnitude above"):
        m.encode(np.full((2, 147), 1e300), "motion")
    for a, b in zip(ref, m.encode(np.asfortranarray(x), "image")):
        np.testing.assert_array_equal(a, b)
