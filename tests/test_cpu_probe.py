"""One CPU-feature probe for the whole engine, capped by ASSOCVAE_ISA (docs/design.md, "Kernels and the CPU")."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from assocvae import _core

LEVELS = ("generic", "avx2", "avx512")
_REPORT = (
    "import json; from assocvae import _core; from assocvae._core import vae, gmm;"
    "print(json.dumps({'level': _core.simd_level(), 'hw': _core.hardware_simd_level(),"
    " 'gemm': vae.best_isa(), 'abt': gmm.build_info()['abt_kernel']}))"
)


def _report(cap):
    env = dict(os.environ)
    env.pop("ASSOCVAE_ISA", None)
    if cap is not None:
        env["ASSOCVAE_ISA"] = cap
    out = subprocess.run([sys.executable, "-c", _REPORT], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_levels_are_known_and_ordered():
    assert _core.hardware_simd_level() in LEVELS
    assert LEVELS.index(_core.simd_level()) <= LEVELS.index(_core.hardware_simd_level())


@pytest.mark.parametrize("cap", ["generic", "avx2", "avx512", "nonsense"])
def test_cap_applies_to_every_kernel_family(cap):
    hw = _report(None)["hw"]
    got = _report(cap)
    want = hw if cap == "nonsense" else LEVELS[min(LEVELS.index(cap), LEVELS.index(hw))]
    assert got["hw"] == hw
    assert got["level"] == want
    assert got["gemm"] == want
    assert (got["abt"] == "avx512") == (want == "avx512")
    if want == "generic":
        assert got["abt"] == "eigen"
