"""Coverage-guided fuzzing of one Python-level reader with atheris.

    python tests/fuzz/run_atheris.py <target> <seconds> [work-corpus-dir]

The seed corpus tests/fuzz/corpus/<target>/ is read (never written: new inputs
go to the work directory, default a temporary one); the assocvae package is
instrumented for coverage. Crashing inputs are written as crash-<sha1> into
the work directory. libFuzzer's final statistics (executions, coverage) are
printed on stderr.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import atheris

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

with atheris.instrument_imports(include=["assocvae"]):
    import assocvae  # noqa: F401
    import assocvae._io  # noqa: F401
    import assocvae.baselines  # noqa: F401
    import assocvae.data  # noqa: F401
    import assocvae.gmm  # noqa: F401
    import assocvae.motion  # noqa: F401
    import assocvae.robot  # noqa: F401
    import assocvae.vae  # noqa: F401

import targets  # noqa: E402


def main() -> None:
    name, seconds = sys.argv[1], int(sys.argv[2])
    work = Path(sys.argv[3]) if len(sys.argv) > 3 else Path(tempfile.mkdtemp(prefix=f"fuzz-{name}-"))
    work.mkdir(parents=True, exist_ok=True)
    one = targets.TARGETS[name]
    if name.startswith("model_"):
        targets._seed_bundles()  # build the seed models before the clock starts
    args = [
        sys.argv[0],
        f"-max_total_time={seconds}",
        "-print_final_stats=1",
        "-rss_limit_mb=4096",
        "-timeout=20",
        f"-artifact_prefix={work}{os.sep}",
        str(work),
        str(targets.CORPUS / name),
    ]
    atheris.Setup(args, one)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
