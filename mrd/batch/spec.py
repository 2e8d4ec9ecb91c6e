"""Batch specs: which scenarios x planners x seeds to run, read from TOML (format: docs/batch.md).

Everything that can be wrong with a spec is reported by ``load_spec`` before a single run starts,
because a sweep of thousands of runs that dies on a typo in its last entry wastes an afternoon. Every
message names the spec file and the key (``sweep.toml: scenarios[2].agents: ...``).

``load_spec`` checks structure, types, that files and built-in suites exist and that planners are known
(after importing plugins). Scenario *contents* are parsed by ``mrd.batch.plan.plan_runs``, which is
also called before anything runs.
"""

from __future__ import annotations

import glob
import importlib
import importlib.util
import math
import os
import sys
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from mrd.batch.plan_sources import PlanSource, read_plan_source
from mrd.builtin import datasets_root
from mrd.errors import MrdError, quote
from mrd.inputs import read_input_text
from mrd.scenario_files import read_toml
from mrd.settings import (
    BATCH_DETAILS,
    CONNECTIVITIES,
    SETTING_FIELDS,
    BatchDetail,
    setting_problem,
    unknown_planner,
)

Detail = BatchDetail
DETAILS = BATCH_DETAILS
DEFAULT_DETAIL: Detail = "summary"
DEFAULT_TIME_LIMIT = 600.0
"""Seconds per run: long enough for 40 robots on a 256x256 map, short enough to notice a hang."""
PLUGINS_ENV = "MRD_PLANNER_PLUGINS"
"""Comma-separated plugin modules (or .py files) imported before planners are checked, as ``plugins``."""
BATCHES_DIR = "batches"
"""Built-in batch specs live in ``datasets/batches/<name>.toml``."""

_TOP_KEYS: dict[str, str] = {
    "name": "a string",
    "description": "a string",
    "scenarios": "a list",
    "planners": "a list of strings",
    "seeds": "a list of integers",
    **{k: SETTING_FIELDS[k].metadata["kind"] for k in ("cost", "corner_cutting")},
    "connectivity": "4, 8 or a list of them (a sweep)",
    **{k: SETTING_FIELDS[k].metadata["kind"] for k in ("sensing_radius", "max_steps")},
    "time_limit": "a finite number of seconds > 0",
    "detail": " or ".join(repr(d) for d in DETAILS),
    "plugins": "a list of strings",
}
_SOURCE_KEYS = ("builtin", "file", "map", "scen", "agents", "plans")


class SpecError(MrdError):
    """A batch spec is malformed; the message names the file and the key."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source
        self.key = key
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


@dataclass(frozen=True)
class BuiltinSource:
    """Built-in scenarios: a name (``paper/demo``), a suite (``paper``) or a glob (``paper/cst3-*``)."""

    pattern: str
    names: tuple[str, ...]
    key: str


@dataclass(frozen=True)
class FileSource:
    """Scenario TOML files: a path or a glob, relative to the spec file."""

    pattern: str
    paths: tuple[Path, ...]
    key: str


@dataclass(frozen=True)
class MovingAISource:
    """A MovingAI map + scen pair, one scenario per entry of ``agents`` (the first N rows)."""

    map: Path
    scen: Path
    agents: tuple[int, ...]
    key: str


Source = BuiltinSource | FileSource | MovingAISource | PlanSource


@dataclass(frozen=True)
class BatchSpec:
    name: str
    path: Path
    sources: tuple[Source, ...]
    planners: tuple[str, ...]
    seeds: tuple[int, ...] | None
    """None: every scenario runs once with its own seed."""
    cost: str | None = None
    corner_cutting: bool | None = None
    sensing_radius: int | None = None
    max_steps: int | None = None
    """Shared settings; None keeps each scenario's own value."""
    connectivity: tuple[int, ...] | None = None
    """Every scenario runs once per value (a sweep, like ``seeds``); None: each scenario's own."""
    time_limit: float = DEFAULT_TIME_LIMIT
    detail: Detail = DEFAULT_DETAIL
    plugins: tuple[str, ...] = ()
    """Resolved plugin references (module names, or absolute .py paths) that workers import too."""
    description: str = ""

    @property
    def shared_settings(self) -> dict[str, Any]:
        """The run settings the spec gives every scenario (``RunSettings`` keywords; not the sweep)."""
        given = {"cost": self.cost, "corner_cutting": self.corner_cutting,
                 "sensing_radius": self.sensing_radius, "max_steps": self.max_steps}  # fmt: skip
        return {k: v for k, v in given.items() if v is not None}


# ---- locating a spec ------------------------------------------------------------------------------------
def builtin_batches() -> list[str]:
    folder = datasets_root() / BATCHES_DIR
    return sorted(p.stem for p in folder.glob("*.toml")) if folder.is_dir() else []


def resolve_spec_path(name_or_path: str | os.PathLike[str]) -> Path:
    """A spec file, or the name of a built-in batch (``paper`` -> ``datasets/batches/paper.toml``)."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    builtin = datasets_root() / BATCHES_DIR / f"{name_or_path}.toml"
    if "/" not in str(name_or_path) and builtin.is_file():
        return builtin
    if p.is_dir():
        raise MrdError(f"{p}: is a directory, not a file")
    if p.exists():
        return p  # a FIFO or device: read_input refuses it with the reason
    known = ", ".join(builtin_batches()) or "none"
    raise MrdError(
        f"no batch spec file or built-in batch named {quote(str(name_or_path))} (built-in: {known})"
    )


# ---- plugins --------------------------------------------------------------------------------------------
def import_plugin(ref: str) -> ModuleType:
    """Import a planner plugin: a module name (``tests.batch_plugins``) or a path to a ``.py`` file.

    A plugin registers planners by adding factories to ``mrd.simulate.PLANNERS`` when imported; workers
    import the same references before running, so plugins work in every worker process.
    """
    if ref.endswith(".py"):
        path = Path(ref)
        mod_name = "mrd_plugin_" + "".join(ch if ch.isalnum() else "_" for ch in str(path.resolve()))
        if mod_name in sys.modules:
            return sys.modules[mod_name]
        spec = importlib.util.spec_from_file_location(mod_name, path)
        if spec is None or spec.loader is None:
            raise ImportError(f"cannot load {ref}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[mod_name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[mod_name]
            raise
        return module
    return importlib.import_module(ref)


def env_plugins() -> list[str]:
    return [p.strip() for p in os.environ.get(PLUGINS_ENV, "").split(",") if p.strip()]


def load_plugins(refs: list[str] | tuple[str, ...]) -> None:
    """Import plugins (idempotent: an imported module is not run again), after the ``mrd.planners`` entry
    points (``mrd.plugins``)."""
    from mrd.plugins import register_entry_points

    register_entry_points()
    for ref in refs:
        import_plugin(ref)


# ---- reading --------------------------------------------------------------------------------------------
def load_spec(name_or_path: str | os.PathLike[str]) -> BatchSpec:
    """Read and validate a batch spec (a file or a built-in batch name); raises SpecError."""
    path = resolve_spec_path(name_or_path)
    src = str(path)
    try:
        data = read_toml(read_input_text(path))
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(src, "", f"not valid TOML: {exc}") from None
    return parse_spec(data, path)


_MISSING: Any = object()


@dataclass(frozen=True)
class _Input:
    """Where a spec's values are checked: the file (for messages) and its folder (relative paths)."""

    src: str
    base: Path

    def bad(self, key: str, value: Any) -> SpecError:
        return SpecError(self.src, key, f"must be {_TOP_KEYS[key]}, got {quote(value)}")


def _text(key: str) -> Callable[[Any, _Input], Any]:
    def read(value: Any, at: _Input) -> Any:
        if value is not _MISSING and not isinstance(value, str):
            raise at.bad(key, value)
        return None if value is _MISSING else value

    return read


def _plugins(raw: Any, at: _Input) -> tuple[str, ...]:
    """Import the spec's plugins (they may define planners) and ``$MRD_PLANNER_PLUGINS``'s; the resolved
    references (``.py`` paths relative to the spec made absolute), for the workers to import too."""
    raw = [] if raw is _MISSING else raw
    if not isinstance(raw, list) or not all(isinstance(p, str) and p for p in raw):
        raise at.bad("plugins", raw)
    plugins: list[str] = []
    for k, ref in enumerate([*raw, *env_plugins()]):
        key = f"plugins[{k}]" if k < len(raw) else f"${PLUGINS_ENV}"
        resolved = str((at.base / ref).resolve()) if ref.endswith(".py") and k < len(raw) else ref
        if resolved.endswith(".py") and not Path(resolved).is_file():
            raise SpecError(at.src, key, f"no such plugin file {resolved}")
        try:
            import_plugin(resolved)
        except Exception as exc:
            why = f"cannot import plugin {quote(ref)}: {type(exc).__name__}: {exc}"
            raise SpecError(at.src, key, why) from None
        plugins.append(resolved)
    return tuple(plugins)


def _planners(planners: Any, at: _Input) -> tuple[str, ...]:
    from mrd.plugins import register_entry_points
    from mrd.simulate import PLANNERS

    register_entry_points()
    if planners is _MISSING:
        return ()  # parse_spec: only a spec of plans sources alone may go without
    if not isinstance(planners, list) or not planners or not all(isinstance(p, str) for p in planners):
        raise at.bad("planners", planners)
    for k, p in enumerate(planners):
        if p not in PLANNERS:
            raise SpecError(at.src, f"planners[{k}]", unknown_planner(p, PLANNERS))
        if p in planners[:k]:
            raise SpecError(at.src, f"planners[{k}]", f"planner {quote(p)} is listed twice")
    return tuple(planners)


def _distinct_ints(key: str, ok: Callable[[Any], bool], show: Callable[[Any], str] = quote) -> Any:
    """A list of distinct integers each ``ok`` (a single one for ``connectivity``), or None if absent."""

    def read(raw: Any, at: _Input) -> tuple[int, ...] | None:
        if raw is _MISSING:
            return None
        values = [raw] if key == "connectivity" and not isinstance(raw, list) else raw
        if not isinstance(values, list) or not values or not all(_is_int(v) and ok(v) for v in values):
            raise at.bad(key, raw)
        if len(set(values)) != len(values):
            raise SpecError(at.src, key, f"has duplicates: {show(raw)}")
        return tuple(int(v) for v in values)

    return read


def _setting(key: str) -> Callable[[Any, _Input], Any]:
    """A shared run setting, by the rule of ``mrd.settings.RunSettings`` (None if absent)."""

    def read(value: Any, at: _Input) -> Any:
        if value is _MISSING:
            return None
        want = SETTING_FIELDS[key].metadata["type"]
        if not isinstance(value, want) or (want is int and isinstance(value, bool)):
            raise at.bad(key, value)
        if setting_problem(key, value) is not None:
            raise at.bad(key, value)
        return value

    return read


def _time_limit(value: Any, at: _Input) -> float:
    value = DEFAULT_TIME_LIMIT if value is _MISSING else value
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < math.inf:
        raise at.bad("time_limit", value)
    return float(value)


def _detail(value: Any, at: _Input) -> str:
    value = DEFAULT_DETAIL if value is _MISSING else value
    if value not in DETAILS:
        raise at.bad("detail", value)
    return str(value)


def _scenarios(raw: Any, at: _Input) -> tuple[Source, ...]:
    if raw is _MISSING:
        raise SpecError(at.src, "scenarios", "missing (a list of scenario sources)")
    if not isinstance(raw, list) or not raw:
        raise SpecError(at.src, "scenarios", f"must be a non-empty list, got {quote(raw)}")
    return tuple(_source(entry, f"scenarios[{k}]", at.src, at.base) for k, entry in enumerate(raw))


_READERS: dict[str, tuple[str, Callable[[Any, _Input], Any]]] = {
    "name": ("name", _text("name")),
    "description": ("description", _text("description")),
    "plugins": ("plugins", _plugins),
    "planners": ("planners", _planners),
    "seeds": ("seeds", _distinct_ints("seeds", lambda v: True)),
    **{k: (k, _setting(k)) for k in ("cost", "corner_cutting")},
    "connectivity": ("connectivity", _distinct_ints("connectivity", lambda v: v in CONNECTIVITIES, repr)),
    **{k: (k, _setting(k)) for k in ("sensing_radius", "max_steps")},
    "time_limit": ("time_limit", _time_limit),
    "detail": ("detail", _detail),
    "scenarios": ("sources", _scenarios),
}
"""Each key of a spec: the ``BatchSpec`` field it fills and how its value is read and checked, in the
order they are checked (plugins before planners: they may define planners)."""


def parse_spec(data: dict[str, Any], path: Path) -> BatchSpec:
    """A BatchSpec from a parsed spec file: every key is checked (in ``_READERS``' order) before any
    run is planned; the first problem is a SpecError naming the file and the key."""
    at = _Input(str(path), path.resolve().parent)
    for key in data:
        if key not in _TOP_KEYS:
            raise SpecError(at.src, key, f"unknown key (known: {', '.join(sorted(_TOP_KEYS))})")
    values = {name: read(data.get(key, _MISSING), at) for key, (name, read) in _READERS.items()}
    if not values["planners"] and not all(isinstance(s, PlanSource) for s in values["sources"]):
        raise SpecError(at.src, "planners", "missing (a list of planner names)")
    values["name"] = values["name"] or path.stem
    values["description"] = values["description"] or ""
    return BatchSpec(path=path, **values)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _expand_path(raw: str, src: str, key: str, base: Path) -> Path:
    """``~`` and ``$VARS`` expanded; relative paths are relative to the spec file's folder."""
    text = os.path.expandvars(os.path.expanduser(raw))
    if "$" in text:
        raise SpecError(src, key, f"{quote(raw)} uses an environment variable that is not set")
    p = Path(text)
    return p if p.is_absolute() else base / p


def _source(entry: Any, key: str, src: str, base: Path) -> Source:
    from mrd.scenario_files import list_scenarios

    if isinstance(entry, str):
        entry = {"file": entry} if entry.endswith(".toml") else {"builtin": entry}
    if not isinstance(entry, dict):
        raise SpecError(src, key, f"must be a string or a table, got {quote(entry)}")
    if "plans" in entry:
        return read_plan_source(entry, key, src, base)
    unknown = [k for k in entry if k not in _SOURCE_KEYS]
    if unknown:
        raise SpecError(src, f"{key}.{unknown[0]}", f"unknown key (known: {', '.join(_SOURCE_KEYS)})")
    kinds = [k for k in ("builtin", "file", "map") if k in entry]
    if len(kinds) != 1:
        why = "needs exactly one of builtin = ..., file = ..., map/scen/agents or plans/map"
        raise SpecError(src, key, why)
    kind = kinds[0]
    if kind != "map":
        extra = [k for k in entry if k != kind]
        if extra:
            raise SpecError(src, f"{key}.{extra[0]}", f"does not go with {kind} = ...")
        value = entry[kind]
        if not isinstance(value, str) or not value:
            raise SpecError(src, f"{key}.{kind}", f"must be a non-empty string, got {quote(value)}")
    if kind == "builtin":
        names = list_scenarios(value)
        if not names:
            raise SpecError(
                src, key, f"no built-in scenario or suite matches {quote(value)} (see `mrd scenarios`)"
            )
        return BuiltinSource(value, tuple(names), key)
    if kind == "file":
        pattern = _expand_path(value, src, f"{key}.file", base)
        if any(ch in value for ch in "*?["):
            paths = sorted(Path(p) for p in glob.glob(str(pattern), recursive=True) if Path(p).is_file())
            if not paths:
                raise SpecError(src, key, f"no scenario file matches {quote(value)} (looked for {pattern})")
        else:
            if not pattern.is_file():
                raise SpecError(src, key, f"no such scenario file {pattern}")
            paths = [pattern]
        return FileSource(value, tuple(paths), key)
    for k in ("map", "scen", "agents"):
        if k not in entry:
            raise SpecError(src, key, f"a MovingAI entry needs map, scen and agents (missing {k})")
    files: dict[str, Path] = {}
    for k in ("map", "scen"):
        v = entry[k]
        if not isinstance(v, str) or not v:
            raise SpecError(src, f"{key}.{k}", f"must be a path string, got {quote(v)}")
        files[k] = _expand_path(v, src, f"{key}.{k}", base)
        if not files[k].is_file():
            raise SpecError(src, f"{key}.{k}", f"no such file {files[k]}")
    agents = entry["agents"]
    if _is_int(agents):
        agents = [agents]
    if not isinstance(agents, list) or not agents or not all(_is_int(a) and a >= 1 for a in agents):
        why = f"must be a positive integer or a list of them, got {quote(agents)}"
        raise SpecError(src, f"{key}.agents", why)
    if len(set(agents)) != len(agents):
        raise SpecError(src, f"{key}.agents", f"has duplicates: {quote(agents)}")
    from mrd.movingai import read_scen

    try:
        rows = read_scen(files["scen"])
    except MrdError as exc:
        raise SpecError(src, f"{key}.scen", str(exc)) from None
    if max(agents) > len(rows):
        raise SpecError(
            src, f"{key}.agents", f"asks for {max(agents)} agents but {files['scen']} has {len(rows)} rows"
        )
    return MovingAISource(files["map"], files["scen"], tuple(agents), key)
