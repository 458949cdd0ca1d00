"""The engine's AVX-512 paths checked on any x86-64 machine (slow tier).

scripts/emulated_avx512.sh compiles the engine and its C++ tests with every intrinsic
from SIMDe and the CPU probe reporting AVX-512, so the AVX-512 kernels run emulated on a
CPU without them; scripts/simd_equivalence.sh compares the kernels written once against
a lane type with the hand-written ones they replaced. Both need Debian's libsimde-dev.
"""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SIMDE = Path("/usr/include/simde/x86/avx512.h")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86-64 only"),
    pytest.mark.skipif(not SIMDE.is_file(), reason="SIMDe is not installed (apt-get install libsimde-dev)"),
]


def test_cpp_tests_pass_with_the_avx512_paths_emulated(tmp_path):
    proc = subprocess.run(
        ["bash", str(ROOT / "scripts" / "emulated_avx512.sh"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=3600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert " passed, 0 failed" in proc.stdout
    assert "(skipped: this CPU has no AVX-512F)" not in proc.stdout  # the AVX-512 cases ran


# The last commit whose vector kernels were written out by hand for each width.
HAND_WRITTEN = "1a37b1148a55997106e93d9feac2d4f22abea5a5"


def test_lane_kernels_give_the_hand_written_kernels_bits():
    """The kernels written once against a lane type give, on both paths, the output bits of
    the hand-written AVX2 and AVX-512 forms they replaced (a kernel change that alters what
    it computes fails here until the reference is moved on purpose)."""
    have = subprocess.run(["git", "cat-file", "-e", f"{HAND_WRITTEN}^{{commit}}"], cwd=ROOT, capture_output=True)
    if have.returncode != 0:
        pytest.skip(f"not a git checkout with commit {HAND_WRITTEN[:7]} (a shallow clone?)")
    proc = subprocess.run(
        ["bash", str(ROOT / "scripts" / "simd_equivalence.sh"), HAND_WRITTEN],
        capture_output=True,
        text=True,
        timeout=1800,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert proc.stdout.count("the same bits") == 6
