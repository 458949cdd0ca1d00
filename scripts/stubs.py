"""Regenerate the committed type stubs of the compiled module (python/assocvae/_core/*.pyi).

    PYTHONPATH=python .venv/bin/python scripts/stubs.py          # rewrite the stubs
    PYTHONPATH=python .venv/bin/python scripts/stubs.py --check  # exit 1 if they are out of date

pybind11-stubgen writes each read/write field of the bound option structs as a property
with a getter and a setter; where neither carries a docstring, this writes the field as
an annotated attribute (``iterations: int``), which is what a type checker reads from the
pair, in one line instead of six. Everything else is stubgen's output as it is.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUBS = ROOT / "python" / "assocvae" / "_core"

_PAIR = re.compile(
    r"^(?P<ind>[ \t]+)@property\n"
    r"(?P=ind)def (?P<name>\w+)\(self\) -> (?P<type>[^\n]+):\n"
    r"(?P=ind)[ \t]+\.\.\.\n"
    r"(?P=ind)@(?P=name)\.setter\n"
    r"(?P=ind)def (?P=name)\(self, \w+: [^\n]+\) -> None:\n"
    r"(?P=ind)[ \t]+\.\.\.\n",
    re.M,
)


def condense(text: str) -> str:
    """Each undocumented getter/setter property pair of a stub as an annotated attribute."""
    return _PAIR.sub(lambda m: f"{m['ind']}{m['name']}: {m['type']}\n", text)


def stubgen() -> str | None:
    """pybind11-stubgen beside this Python (a venv's) or on PATH; None where it is not installed."""
    beside = Path(sys.executable).parent / "pybind11-stubgen"
    return str(beside) if beside.exists() else shutil.which("pybind11-stubgen")


def generate(out: Path, module_root: Path | None = None) -> list[Path]:
    """Run pybind11-stubgen on assocvae._core into ``out``; the condensed stubs written there."""
    exe = stubgen()
    if exe is None:
        raise SystemExit("stubs: pybind11-stubgen is not installed (the test extra has it)")
    env = dict(os.environ)
    if module_root is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(module_root), env.get("PYTHONPATH", "")])
    proc = subprocess.run([exe, "assocvae._core", "-o", str(out)], env=env, capture_output=True, text=True, timeout=300)
    if proc.returncode != 0 or "ERROR" in proc.stderr:
        raise RuntimeError(f"pybind11-stubgen failed:\n{proc.stderr[-2000:]}")
    made = sorted((out / "assocvae" / "_core").glob("*.pyi"))
    for path in made:
        path.write_text(condense(path.read_text()))
    return made


def _differs(made: Path, committed: Path) -> bool:
    return not committed.is_file() or committed.read_text() != made.read_text()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed stubs, write nothing")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        made = generate(Path(tmp))
        stale = [p.name for p in made if _differs(p, STUBS / p.name)]
        if args.check:
            print("stubs: " + (f"out of date: {', '.join(stale)}" if stale else "current"))
            return 1 if stale else 0
        for p in made:
            (STUBS / p.name).write_text(p.read_text())
        print(f"stubs: wrote {len(made)} files ({len(stale)} changed) to {STUBS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
