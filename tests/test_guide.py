"""Every code block of the user guide (docs/guide/*.md) and of the README runs, so that they cannot go stale.

The fenced blocks of a page are taken in order, in one temporary folder per page that holds
``report/`` (a copy of a quick run's report: ``assocvae run --quick --out report``),
``letter.png`` (one letter as a user would photograph it) and ``examples/`` (the checkout's):

- ``python`` blocks are executed in one namespace per page;
- ``bash`` / ``console`` blocks are read command by command (``\\`` continues a line, ``#`` starts a
  comment, ``NAME=value`` words in front set the environment): ``assocvae ...`` runs through the
  command line's ``main``; ``python X.py`` runs from the checkout's root (a ``>`` writes its output
  into the page's folder) and must name a script that exists and the flags it defines; ``pip
  install`` must name extras that ``pyproject.toml`` defines; ``bash scripts/X.sh`` and ``jupyter lab
  DIR`` must name files that exist. Any other command
  fails the test: a block that holds one says why it is not run.

A MyST comment on the line just above a block says how it is checked instead:

- ``% guide-test: parse-only (why)``: never run. Python is compiled, ``assocvae`` commands are
  parsed by the command line's argparse (an unknown option or command fails), the rest is checked
  as above;
- ``% guide-test: slow (why)``: run in the slow tier (``--runslow``), parsed otherwise.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "guide"
README = ROOT / "README.md"
PAGES = sorted(GUIDE.glob("*.md"))
MARKER = re.compile(r"^%\s*guide-test:\s*(parse-only|slow)\b")
FENCE = re.compile(r"^```([\w-]*)\s*$")
RUN, PARSE, SLOW = "run", "parse-only", "slow"


@dataclass
class Block:
    lang: str
    code: str
    mode: str
    line: int  # 1-based line of the opening fence


def blocks(path: Path) -> list[Block]:
    """The fenced code blocks of a Markdown page, each with the mode its marker gives (default: run)."""
    lines = path.read_text().splitlines()
    out, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        start, lang = i, m.group(1)
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        marker = MARKER.match(lines[start - 1]) if start > 0 else None
        out.append(Block(lang, "\n".join(lines[start + 1 : j]) + "\n", marker.group(1) if marker else RUN, start + 1))
        i = j + 1
    return out


def commands(code: str) -> list[list[str]]:
    """The command lines of a shell block, split into words (continuations joined, comments dropped)."""
    out = []
    for line in code.replace("\\\n", " ").splitlines():
        words = shlex.split(line, comments=True)
        if words:
            out.append(words)
    return out


def _extras() -> set[str]:
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        tomllib = pytest.importorskip("tomli")
    with open(ROOT / "pyproject.toml", "rb") as f:
        return set(tomllib.load(f)["project"]["optional-dependencies"])


def _check_flags(script: Path, args: list[str], where: str) -> None:
    text = script.read_text()
    for a in args:
        if a.startswith("--"):
            flag = a.split("=")[0]
            assert f'"{flag}"' in text, f"{where}: {script.relative_to(ROOT)} defines no option {flag}"


def check_command(words: list[str], *, run: bool, cwd: Path, where: str) -> None:
    """Check (and with ``run``, execute) one command of a shell block."""
    env = {}
    while words and re.match(r"^[A-Z_][A-Z0-9_]*=", words[0]):
        k, v = words.pop(0).split("=", 1)
        env[k] = v
    cmd, args = words[0], words[1:]
    if cmd == "assocvae":
        from assocvae.cli import build_parser, main

        if not run:
            try:
                build_parser().parse_args(args)
            except SystemExit as exc:  # argparse's answer to an unknown command or option
                pytest.fail(f"{where}: `assocvae {' '.join(args)}` does not parse (exit {exc.code})")
            return
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(args)
        assert rc == 0, f"{where}: `assocvae {' '.join(args)}` exited {rc}\n{out.getvalue()[-2000:]}{err.getvalue()}"
    elif cmd in ("pip", "pip3"):
        assert args[:1] == ["install"], f"{where}: {words}"
        for spec in args[1:]:
            m = re.fullmatch(r"(?:\.|assocvae)\[([\w,-]+)\]", spec)
            if m:
                missing = set(m.group(1).split(",")) - _extras()
                assert not missing, f"{where}: pyproject.toml has no extra {missing}"
            else:
                assert spec == "." or spec.startswith("-"), f"{where}: pip install {spec}?"
    elif cmd in ("sudo", "apt-get"):
        assert "apt-get" in words and "install" in words, f"{where}: {words}"
    elif cmd == "bash":
        assert (ROOT / args[0]).is_file(), f"{where}: no script {args[0]}"
    elif cmd in ("python", "python3"):
        script = ROOT / args[0]
        assert script.is_file(), f"{where}: no script {args[0]}"
        _check_flags(script, args[1:], where)
        if run:
            redirect = args.index(">") if ">" in args else None
            argv = args[:redirect] if redirect is not None else args
            if "PYTHONPATH" in env:  # the command is written for the checkout's root
                if env["PYTHONPATH"] == "python" and not list((ROOT / "python" / "assocvae").glob("_core*.so")):
                    # a checkout without the in-place build: its sources would hide the installed
                    # package (the same commit, built by the test command's set-up)
                    del env["PYTHONPATH"]
                else:
                    env["PYTHONPATH"] = str(ROOT / env["PYTHONPATH"])
            proc = subprocess.run(
                [sys.executable, str(ROOT / argv[0]), *argv[1:]],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=300,
                env=dict(os.environ, **env),
            )
            assert proc.returncode == 0, f"{where}: {words}\n{proc.stderr[-3000:]}"
            if redirect is not None:
                (cwd / args[redirect + 1]).write_text(proc.stdout)
    elif cmd == "jupyter":
        assert args[0] == "lab" and (ROOT / args[1]).is_dir(), f"{where}: {words}"
    elif cmd == "curl":
        assert not run, f"{where}: curl needs a server: mark the block parse-only"
    else:
        pytest.fail(f"{where}: the tests do not know how to check `{cmd}`: mark the block or teach tests/test_guide.py")


def _letter_png(path: Path) -> None:
    import cv2
    import numpy as np
    from assocvae import data

    stroke = data.preprocess(data.generate_synthetic(1, classes="a", seed=3))
    picture = data.render(stroke, size=112)[0].reshape(112, 112)
    cv2.imwrite(str(path), ((1 - picture) * 255).astype(np.uint8))


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def run_page(path: Path, folder: Path, quick_report: Path, *, slow: bool) -> None:
    # hard links where the file system allows: every file of the package is replaced, never rewritten in place
    shutil.copytree(quick_report, folder / "report", copy_function=_link_or_copy)
    _letter_png(folder / "letter.png")
    (folder / "examples").symlink_to(ROOT / "examples")  # the pages' commands run from the checkout's root
    scope: dict = {"__name__": "__guide__"}
    old = Path.cwd()
    os.chdir(folder)
    try:
        for b in blocks(path):
            where = f"{path.relative_to(ROOT)}:{b.line}"
            run = b.mode == RUN or (b.mode == SLOW and slow)
            if b.lang == "python":
                code = compile(b.code, where, "exec")
                if run:
                    exec(code, scope)
            elif b.lang in ("bash", "console"):
                for words in commands(b.code):
                    check_command(words, run=run, cwd=folder, where=where)
    finally:
        os.chdir(old)


def _slow(config) -> bool:
    return bool(config.getoption("--runslow") or os.environ.get("ASSOCVAE_SLOW") == "1")


@pytest.fixture
def quiet_plots(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")


@pytest.mark.parametrize("page", PAGES + [README], ids=lambda p: p.stem)
def test_the_code_of_the_page_runs(page, quick_report, tmp_path, request, quiet_plots):
    run_page(page, tmp_path, quick_report, slow=_slow(request.config))


def test_every_guide_page_is_in_the_table_of_contents():
    index = (ROOT / "docs" / "index.rst").read_text()
    assert PAGES, "docs/guide holds the user guide"
    for page in PAGES:
        assert f"guide/{page.stem}" in index, page.name


def test_every_block_not_run_says_why():
    for page in PAGES + [README]:
        lines = page.read_text().splitlines()
        for b in blocks(page):
            assert b.lang in ("python", "bash", "console", "toml", "text", ""), f"{page.name}:{b.line}: {b.lang}"
            if b.mode != RUN:
                assert re.search(r"guide-test: [\w-]+ \(.+\)", lines[b.line - 2]), f"{page.name}:{b.line}: say why"
    runnable = [p for p in PAGES if any(b.mode == RUN and b.lang in ("python", "bash") for b in blocks(p))]
    assert len(runnable) >= len(PAGES) - 1, "most pages have code the tests run"


def test_the_readme_is_a_landing_page():
    text = README.read_text()
    assert len(text.splitlines()) <= 200
    image = re.search(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert image and (ROOT / image.group(1)).is_file(), "the README's picture is committed"
    for target in re.findall(r"\]\(((?:docs|scripts|benchmarks)/[^)#]*)", text):
        assert (ROOT / target).exists(), target
    assert "CONTRIBUTING.md" in text and (ROOT / "CONTRIBUTING.md").is_file()


def test_the_readme_lists_every_command():
    from assocvae.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    table = re.findall(r"^\| `assocvae (\w+)", README.read_text(), flags=re.M)
    assert sorted(table) == sorted(sub.choices), (table, sorted(sub.choices))


def test_the_files_the_pages_name_exist():
    """A path of the checkout named in a page (`benchmarks/bench_vae.py`, `tests/test_sim.py`, ...) exists."""
    pattern = re.compile(r"`((?:benchmarks|scripts|tests|examples|notebooks|python|cpp|docs)/[^`\s]*)`")
    missing = []
    for page in PAGES + [README, ROOT / "CONTRIBUTING.md"]:
        for path in pattern.findall(page.read_text()):
            path = path.split(":")[0].rstrip(".,")
            if "<" in path or "N" * 3 in path:
                continue  # a pattern (`benchmarks/results/<topic>.md`, `chunk-NNNNN.npz`)
            if not (list(ROOT.glob(path)) if "*" in path else (ROOT / path).exists()):
                missing.append(f"{page.name}: {path}")
    assert not missing, missing
