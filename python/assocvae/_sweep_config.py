"""The sweep file of ``assocvae sweep``: its settings (:data:`PARAMS`), metrics (:data:`METRICS`),
its parsing and checks (:func:`parse_sweep_config`, :func:`load_sweep_config`) and :class:`SweepConfig`.

The file's format is described in :mod:`assocvae.sweep`, which runs it; every name here is there too.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["SweepConfig", "load_sweep_config", "parse_sweep_config", "PARAMS", "METRICS"]

#: Settings a sweep can vary: name -> (type, default). Aliases: lambda -> assoc_weight, z -> latent_dim.
PARAMS: dict[str, tuple[type, Any]] = {
    "assoc_weight": (float, 8.0),
    "latent_dim": (int, 16),
    "lr": (float, 1e-3),
    "epochs": (int, 30),
    "train_size": (int, "all"),
    "seed": (int, 0),
    "w_v": (float, 50.0),
    "w_m": (float, 1.0),
    "batch_size": (int, 64),
    "kl_weight": (float, 1.0),
    "patience": (int, 0),
    "scaling": (str, "paper"),
    "standardise": (bool, True),
    "augment": (bool, False),
    "split_seed": (int, "seed"),
}
#: Settings added after sweeps were run: at these values they leave a sweep's fingerprint as it was.
_LATE = {"scaling": "paper", "standardise": True, "augment": False, "split_seed": "seed"}
_SCALINGS = ("paper", "authors")
_KINDS = ("grid", "random", "one_at_a_time")
_ALIASES = {"lambda": "assoc_weight", "z": "latent_dim"}
#: Validation metrics (ModelScore fields) and whether lower is better.
METRICS = {
    "basis_error": "min",
    "cartesian_mm": "min",
    "shape_mm": "min",
    "image_iou": "max",
    "coherence": "max",
    "coherence_casefold": "max",
    "size_ratio": "min",
}
_DISTRIBUTIONS = ("uniform", "loguniform", "randint", "choice")
_DATA_FIELDS = ("source", "path", "root", "categories", "classes", "per_class", "max_per_class", "augment_per_class")


@dataclass
class SweepConfig:
    """A parsed, checked sweep file (see the module docstring)."""

    name: str
    data: dict
    split: tuple
    params: dict  # name -> value | list | {distribution: [args]}
    kind: str = "grid"
    samples: int = 1
    metric: str = "shape_mm"
    report_every: int = 5
    cpus_per_trial: int = 1
    asha: dict | None = None
    source: str = ""
    vary: dict = field(default_factory=dict)  # one_at_a_time: name -> the other values of that factor

    @property
    def mode(self) -> str:
        """``"min"`` or ``"max"``: the direction in which ``metric`` is better."""
        return METRICS[self.metric]

    def fingerprint(self) -> str:
        """A digest of everything that decides the trials (a sweep folder holds the sweep of one file)."""
        d = {k: getattr(self, k) for k in ("name", "data", "split", "kind", "samples", "metric")}
        d["params"] = {k: v for k, v in self.params.items() if not (k in _LATE and _same(v, _LATE[k]))}
        d.update(report_every=self.report_every, asha=self.asha)
        if self.vary:
            d["vary"] = self.vary
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def max_epochs(self) -> int:
        """The most epochs any trial can train (ASHA's ``max_t``)."""
        return int(max([*_values(self.params["epochs"], "epochs"), *self.vary.get("epochs", [])]))

    def cells(self) -> list[tuple[str, dict]]:
        """A one-factor-at-a-time design's cells: ``(label, settings)``, the base first, then each
        factor of ``[vary]`` value by value (label ``"factor=value"``); settings as in ``params``
        (a list there is crossed with every cell). Other designs: one cell, ``("", params)``."""
        if self.kind != "one_at_a_time":
            return [("", dict(self.params))]
        out = [("base", dict(self.params))]
        for k, values in self.vary.items():
            for v in values:
                out.append((f"{k}={v}", dict(self.params, **{k: v})))
        return out

    def uses(self, name: str, value: Any) -> bool:
        """Whether some trial can have ``name = value``."""
        return any(_same(v, value) for v in [*_values(self.params[name], name), *self.vary.get(name, [])])


def _same(a: Any, b: Any) -> bool:
    """Equal and of the same kind (``True`` is not ``1``)."""
    return type(a) is type(b) and a == b


def _values(spec: Any, name: str) -> list:
    """The values a parameter can take (distributions: their bounds)."""
    if isinstance(spec, list):
        return spec
    if isinstance(spec, dict):
        ((_, args),) = spec.items()
        return list(args)
    return [spec]


def _check_value(name: str, v: Any, where: str) -> Any:
    typ = PARAMS[name][0]
    if (name, v) in (("train_size", "all"), ("split_seed", "seed")):
        return v
    if name == "scaling":
        if v not in _SCALINGS:
            raise ValueError(f"{where}: scaling must be one of {', '.join(map(repr, _SCALINGS))}, got {v!r}")
        return v
    if typ is bool:
        if not isinstance(v, bool):
            raise ValueError(f"{where}: {name} must be true or false, got {v!r}")
        return v
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{where}: {name} must be a number, got {v!r}")
    if typ is int:
        if float(v) != int(v):
            raise ValueError(f"{where}: {name} must be an integer, got {v!r}")
        v = int(v)
    else:
        v = float(v)
    lows = {"latent_dim": 1, "epochs": 1, "train_size": 10, "batch_size": 1, "patience": 0, "seed": 0, "split_seed": 0}
    low = lows.get(name, 0.0)
    if v < low or (name in ("lr", "kl_weight") and v <= 0):
        raise ValueError(f"{where}: {name} = {v!r} is out of range (must be {'> 0' if v <= 0 else f'>= {low}'})")
    return v


def _check_param(name: str, spec: Any, kind: str, where: str) -> Any:
    if isinstance(spec, list):
        if not spec:
            raise ValueError(f"{where}: {name} is an empty list")
        return [_check_value(name, v, where) for v in spec]
    if isinstance(spec, dict):
        if len(spec) != 1 or next(iter(spec)) not in _DISTRIBUTIONS:
            raise ValueError(
                f"{where}: {name} = {spec!r}: a distribution is one of {{{', '.join(_DISTRIBUTIONS)} = [...]}}"
            )
        ((dist, args),) = spec.items()
        if kind != "random":
            raise ValueError(f'{where}: {name} is a distribution ({dist}); that needs [search] kind = "random"')
        if dist != "choice" and PARAMS[name][0] not in (int, float):
            raise ValueError(f"{where}: {name}: {dist} is for numeric settings; use choice = [...]")
        if not isinstance(args, list) or (dist != "choice" and len(args) != 2):
            raise ValueError(f"{where}: {name}: {dist} takes [low, high], got {args!r}")
        checked = [_check_value(name, v, where) for v in args]
        if dist != "choice" and not checked[0] < checked[1]:
            raise ValueError(f"{where}: {name}: {dist} needs low < high, got {args!r}")
        if dist == "randint" and PARAMS[name][0] is not int:
            raise ValueError(f"{where}: {name}: randint is for integer settings")
        return {dist: checked}
    return _check_value(name, spec, where)


def _table(d: Any, where: str) -> dict:
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected a table, got {d!r}")
    return d


def _unknown(d: Mapping[str, Any], allowed: tuple[str, ...] | list[str] | dict[str, Any], where: str) -> None:
    bad = sorted(set(d) - set(allowed))
    if bad:
        raise ValueError(f"{where}: unknown setting(s) {', '.join(bad)}; known: {', '.join(sorted(allowed))}")


def parse_sweep_config(doc: Mapping, source: str = "<sweep>") -> SweepConfig:
    """Check a parsed TOML document; ``ValueError`` naming the file, the table and the setting."""
    _unknown(doc, ("name", "data", "search", "params", "vary"), source)
    name = doc.get("name", Path(source).stem or "sweep")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\"):
        raise ValueError(f"{source}: name must be a plain non-empty string, got {name!r}")
    data = dict(_table(doc.get("data", {}), f"{source} [data]"))
    split = tuple(data.pop("split", (0.8, 0.1, 0.1)))
    if len(split) != 3 or not all(isinstance(f, (int, float)) and f >= 0 for f in split) or split[1] <= 0:
        raise ValueError(f"{source} [data]: split must be three fractions with validation > 0, got {list(split)}")
    if abs(sum(split) - 1.0) > 1e-6:
        raise ValueError(f"{source} [data]: split must sum to 1, got {list(split)} (sum {sum(split)})")
    _unknown(data, ("pairs", *_DATA_FIELDS), f"{source} [data]")
    if "pairs" in data and len(data) > 1:
        raise ValueError(f"{source} [data]: give either pairs (a motion-pairs file) or the data settings, not both")
    if "pairs" not in data and not data:
        raise ValueError(f"{source} [data]: needs pairs = FILE or data settings (e.g. source = 'synthetic')")
    search = dict(_table(doc.get("search", {}), f"{source} [search]"))
    _unknown(
        search,
        ("kind", "samples", "metric", "report_every", "cpus_per_trial", "early_stopping", "asha"),
        f"{source} [search]",
    )
    kind = search.get("kind", "grid")
    if kind not in _KINDS:
        raise ValueError(f"{source} [search]: kind must be one of {', '.join(_KINDS)}, got {kind!r}")
    metric = search.get("metric", "shape_mm")
    if metric not in METRICS:
        raise ValueError(f"{source} [search]: metric {metric!r} unknown; one of {', '.join(METRICS)}")
    ints = {}
    for key, default in (("samples", 1), ("report_every", 5), ("cpus_per_trial", 1)):
        v = search.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{source} [search]: {key} must be an integer >= 1, got {v!r}")
        ints[key] = v
    stopping = search.get("early_stopping", "none")
    if stopping not in ("asha", "none"):
        raise ValueError(f"{source} [search]: early_stopping must be asha or none, got {stopping!r}")
    asha = None
    if stopping == "asha":
        asha = dict(_table(search.get("asha", {}), f"{source} [search.asha]"))
        _unknown(asha, ("grace_period", "reduction_factor"), f"{source} [search.asha]")
        asha.setdefault("grace_period", ints["report_every"])
        asha.setdefault("reduction_factor", 2)
        for k, low in (("grace_period", 1), ("reduction_factor", 2)):
            if isinstance(asha[k], bool) or not isinstance(asha[k], (int, float)) or asha[k] < low:
                raise ValueError(f"{source} [search.asha]: {k} must be a number >= {low}, got {asha[k]!r}")
    elif "asha" in search:
        raise ValueError(f'{source} [search.asha]: given, but early_stopping is not "asha"')
    raw = dict(_table(doc.get("params", {}), f"{source} [params]"))
    params: dict[str, Any] = {}
    for key, spec in raw.items():
        canon = _setting_name(key, params, f"{source} [params]")
        params[canon] = _check_param(canon, spec, kind, f"{source} [params]")
    for k, (_, default) in PARAMS.items():
        params.setdefault(k, default)
    vary = _parse_vary(doc, params, kind, source)
    if "pairs" in data and any(
        _same(v, True) for v in [*_values(params["augment"], "augment"), *vary.get("augment", [])]
    ):
        raise ValueError(
            f"{source}: augment = true needs the letters' strokes: give [data] settings "
            "(source = ...), not a pairs file"
        )
    return SweepConfig(
        name=name,
        data=data,
        split=tuple(float(f) for f in split),
        params=params,
        kind=kind,
        samples=ints["samples"],
        metric=metric,
        report_every=ints["report_every"],
        cpus_per_trial=ints["cpus_per_trial"],
        asha=asha,
        source=source,
        vary=vary,
    )


def _setting_name(key: str, seen: Mapping[str, Any], where: str) -> str:
    """The setting ``key`` names (aliases resolved); unknown names and a second mention are refused."""
    canon = _ALIASES.get(key, key)
    if canon not in PARAMS:
        known = sorted(list(PARAMS) + list(_ALIASES))
        raise ValueError(f"{where}: unknown setting {key!r}; known: {', '.join(known)}")
    if canon in seen:
        raise ValueError(f"{where}: {key} given twice (also as {canon})")
    return canon


def _parse_vary(doc: Mapping, params: dict, kind: str, source: str) -> dict:
    """``[vary]`` of a one-factor-at-a-time design: name -> the factor's other values (checked)."""
    where = f"{source} [vary]"
    if kind != "one_at_a_time":
        if "vary" in doc:
            raise ValueError(f'{where}: given, but [search] kind is not "one_at_a_time"')
        return {}
    raw = dict(_table(doc.get("vary", {}), where))
    if not raw:
        raise ValueError(f'{where}: kind = "one_at_a_time" needs the factors to vary, e.g. [vary] lambda = [0.0, 50.0]')
    vary: dict[str, list] = {}
    for key, spec in raw.items():
        canon = _setting_name(key, vary, where)
        if not isinstance(spec, list) or not spec:
            raise ValueError(f"{where}: {key} must be a non-empty list of values, got {spec!r}")
        if isinstance(params[canon], list):
            raise ValueError(f"{where}: {key} is a list in [params] too; give its base value there")
        values = [_check_value(canon, v, where) for v in spec]
        for i, v in enumerate(values):
            if _same(v, params[canon]):
                raise ValueError(f"{where}: {key} = {v!r} is the base value (the base cell has it)")
            if any(_same(v, w) for w in values[:i]):
                raise ValueError(f"{where}: {key} = {v!r} given twice")
        vary[canon] = values
    return vary


def load_sweep_config(path: str | os.PathLike) -> SweepConfig:
    """Read and check a sweep file (TOML); ``ValueError`` naming what is wrong and where."""
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        import tomli as tomllib  # type: ignore[no-redef,import-not-found,unused-ignore]
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"sweep file not found: {path}")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    return parse_sweep_config(doc, str(path))
