"""A batch's ``plans`` sources: a folder (or glob) of other solvers' plan files, each one run (docs/batch.md).

``{plans = "lacam/", map = "random-32-32-10.map", scen = "random-32-32-10-random-1.scen"}`` makes one run
per plan file, read and checked as ``mrd replay`` reads them (``mrd.plan_files.build_replay``) and replayed
by ``mrd.replay.PathReplayer``, so its row and recording are those of any run and ``mrd analyze`` compares
the solver's plans with mrd's planners on the same scenario. What is wrong with the source itself (no
file matches, no map) is a spec error; what is wrong with one plan file is that run's ``error`` row.
"""

from __future__ import annotations

import glob
import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mrd.errors import MrdError, quote
from mrd.grid import Cell

if TYPE_CHECKING:
    from mrd.batch.spec import SpecError
    from mrd.scenario import Scenario

PLAN_KEYS = ("plans", "map", "scen", "format")
PLANNER_PREFIX = "replay"
"""A replayed plan's planner: ``replay-<solver>`` (LaCAM's ``solver=``), else ``replay-<format>``."""
PLAN_FILE_FORMATS = ("auto", "lacam", "tracker", "csv")


@dataclass(frozen=True)
class PlanSource:
    """Plan files (a folder: every file in it; a glob; one file) with the map and the optional scen."""

    pattern: str
    paths: tuple[Path, ...]
    map: Path
    scen: Path | None
    format: str
    key: str


@dataclass(frozen=True)
class ReplayedPlan:
    """One plan file made ready for a worker: the run's scenario and paths, or why it cannot run."""

    path: Path
    planner: str
    scenario: Scenario | None
    paths: tuple[tuple[Cell, ...], ...] = ()
    extra: tuple[tuple[str, str], ...] = ()
    error: str = ""


def _bad(src: str, key: str, message: str) -> SpecError:
    from mrd.batch.spec import SpecError

    return SpecError(src, key, message)


def _plan_files(raw: str, pattern: Path, src: str, key: str) -> tuple[Path, ...]:
    if any(ch in raw for ch in "*?["):
        found = sorted(Path(p) for p in glob.glob(str(pattern), recursive=True))
    elif pattern.is_dir():
        found = sorted(pattern.iterdir())
    elif pattern.is_file():
        found = [pattern]
    else:
        raise _bad(src, f"{key}.plans", f"no such plan file or folder {pattern}")
    files = tuple(p for p in found if p.is_file() and not p.name.startswith("."))
    if not files:
        raise _bad(src, f"{key}.plans", f"no plan file matches {quote(raw)} (looked for {pattern})")
    return files


def read_plan_source(entry: dict[str, Any], key: str, src: str, base: Path) -> PlanSource:
    """A ``{plans = ..., map = ..., scen = ..., format = ...}`` entry, checked (SpecError)."""
    from mrd.batch.spec import _expand_path

    unknown = [k for k in entry if k not in PLAN_KEYS]
    if unknown:
        known = ", ".join(PLAN_KEYS)
        raise _bad(src, f"{key}.{unknown[0]}", f"does not go with plans = ... (known: {known})")
    if "map" not in entry:
        raise _bad(src, key, "a plans entry needs map = ... (the map its plans are for)")
    values: dict[str, str] = {}
    for k in ("plans", "map", "scen"):
        if k in entry:
            v = entry[k]
            if not isinstance(v, str) or not v:
                raise _bad(src, f"{key}.{k}", f"must be a path string, got {quote(v)}")
            values[k] = v
    fmt = entry.get("format", "auto")
    if fmt not in PLAN_FILE_FORMATS:
        raise _bad(src, f"{key}.format", f"must be one of {', '.join(PLAN_FILE_FORMATS)}, got {quote(fmt)}")
    files: dict[str, Path] = {}
    for k in ("map", "scen"):
        if k in values:
            files[k] = _expand_path(values[k], src, f"{key}.{k}", base)
            if not files[k].is_file():
                raise _bad(src, f"{key}.{k}", f"no such file {files[k]}")
    pattern = _expand_path(values["plans"], src, f"{key}.plans", base)
    plans = _plan_files(values["plans"], pattern, src, key)
    return PlanSource(values["plans"], plans, files["map"], files.get("scen"), str(fmt), key)


def planner_name(fmt: str, info: dict[str, str]) -> str:
    """``replay-<solver>`` when the file names its solver (characters other than letters, digits, ``.``,
    ``_`` and ``-`` dropped), else ``replay-<format>``."""
    solver = re.sub(r"[^A-Za-z0-9._-]+", "", info.get("solver", ""))
    return f"{PLANNER_PREFIX}-{solver or fmt}"


def replay_plan(path: Path, source: PlanSource, shared: dict[str, Any]) -> ReplayedPlan:
    """Read and check one plan file of ``source``; an unreadable or unfitting plan gives its ``error``.

    The spec's shared ``cost``, ``corner_cutting`` and ``sensing_radius`` apply; ``max_steps`` (the
    plan's makespan), the seed (the plan's) and the connectivity (the plan's) are the plan's own."""
    from mrd.plan_files import build_replay, replay_extra

    try:
        sc, paths, plan = build_replay(path, source.map, source.scen, source.format, None)
        own = {k: v for k, v in shared.items() if k in ("cost", "corner_cutting", "sensing_radius")}
        sc = sc.with_settings(**own)
    except MrdError as exc:
        return ReplayedPlan(path, f"{PLANNER_PREFIX}-{source.format}", None, error=str(exc))
    extra = tuple(sorted(replay_extra(plan, path).items()))
    return ReplayedPlan(path, planner_name(plan.format, plan.info), sc, tuple(paths), extra)


def plan_digest(paths: tuple[tuple[Cell, ...], ...]) -> str:
    """The hash of a plan's paths (part of its run id: two plans for one scenario are two runs)."""
    text = json.dumps([[list(c) for c in p] for p in paths], separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def failed_plan_id(path: Path, version: str) -> str:
    """The run id of a plan file that cannot run: its path and contents (a fixed file gets a new id)."""
    try:
        content = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        content = f"unreadable: {exc.strerror}"
    text = json.dumps({"mrd": version, "plan_file": str(path.resolve()), "content": content}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]
