"""The house: no import circle in the package and no module over 800 lines.

The import graph is built from the source with :mod:`ast` (nothing is imported):
every ``import`` / ``from ... import`` statement anywhere in a module counts,
at module level or inside a function, a method or a ``try`` block, because an
import hidden in a function is still a dependency and a circle through it is
still a circle. Imports under ``if TYPE_CHECKING:`` count too (the strict
reading): they never run, but a module that names another's types for the
checker still depends on it, and the package has no such circle either.
(``typing_edges=False`` leaves them out, for a look at the run-time graph
alone.) An edge goes from a module to the
package module it names; ``from pkg import name`` goes to ``pkg.name`` when
that is a module of the package (compiled extensions such as ``_core`` count)
and to ``pkg`` otherwise. A package's ``__init__`` is the node of the package
itself, and an edge from a module to a package above it counts too: a module
that reaches back into the ``__init__`` that imports it is a circle.
"""

from __future__ import annotations

import ast
import importlib
import textwrap
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "assocvae"
MAX_LINES = 800


# ------------------------------------------------------------------ graph
def _modules(root: Path) -> dict[str, Path]:
    """Dotted name -> source file for every ``.py`` under ``root`` (a package)."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    for path in sorted([*root.rglob("*.so"), *root.rglob("*.pyd")]):
        rel = path.relative_to(root.parent)
        name = ".".join([*rel.parts[:-1], rel.name.split(".")[0]])
        out.setdefault(name, path)
    # the compiled module by its committed stubs too (a checkout without the in-place build)
    for path in sorted(root.rglob("*.pyi")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out.setdefault(".".join(parts), path)
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, typing_edges: bool):
    """Yield every Import / ImportFrom node, skipping ``if TYPE_CHECKING:`` bodies unless asked."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        if isinstance(node, ast.If) and _is_type_checking(node.test) and not typing_edges:
            stack.extend(node.orelse)
            continue
        stack.extend(ast.iter_child_nodes(node))


def import_graph(root: Path, typing_edges: bool = True) -> dict[str, set[str]]:
    """Module -> package modules it imports, for the package at ``root``."""
    mods = _modules(root)
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        if path.suffix != ".py":
            continue  # a compiled extension: imports nothing of the package
        is_pkg = path.name == "__init__.py"
        here = mod.split(".") if is_pkg else mod.split(".")[:-1]
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in _imports(tree, typing_edges):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                if node.level:
                    base = here[: len(here) - (node.level - 1)]
                    base_name = ".".join(base + ([node.module] if node.module else []))
                else:
                    base_name = node.module or ""
                for a in node.names:
                    sub = f"{base_name}.{a.name}"
                    targets.append(sub if sub in mods else base_name)
            for t in targets:
                # the longest prefix that is a module of the package
                parts = t.split(".")
                while parts and ".".join(parts) not in mods:
                    parts.pop()
                if not parts:
                    continue
                target = ".".join(parts)
                if target == mod:
                    continue
                graph[mod].add(target)
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def long_modules(root: Path, limit: int = MAX_LINES) -> dict[str, int]:
    """Modules of the package longer than ``limit`` lines."""
    out = {}
    for mod, path in _modules(root).items():
        if path.suffix != ".py":
            continue
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > limit:
            out[mod] = n
    return out


# ------------------------------------------------------------------ the package
def test_no_import_circle():
    cycles = find_cycles(import_graph(PACKAGE))
    assert not cycles, f"import circles in the package (TYPE_CHECKING imports included): {cycles}"


def test_the_graph_sees_the_package():
    graph = import_graph(PACKAGE)
    # the two lower modules that broke the known circles, and a function-level import
    assert {"assocvae._motion_pairs", "assocvae.cluster"} <= graph["assocvae.motions_gen"]
    assert "assocvae._motion_pairs" in graph["assocvae.cluster"]
    assert "assocvae.motions_gen" not in graph["assocvae.cluster"]
    assert "assocvae.robot.plane" in graph["assocvae.robot.arm"]
    assert "assocvae.robot.writing" not in graph["assocvae.robot.arm"]
    assert "assocvae._core" in graph["assocvae.vae"]


def test_no_module_over_800_lines():
    assert not long_modules(PACKAGE), f"modules over {MAX_LINES} lines: {long_modules(PACKAGE)}"


# ------------------------------------------------------------------ the checks can fail
def _write(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    return root / "pkg"


def test_finds_a_circle_through_a_function_level_import(tmp_path):
    pkg = _write(
        tmp_path,
        {
            "pkg/__init__.py": "from .a import f\n",
            "pkg/a.py": "from . import b\n\ndef f():\n    return b.g()\n",
            "pkg/b.py": "def g():\n    from .a import f\n    return f\n",
            "pkg/c.py": "import pkg.a\n",
        },
    )
    assert find_cycles(import_graph(pkg)) == [["pkg.a", "pkg.b"]]


def test_finds_a_circle_through_subpackages(tmp_path):
    pkg = _write(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/sub/__init__.py": "from .x import X\n",
            "pkg/sub/x.py": "from ..y import Y\nX = 1\n",
            "pkg/y.py": "from pkg.sub import x\nY = 2\n",
        },
    )
    assert find_cycles(import_graph(pkg)) == [["pkg.sub.x", "pkg.y"]]


def test_type_checking_imports_count_unless_left_out(tmp_path):
    pkg = _write(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/a.py": "from . import b\n",
            "pkg/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .a import A\n",
        },
    )
    assert find_cycles(import_graph(pkg)) == [["pkg.a", "pkg.b"]]
    assert find_cycles(import_graph(pkg, typing_edges=False)) == []


def test_finds_a_long_module(tmp_path):
    pkg = _write(tmp_path, {"pkg/__init__.py": "", "pkg/big.py": "x = 1\n" * 801, "pkg/ok.py": "x = 1\n" * 800})
    assert long_modules(pkg) == {"pkg.big": 801}


# ------------------------------------------------------------------ moved names still import from their old place
_PIPELINE_ALL = (
    "RunConfig", "RunResult", "run_main_job", "prepare_data", "dataset_samples", "generate_pairs", "fit_models",
    "evaluate_models", "complete_occluded", "make_figures", "DataStage", "MotionsStage", "FittedModel", "ModelsStage",
    "EvaluationStage", "CemStage", "MotionFromImage", "image_to_motion", "load_skill", "save_skill", "skill_meta",
)  # fmt: skip
_PIPELINE_HOME = {
    "RunConfig": "_config", "RUN_LATENT_DIM": "_config", "RunResult": "_stages", "DataStage": "_stages",
    "MotionsStage": "_stages", "FittedModel": "_stages", "ModelsStage": "_stages", "EvaluationStage": "_stages",
    "CemStage": "_stages", "prepare_data": "_data", "dataset_samples": "_data", "_build_dataset": "_data",
    "FIGURE_CLASSES": "_data", "generate_pairs": "_motions", "fit_models": "_models", "INK_MATCHED": "_models",
    "INK_TRACED": "_models", "NO_LEARNING": "_models", "evaluate_models": "_evaluation",
    "complete_occluded": "_occluded", "make_figures": "_report", "run_main_job": "_run",
}  # fmt: skip
_PLANE = ("WritingPlane", "BAXTER_PLANE", "PANDA_PLANE", "WRITING_Q0", "WRITING_ORIGIN", "WRITING_SCALE",
          "writing_targets", "letter_coordinates")  # fmt: skip
_SWEEP_CONFIG = ("SweepConfig", "load_sweep_config", "parse_sweep_config", "PARAMS", "METRICS")

#: old module -> {name: the module that holds it now}
MOVED: dict[str, dict[str, str]] = {
    "assocvae.pipeline": {n: f"assocvae.pipeline.{m}" for n, m in _PIPELINE_HOME.items()},
    "assocvae.motions_gen": {
        n: "assocvae._motion_pairs" for n in ("MotionPairs", "load_handwriting", "_plan", "_solve_chunk")
    },
    "assocvae.robot.writing": {n: "assocvae.robot.plane" for n in _PLANE},
    "assocvae.robot": {n: "assocvae.robot.plane" for n in _PLANE},
    "assocvae.vae": {
        n: "assocvae._vae_training"
        for n in ("TrainingDiverged", "CHECKPOINT_KIND", "CHECKPOINT_VERSION", "_read_checkpoint")
    },
    "assocvae.gmm": {"PCA": "assocvae._pca"},
    "assocvae.sweep": {n: "assocvae._sweep_config" for n in _SWEEP_CONFIG},
    "assocvae.experiments": {n: "assocvae.pen_paths" for n in ("motion_paths", "render_paths")},
}


@pytest.mark.parametrize("old", sorted(MOVED))
def test_moved_names_import_from_their_old_place(old):
    mod = importlib.import_module(old)
    for name, home in MOVED[old].items():
        assert getattr(mod, name) is getattr(importlib.import_module(home), name), f"{old}.{name}"


def test_the_pipelines_public_names_are_all_there():
    from assocvae import pipeline

    assert set(_PIPELINE_ALL) <= set(pipeline.__all__)  # every name it had still there
    assert all(hasattr(pipeline, n) for n in pipeline.__all__)
    assert pipeline.__file__.endswith("__init__.py")  # a package of stage modules now


def test_the_cli_still_answers():
    from assocvae.cli import main

    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0


def test_run_config_is_made_of_small_frozen_sections():
    import dataclasses

    from assocvae.pipeline import SECTIONS, ModelSettings, RunConfig

    names = [f.name for f in dataclasses.fields(RunConfig)]
    per_section = [[f.name for f in dataclasses.fields(s)] for s in SECTIONS]
    assert names == [n for sec in per_section for n in sec]  # every setting in exactly one section, in order
    assert all(s.__dataclass_params__.frozen for s in SECTIONS) and max(map(len, per_section)) <= 12
    cfg = RunConfig.quick(epochs=7)
    m = cfg.section(ModelSettings)
    assert isinstance(m, ModelSettings) and m.epochs == 7 and m.latent_dim == cfg.latent_dim
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.epochs = 3  # type: ignore[misc]
    assert dataclasses.replace(cfg, epochs=3).epochs == 3 and cfg.epochs == 7
    assert RunConfig(**dataclasses.asdict(cfg)) == cfg  # a saved config loads back
    with pytest.raises(TypeError, match="kind"):
        cfg.section(dict)  # type: ignore[type-var]
