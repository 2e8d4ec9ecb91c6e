"""Reading scenarios: TOML scenario files, the built-in ones in ``datasets/`` and MovingAI ``.map`` +
``.scen`` pairs (the first N rows become N robots in that priority order); docs/scenario-format.md.

This is the file side of scenarios; ``mrd.scenario`` holds the ``Scenario`` itself and stays free of
I/O, so the planning core can import it.
"""

from __future__ import annotations

import difflib
import fnmatch
import os
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from mrd.builtin import datasets_root
from mrd.errors import MapFormatError, MrdError, ScenarioError, quote, shown
from mrd.grid import Cell
from mrd.inputs import read_input_text
from mrd.scenario import TRUTH_FREE, TRUTH_HIDDEN, TRUTH_KNOWN, RobotSpec, Scenario
from mrd.settings import DEFAULT_SENSING_RADIUS, SETTING_FIELDS, SETTING_NAMES

_TOP_KEYS: dict[str, type] = {
    "name": str, "description": str, **{k: f.metadata["type"] for k, f in SETTING_FIELDS.items()},
    "map": dict, "robots": list,
}  # fmt: skip
"""A scenario file's keys and the TOML type of each; the run settings' from ``mrd.settings``."""
_MAP_KEYS = {"rows", "file", "hidden"}
_ROBOT_KEYS = {"id", "start", "goal"}


def _type_name(t: type) -> str:
    return {str: "a string", bool: "true or false", int: "an integer", dict: "a table", list: "a list"}[t]


def _cell(value: Any, what: str, src: str) -> Cell:
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        raise ScenarioError(f"{src}: {what} must be [x, y] with two integers, got {quote(value)}")
    return (int(value[0]), int(value[1]))


ALLOW_OUTSIDE_ENV = "MRD_ALLOW_OUTSIDE_PATHS"
"""Set to 1 (or pass ``--allow-outside-paths``) to let a scenario's ``[map] file`` name a file outside the
scenario's folder (docs/scenario-format.md, "Map files")."""


def outside_paths_allowed(option: bool | None = None) -> bool:
    """``option`` if given, else whether ``MRD_ALLOW_OUTSIDE_PATHS`` is set to 1/true/yes."""
    if option is not None:
        return option
    return os.environ.get(ALLOW_OUTSIDE_ENV, "").strip().lower() in ("1", "true", "yes")


def map_file_path(fname: str, source: str, base_dir: Path | None, allow_outside: bool | None = None) -> Path:
    """Where a scenario's ``[map] file`` is: relative to the scenario's folder (``base_dir``; the working
    folder when None), and inside it (after following symlinks) unless outside paths are allowed. A
    scenario is data: one written by someone else must not read ``/proc/self/environ`` or ``../../x``."""
    base = Path.cwd() if base_dir is None else base_dir
    path = base / fname
    if outside_paths_allowed(allow_outside):
        return path
    try:
        inside = path.resolve().is_relative_to(base.resolve())
    except (OSError, RuntimeError):  # a symlink loop (RuntimeError before Python 3.13)
        inside = False
    if not inside:
        raise ScenarioError(
            f"{shown(source)}: map.file {quote(fname)} is outside the scenario's folder {shown(base)}: a "
            f"scenario may only name map files in its own folder (or below it); to allow it, pass "
            f"--allow-outside-paths or set {ALLOW_OUTSIDE_ENV}=1"
        )
    return path


def parse_scenario(
    data: dict[str, Any], source: str, base_dir: Path | None = None, *, allow_outside: bool | None = None
) -> Scenario:
    """A Scenario from parsed TOML; ``base_dir`` resolves ``map.file`` (see :func:`map_file_path`)."""
    for key, value in data.items():
        if key not in _TOP_KEYS:
            raise ScenarioError(f"{source}: unknown key {quote(key)} (known: {', '.join(sorted(_TOP_KEYS))})")
        want = _TOP_KEYS[key]
        if not isinstance(value, want) or (want is int and isinstance(value, bool)):
            raise ScenarioError(f"{source}: {key} must be {_type_name(want)}, got {quote(value)}")
    for key in ("map", "robots"):
        if key not in data:
            raise ScenarioError(f"{source}: missing [{key}]" if key == "map" else f"{source}: no [[robots]]")
    truth = _parse_map_table(data["map"], source, base_dir, allow_outside)
    robots = []
    for k, entry in enumerate(data["robots"], start=1):
        if not isinstance(entry, dict):
            raise ScenarioError(f"{source}: robots entry {k} must be a table")
        unknown = set(entry) - _ROBOT_KEYS
        if unknown:
            raise ScenarioError(f"{source}: robot {k}: unknown key {quote(sorted(unknown)[0])}")
        rid = entry.get("id", f"R{k}")
        if not isinstance(rid, str) or not rid or "/" in rid:
            raise ScenarioError(f"{source}: robot {k}: id must be a non-empty string without '/'")
        if "start" not in entry or "goal" not in entry:
            raise ScenarioError(f"{source}: robot {rid}: needs both start and goal")
        robots.append(
            RobotSpec(rid, _cell(entry["start"], f"robot {rid} start", source),
                      _cell(entry["goal"], f"robot {rid} goal", source))
        )  # fmt: skip
    name = data.get("name") or Path(source).stem
    return Scenario(
        name=name,
        truth=truth,
        robots=tuple(robots),
        description=data.get("description", ""),
        source=source,
        **{k: data[k] for k in SETTING_NAMES if k in data},
    )


def _parse_map_table(
    table: dict[str, Any], source: str, base_dir: Path | None, allow_outside: bool | None
) -> npt.NDArray[np.uint8]:
    from mrd.ascii_map import parse_ascii
    from mrd.movingai import read_map

    unknown = set(table) - _MAP_KEYS
    if unknown:
        raise ScenarioError(f"{source}: [map] has unknown key {quote(sorted(unknown)[0])}")
    if ("rows" in table) == ("file" in table):
        raise ScenarioError(f'{source}: [map] needs exactly one of rows = [...] or file = "..."')
    if "rows" in table:
        rows = table["rows"]
        if not isinstance(rows, list) or not rows or not all(isinstance(r, str) for r in rows):
            raise ScenarioError(f"{source}: map.rows must be a non-empty list of strings")
        grid, hidden = parse_ascii(rows, source)
    else:
        fname = table["file"]
        if not isinstance(fname, str):
            raise ScenarioError(f"{source}: map.file must be a string")
        grid = read_map(map_file_path(fname, source, base_dir, allow_outside))
        hidden = np.zeros((grid.height, grid.width), dtype=bool)
    truth = np.where(grid.obstacles(), TRUTH_KNOWN, TRUTH_FREE).astype(np.uint8)
    truth[hidden] = TRUTH_HIDDEN
    extra = table.get("hidden", [])
    if not isinstance(extra, list):
        raise ScenarioError(f"{source}: map.hidden must be a list of [x, y] cells, got {quote(extra)}")
    for k, value in enumerate(extra, start=1):
        x, y = _cell(value, f"map.hidden entry {k}", source)
        if not (0 <= x < grid.width and 0 <= y < grid.height):
            raise ScenarioError(f"{source}: map.hidden entry {k} ({x},{y}) is outside the map")
        truth[y, x] = TRUTH_HIDDEN
    return truth


def read_toml(text: str) -> dict[str, Any]:
    """``tomllib.loads``, with arrays nested too deeply for its recursive parser as a TOMLDecodeError."""
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise tomllib.TOMLDecodeError("values are nested too deeply") from None


def read_scenario(path: str | Path, *, allow_outside: bool | None = None) -> Scenario:
    p = Path(path)
    if not p.exists():
        raise MrdError(f"{p}: no such scenario file")
    try:
        data = read_toml(read_input_text(p))
    except tomllib.TOMLDecodeError as exc:
        raise MapFormatError(f"not valid TOML: {exc}", str(p)) from None
    return parse_scenario(data, str(p), p.parent, allow_outside=allow_outside)


# ---- built-in scenarios ----------------------------------------------------------------------------
NOT_SCENARIOS = frozenset({"batches"})
"""Folders of ``datasets/`` that hold other files (batch specs), not scenarios."""


def list_scenarios(pattern: str = "*") -> list[str]:
    """Names of built-in scenarios (``paper/worked-example``...), sorted; a glob or suite name filters."""
    root = datasets_root()
    names = sorted(
        str(p.relative_to(root).with_suffix(""))
        for p in root.rglob("*.toml")
        if p.relative_to(root).parts[0] not in NOT_SCENARIOS
    )
    if pattern in {n.split("/")[0] for n in names}:
        pattern = f"{pattern}/*"
    return [n for n in names if fnmatch.fnmatchcase(n, pattern)]


def load_scenario(name_or_path: str | Path, *, allow_outside: bool | None = None) -> Scenario:
    """A scenario file path, or the name of a built-in one (``allow_outside``: see map_file_path)."""
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.exists():
        return read_scenario(p, allow_outside=allow_outside)
    root = datasets_root().resolve()
    try:
        builtin = (root / f"{name_or_path}.toml").resolve()
    except (OSError, RuntimeError):  # a symlink loop (RuntimeError before Python 3.13): not a built-in
        builtin = root / "-"
    inside = builtin.is_relative_to(root) and builtin.relative_to(root).parts[0] not in NOT_SCENARIOS
    if inside and builtin.is_file():  # a built-in name never reaches outside datasets/ (../../x)
        sc = read_scenario(builtin)
        return _renamed(sc, str(name_or_path))
    if p.suffix.lower() == ".map" and p.exists():
        raise MrdError(
            f"{p} is a MovingAI map, not a scenario: run it with --map {p} --scen FILE.scen --agents N"
        )
    if p.exists():
        return read_scenario(p, allow_outside=allow_outside)
    raise MrdError(
        f"no scenario file or built-in scenario named {quote(str(name_or_path))}{_suggest(str(name_or_path))}"
    )


def _suggest(name: str) -> str:
    """'; did you mean ...' with the closest built-in names, or the glob of a family the name starts."""
    names = list_scenarios()
    family = [n for n in names if n.startswith(f"{name}-")]
    if family:
        return f"; did you mean {quote(name + '-*')} ({len(family)} scenes: {', '.join(family[:3])}...)?"
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.6)
    if close:
        return f"; did you mean {' or '.join(repr(c) for c in close)}? (see `mrd scenarios`)"
    return " (see `mrd scenarios`)"


def _renamed(sc: Scenario, name: str) -> Scenario:

    return replace(sc, name=name)


# ---- MovingAI --------------------------------------------------------------------------------------
def movingai_scenario(
    map_path: str | Path,
    scen_path: str | Path,
    agents: int,
    *,
    cost: str = "unit",
    corner_cutting: bool = False,
    sensing_radius: int = DEFAULT_SENSING_RADIUS,
    max_steps: int | None = None,
    seed: int = 0,
    connectivity: int = 8,
) -> Scenario:
    """The first ``agents`` rows of a .scen as robots R1..RN in that priority order; all obstacles known.

    ``max_steps`` None: the instance's scaled default (``mrd.movingai.scaled_max_steps`` of those rows)."""
    from mrd.movingai import read_map, read_scen, scaled_max_steps

    grid = read_map(map_path)
    rows = read_scen(scen_path)
    if agents < 1:
        raise ScenarioError(f"--agents must be at least 1, got {agents}")
    if agents > len(rows):
        raise ScenarioError(f"{scen_path}: asks for {agents} agents but the file has {len(rows)} rows")
    first = rows[0]
    if (first.width, first.height) != (grid.width, grid.height):
        raise ScenarioError(
            f"{scen_path}: made for a {first.width}x{first.height} map, but {map_path} is "
            f"{grid.width}x{grid.height}"
        )
    truth = np.where(grid.obstacles(), TRUTH_KNOWN, TRUTH_FREE).astype(np.uint8)
    robots = tuple(RobotSpec(f"R{k + 1}", r.start, r.goal) for k, r in enumerate(rows[:agents]))
    name = f"{Path(scen_path).stem}-{agents}"
    return Scenario(
        name=name,
        truth=truth,
        robots=robots,
        description=f"MovingAI {Path(map_path).name}, first {agents} agents",
        cost=cost,
        corner_cutting=corner_cutting,
        connectivity=connectivity,
        sensing_radius=sensing_radius,
        max_steps=scaled_max_steps(rows[:agents]) if max_steps is None else max_steps,
        seed=seed,
        source=str(scen_path),
    )
