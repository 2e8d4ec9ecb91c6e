"""Plan files on disk: reading a plan and its map and scen into a checked scenario and paths (docs/replay.md).

The file side of ``mrd replay`` and of a batch's ``plans`` sources (``mrd.batch.plan_sources``): the
formats themselves are ``mrd.plan_formats`` (pure), the replaying is ``mrd.replay.PathReplayer``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt

from mrd.errors import MrdError
from mrd.grid import Cell, Grid
from mrd.inputs import read_input_text
from mrd.movingai import read_map, read_scen
from mrd.plan_formats import Plan, TrackerRow, check_paths, decode_tracker, has_diagonal, parse_plan
from mrd.replay import trim_parked
from mrd.scenario import TRUTH_FREE, TRUTH_KNOWN, RobotSpec, Scenario

MOVINGAI_NAME = re.compile(r"^(?P<map>.+)-(?P<type>even|random)-(?P<id>\d+)-(?P<agents>\d+)$")
"""A MovingAI scenario's name as ``mrd.scenario_files.movingai_scenario`` gives it: ``<scen stem>-<N>``."""
EXTRA_VALUE_LIMIT = 200
"""Characters kept of each of the plan file's fields in ``RunStart.extra``."""


def _beside(name: str, *folders: Path) -> Path | None:
    """The first ``folder/name`` that is a file; each folder's MovingAI siblings (``../maps``, ``../scen``)
    are tried too."""
    seen: list[Path] = []
    for folder in folders:
        for cand in (folder, folder.parent / "maps", folder.parent / "scen"):
            if cand not in seen:
                seen.append(cand)
    for folder in seen:
        p = folder / Path(name).name
        if p.is_file():
            return p
    return None


def _grid_truth(map_path: Path, load_map: Callable[[Path], Grid]) -> npt.NDArray[np.uint8]:
    grid = load_map(map_path)
    return np.where(grid.obstacles(), TRUTH_KNOWN, TRUTH_FREE).astype(np.uint8)


def build_replay(
    plan_path: Path,
    map_path: Path | None,
    scen_path: Path | None,
    fmt: str,
    connectivity: int | None,
    load_map: Callable[[Path], Grid] = read_map,
) -> tuple[Scenario, list[tuple[Cell, ...]], Plan]:
    """The scenario and the (parked-trimmed) paths of a plan file, checked; raises MrdError.

    ``load_map`` reads the map (``mrd replay`` also takes mrd's inline maps: ``mrd.cli.path.load_grid``)."""
    from mrd.scenario_files import movingai_scenario

    name = str(plan_path)
    parsed = parse_plan(name, read_input_text(plan_path), fmt)
    here = plan_path.parent
    if map_path is None:
        wanted = parsed.info.get("map_file", "") if isinstance(parsed, Plan) else f"{parsed.map_name}.map"
        found = _beside(wanted, here) if wanted else None
        if found is None:
            raise MrdError(f"{name}: give --map (the plan names {wanted or 'no map'}, not found beside it)")
        map_path = found
    if scen_path is None and isinstance(parsed, TrackerRow):
        scen_path = _beside(parsed.scen_name, here, map_path.parent)
        if scen_path is None:
            raise MrdError(
                f"{name}: a Tracker row needs its scen: give --scen ({parsed.scen_name} not found)"
            )
    truth = _grid_truth(map_path, load_map)
    height, width = truth.shape
    rows = read_scen(scen_path) if scen_path is not None else None
    if rows is not None and rows and (rows[0].width, rows[0].height) != (width, height):
        raise MrdError(
            f"{scen_path}: made for a {rows[0].width}x{rows[0].height} map, "
            f"but {map_path} is {width}x{height}"
        )
    if isinstance(parsed, TrackerRow):
        assert rows is not None  # a Tracker row always has its scen (found above)
        plan = decode_tracker(parsed, [r.start for r in rows], name)
    else:
        plan = parsed
    n = len(plan.paths)
    if rows is not None and len(rows) < n:
        raise MrdError(f"{name}: {n} agents, but {scen_path} has {len(rows)} rows")
    if connectivity is None:
        if plan.format == "csv":
            connectivity = 8 if has_diagonal(plan.paths) else 4
        else:
            connectivity = 8 if plan.info.get("connectivity") == "8" else 4  # LaCAM and Tracker: 4-connected
    starts = [r.start for r in rows[:n]] if rows is not None else plan.starts
    goals = [r.goal for r in rows[:n]] if rows is not None else plan.goals
    check_paths(plan.paths, width, height, connectivity, starts, goals, name)
    if starts is None:
        starts = [p[0] for p in plan.paths]
    if goals is None:
        goals = [p[-1] for p in plan.paths]
    paths = [trim_parked(p, g) for p, g in zip(plan.paths, goals, strict=True)]
    steps = max(1, max(len(p) - 1 for p in paths))
    seed = int(plan.info["seed"]) if plan.info.get("seed", "").isdigit() else 0
    if rows is not None:
        assert scen_path is not None
        sc = movingai_scenario(map_path, scen_path, n, connectivity=connectivity, max_steps=steps, seed=seed)
    else:
        robots = tuple(
            RobotSpec(f"R{i + 1}", s, g) for i, (s, g) in enumerate(zip(starts, goals, strict=True))
        )
        sc = Scenario(
            name=plan_path.stem,
            truth=truth,
            robots=robots,
            description=f"a {plan.format} plan replayed on {map_path.name}",
            connectivity=connectivity,
            max_steps=steps,
            seed=seed,
            source=name,
        )
    return sc, paths, plan


def replay_extra(plan: Plan, plan_path: Path) -> dict[str, str]:
    """What a replayed run records in ``RunStart.extra``: the format, the file, the file's own fields."""
    out = {"replay_format": plan.format, "replay_file": plan_path.name}
    for k, v in plan.info.items():
        out[f"plan_{k}"] = v[:EXTRA_VALUE_LIMIT]
    return out
