"""Metrics of stored runs: pure functions from tidy DataFrames to DataFrames (definitions: docs/analysis.md).
Here: per robot, the single-robot optimum and collisions; per run and across runs: ``mrd.analysis.per_run``.

Inputs are the tables ``mrd.analysis.load`` produces (or hand-made ones with the same columns):

* ``steps``: one row per (run, robot, step) with ``x, y``; steps of a robot run 0..T without gaps;
* ``robots``: one row per (run, robot) with ``goal_x, goal_y`` (and optionally ``robot_id``);
* ``runs``: one row per run (scenario, planner, cost, corner_cutting, connectivity, ...), optional;
* ``maps``: run -> ground-truth ``[y, x]`` uint8 map (0 free, 1 known obstacle, 2 hidden obstacle);
* ``planner`` / ``conflicts``: per-step planner bookkeeping and conflict events, optional.

Each function taking ``steps`` has a variant taking the sorted view instead (``robot_table``,
``violations_in``), which ``mrd.analysis.report`` calls with the one view its ``RunTables`` keeps.
Nothing here looks at planner internals: everything is computed from recorded positions, and collision
counts come from ``mrd.validate.validate`` (the project's single definition of a collision) applied to
those positions.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any, cast

import numpy as np
import numpy.typing as npt
import pandas as pd
from mrd.analysis import names as n
from mrd.analysis import views
from mrd.analysis.field_cache import FieldCache

from mrd.events import CONFLICT_KINDS
from mrd.grid import Cell
from mrd.moves import MoveModel
from mrd.validate import validate

MapTable = Mapping[str, npt.NDArray[np.uint8]]


# the views every metric starts from (mrd.analysis.views; a RunTables keeps them)
sorted_steps = views.sorted_steps
group_starts = views.group_starts
steps_with_goals = views.steps_with_goals


_VARIANT_SUFFIXES = frozenset({"n", "ne", "e", "se", "s", "sw", "w", "nw"})


def wilson(successes: int, runs: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for a success rate (95% for z = 1.96): sound at 0 or all successes and for
    few runs, where the normal approximation is not."""
    if runs <= 0:
        return (math.nan, math.nan)
    p = successes / runs
    denom = 1 + z * z / runs
    centre = (p + z * z / (2 * runs)) / denom
    half = z * math.sqrt(p * (1 - p) / runs + z * z / (4 * runs * runs)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def family(scenario: str) -> str:
    """Scenario family: the name without a last ``-<variant>``, where a variant is a heading (the CST
    scenes: ``paper/cst2-ne``) or a number (MovingAI agent counts: ``maze-32-32-2-random-1-40``); any
    other name is its own family (``paper/worked-example`` stays whole)."""
    head, dash, tail = scenario.rpartition("-")
    if dash and head and (tail in _VARIANT_SUFFIXES or tail.isdigit()):
        return head
    return scenario


Settings = tuple[bool, int, str]
"""(corner_cutting, connectivity, cost) of a run."""


def settings_map(runs: pd.DataFrame | None) -> dict[str, Settings]:
    """Run -> settings, for the runs whose table says (one pass: looked up once per robot later)."""
    if runs is None or n.CORNER_CUTTING not in runs.columns or runs.empty:
        return {}
    conn = runs[n.CONNECTIVITY] if n.CONNECTIVITY in runs.columns else pd.Series(8, index=runs.index)
    cost = runs[n.COST] if n.COST in runs.columns else pd.Series("unit", index=runs.index)
    out: dict[str, Settings] = {}
    for run, cc, cn, co in zip(runs[n.RUN], runs[n.CORNER_CUTTING], conn, cost, strict=True):
        out.setdefault(
            str(run), (bool(cc), int(cn) if pd.notna(cn) else 8, str(co) if pd.notna(co) else "unit")
        )
    return out


def field_settings(settings: Settings | None) -> tuple[bool, int]:
    """(corner_cutting, connectivity) for a run's distance fields; (False, 8) if its settings are unknown."""
    return (settings[0], settings[1]) if settings else (False, 8)


# ---- single-robot optimum on the true map -------------------------------------------------------------
FIELD_CACHE_BYTES = 256 << 20
"""Distance fields kept across runs (least recently used first out): bounded in bytes, not entries, since
one field of an 8192x8192 map alone is 512 MiB; a field larger than the bound is computed and not kept."""
_FieldKey = tuple[bytes, int, int, tuple[int, int], bool, int]
_fields: FieldCache[_FieldKey, npt.NDArray[np.float64]] = FieldCache(FIELD_CACHE_BYTES)


def _distance_field_cached(
    blocked_bytes: bytes, height: int, width: int, goal: tuple[int, int], corner_cutting: bool,
    connectivity: int,
) -> npt.NDArray[np.float64]:  # fmt: skip
    """:func:`_distance_field` through the byte-bounded cache (the key holds the map's mask bytes too)."""
    key = (blocked_bytes, height, width, goal, corner_cutting, connectivity)
    return _fields.get(key, len(blocked_bytes), lambda: _distance_field(*key))


def _distance_field(
    blocked_bytes: bytes,
    height: int,
    width: int,
    goal: tuple[int, int],
    corner_cutting: bool,
    connectivity: int,
) -> npt.NDArray[np.float64]:
    blocked = np.frombuffer(blocked_bytes, dtype=bool).reshape(height, width)
    dist = np.full(height * width, np.inf)
    gx, gy = goal
    if not (0 <= gx < width and 0 <= gy < height) or blocked[gy, gx]:
        return dist.reshape(height, width)
    # The grid with a blocked border, flattened: neighbours are fixed offsets and need no bounds checks.
    # Same relaxations in the same order as a plain Dijkstra on (x, y) (and shortest distances with
    # floating-point sums are unique anyway), so the field is bit for bit the same.
    pw = width + 2
    free = np.zeros((height + 2, pw), dtype=bool)
    free[1:-1, 1:-1] = ~blocked
    ok = free.ravel().tolist()
    # the move model's table (octile lengths); Dijkstra's result does not depend on the order of the moves
    model = MoveModel("octile", corner_cutting, connectivity=8 if connectivity == 8 else 4)
    table = model.table(pw)
    cols = (table.offsets.tolist(), table.lengths.tolist(), table.corner_a.tolist(), table.corner_b.tolist())
    moves = list(zip(*cols, strict=True))
    d = [math.inf] * len(ok)
    start = (gy + 1) * pw + gx + 1
    d[start] = 0.0
    heap = [(0.0, start)]
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        du, u = pop(heap)
        if du > d[u]:
            continue
        for off, c, side1, side2 in moves:
            v = u + off
            if not ok[v] or (side1 and not (ok[u + side1] and ok[u + side2])):
                continue
            nd = du + c
            if nd < d[v]:
                d[v] = nd
                push(heap, (nd, v))
    out = np.array(d, dtype=np.float64).reshape(height + 2, pw)[1:-1, 1:-1].copy()
    out.setflags(write=False)
    return out


def distance_field(
    truth: npt.ArrayLike, goal: tuple[int, int], corner_cutting: bool = False, connectivity: int = 8
) -> npt.NDArray[np.float64]:
    """Octile shortest-path distance from every cell to ``goal`` on a true map (nonzero = obstacle).

    A plain Dijkstra of our own rather than the planner's D* Lite, so that ``deviation_vs_solo`` does not
    inherit a planner bug; cached because 1,000 runs of one scene share the same fields.
    """
    return _distance_field_cached(
        *_blocked(truth), (int(goal[0]), int(goal[1])), corner_cutting, connectivity
    )


def _blocked(truth: npt.ArrayLike) -> tuple[bytes, int, int]:
    """A true map as the key of the distance-field cache: (obstacle mask bytes, height, width)."""
    blocked = np.ascontiguousarray(np.asarray(truth) != 0)
    h, w = blocked.shape
    return blocked.tobytes(), h, w


def _clean(v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Differences of sums of sqrt(2) leave ~1e-15 residues where the true value is 0: snap those."""
    return np.where(np.abs(v) < 1e-9, 0.0, v)


# ---- per robot -----------------------------------------------------------------------------------------
ROBOT_COLUMNS = [
    n.RUN, n.ROBOT, n.REACHED, n.ARRIVAL_STEP, n.MOVES, n.WAITS, n.LENGTH, n.STRAIGHT_LINE, n.DEVIATION,
    n.SOLO_LENGTH, n.DEVIATION_VS_SOLO, n.REPLANS, n.EXPANSIONS, n.REPLAN_US, n.CONFLICTS, *n.CONFLICT_COLS,
]  # fmt: skip
"""The robot table's columns (``robot_id`` after ``robot`` when the robots table has ids)."""


def robot_metrics(
    steps: pd.DataFrame,
    robots: pd.DataFrame,
    *,
    runs: pd.DataFrame | None = None,
    maps: MapTable | None = None,
    planner: pd.DataFrame | None = None,
    conflicts: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """One row per (run, robot): reached, arrival_step, moves, waits, length, deviation, ... (see names)."""
    return robot_table(
        steps_with_goals(steps, robots), robots, runs=runs, maps=maps, planner=planner, conflicts=conflicts
    )


def robot_table(
    s: pd.DataFrame,
    robots: pd.DataFrame,
    *,
    runs: pd.DataFrame | None = None,
    maps: MapTable | None = None,
    planner: pd.DataFrame | None = None,
    conflicts: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """``robot_metrics`` from the steps with goals (``RunTables.steps_with_goals``)."""
    cols = list(ROBOT_COLUMNS)
    if s.empty:
        return pd.DataFrame(columns=cols)
    out, starts, goals = _motion(s)
    out[n.SOLO_LENGTH] = _solo_lengths(out[n.RUN].to_numpy().tolist(), starts, goals, runs, maps)
    reached, length = out[n.REACHED].to_numpy(), out[n.LENGTH].to_numpy()
    out[n.DEVIATION_VS_SOLO] = _clean(np.where(reached, length - out[n.SOLO_LENGTH].to_numpy(), np.nan))
    out = _add_planner(out, planner)
    out = _add_robot_conflicts(out, conflicts)
    if n.ROBOT_ID in robots.columns:
        out = out.merge(robots[[n.RUN, n.ROBOT, n.ROBOT_ID]], on=[n.RUN, n.ROBOT], how="left")
        cols.insert(2, n.ROBOT_ID)
    return out[cols]


Cells = tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]
"""x and y of one cell per robot."""


def _motion(s: pd.DataFrame) -> tuple[pd.DataFrame, Cells, Cells]:
    """What the positions alone say, one row per robot (run, robot, reached ... deviation), and each
    robot's start and goal."""
    first = group_starts(s)
    gid = np.cumsum(first) - 1
    n_groups = int(gid[-1]) + 1
    firsts = np.flatnonzero(first)
    lasts = np.r_[firsts[1:] - 1, len(s) - 1]

    x, y = s[n.X].to_numpy(np.int64), s[n.Y].to_numpy(np.int64)
    step = s[n.STEP].to_numpy(np.int64)
    gx, gy = s[n.GOAL_X].to_numpy(np.int64), s[n.GOAL_Y].to_numpy(np.int64)
    at_goal = (x == gx) & (y == gy)

    dx = np.zeros(len(s), dtype=np.int64)
    dy = np.zeros(len(s), dtype=np.int64)
    dx[1:], dy[1:] = x[1:] - x[:-1], y[1:] - y[:-1]
    dx[first], dy[first] = 0, 0  # row t holds the move p_{t-1} -> p_t; the first row of a robot holds none
    seg = np.hypot(dx, dy)
    moved = (dx != 0) | (dy != 0)

    reached = at_goal[lasts]
    not_goal_step = np.where(~at_goal, step, -1)
    last_not_goal = np.full(n_groups, -1, dtype=np.int64)
    np.maximum.at(last_not_goal, gid, not_goal_step)
    arrival = last_not_goal + 1  # meaningful only where reached
    horizon = np.where(reached, arrival, step[lasts])  # waits count up to arrival (or to T)

    moves = np.bincount(gid, weights=moved & ~first, minlength=n_groups).astype(np.int64)
    stayed = ~moved & ~first & (step <= horizon[gid])
    waits = np.bincount(gid, weights=stayed, minlength=n_groups).astype(np.int64)
    length = np.bincount(gid, weights=seg, minlength=n_groups)
    sx, sy = x[firsts], y[firsts]
    straight = np.hypot(gx[firsts] - sx, gy[firsts] - sy)

    out = pd.DataFrame(
        {
            n.RUN: s[n.RUN].to_numpy()[firsts],
            n.ROBOT: s[n.ROBOT].to_numpy()[firsts],
            n.REACHED: reached,
            n.ARRIVAL_STEP: pd.array(np.where(reached, arrival, 0), dtype="Int64"),
            n.MOVES: moves,
            n.WAITS: waits,
            n.LENGTH: length,
            n.STRAIGHT_LINE: straight,
        }
    )
    out.loc[~reached, n.ARRIVAL_STEP] = pd.NA
    out[n.DEVIATION] = _clean(np.where(reached, length - straight, np.nan))
    return out, (sx, sy), (gx[firsts], gy[firsts])


def _solo_lengths(
    run_of: list[Any], starts: Cells, goals: Cells, runs: pd.DataFrame | None, maps: MapTable | None
) -> npt.NDArray[np.float64]:
    """Each robot's single-robot optimum on the true map (NaN without the map)."""
    (sx, sy), (gx, gy) = starts, goals
    solo = np.full(len(run_of), np.nan)
    if maps is None:
        return solo
    per_run = settings_map(runs)
    blocked: dict[str, tuple[bytes, int, int] | None] = {}  # one map conversion per run, not per robot
    for i, run_key in enumerate(run_of):
        run = str(run_key)
        if run not in blocked:
            blocked[run] = _blocked(maps[run]) if run in maps else None
        key = blocked[run]
        if key is None:
            continue
        cc, conn = field_settings(per_run.get(run))
        field = _distance_field_cached(*key, (int(gx[i]), int(gy[i])), cc, conn)
        h, w = field.shape
        if 0 <= sx[i] < w and 0 <= sy[i] < h:
            solo[i] = field[sy[i], sx[i]]
    return solo


def _add_planner(out: pd.DataFrame, planner: pd.DataFrame | None) -> pd.DataFrame:
    if planner is None or planner.empty or n.EXPANSIONS not in planner.columns:
        out[n.REPLANS] = pd.array([pd.NA] * len(out), dtype="Int64")
        out[n.EXPANSIONS] = pd.array([pd.NA] * len(out), dtype="Int64")
        out[n.REPLAN_US] = np.nan
        return out
    # Sums per robot with numpy, exactly as the grouped reference (tests/reference_metrics.py) computes
    # them: counts and integer sums, and each robot's replan_us summed by numpy over its rows in table
    # order, NaN as 0 (pandas' nansum). Hand-made tables of other dtypes are read in these dtypes.
    robot = planner[n.ROBOT].to_numpy(dtype=np.int64)
    rows = pd.MultiIndex.from_arrays([out[n.RUN], out[n.ROBOT].to_numpy(dtype=np.int64)]).get_indexer(
        pd.MultiIndex.from_arrays([planner[n.RUN], robot])
    )
    valid = rows >= 0
    g = rows[valid]
    k = len(out)
    expansions = planner[n.EXPANSIONS].to_numpy(dtype=np.int64, na_value=0)[valid]
    replans = np.bincount(g, weights=expansions > 0, minlength=k).astype(np.int64)
    total = np.zeros(k, dtype=np.int64)
    np.add.at(total, g, expansions)
    replan_us = np.full(k, np.nan)
    if n.REPLAN_US in planner.columns and len(g):
        order = np.argsort(g, kind="stable")
        gs, us = g[order], planner[n.REPLAN_US].to_numpy(dtype=np.float64, na_value=np.nan)[valid][order]
        present = ~np.isnan(us)
        filled = np.where(present, us, 0.0)
        bounds = np.r_[0, np.flatnonzero(gs[1:] != gs[:-1]) + 1, len(gs)]
        for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True):
            if present[a:b].any():  # sum(min_count=1)
                replan_us[gs[a]] = filled[a:b].sum()
    out[n.REPLANS] = pd.array(replans, dtype="Int64")
    out[n.EXPANSIONS] = pd.array(total, dtype="Int64")
    out[n.REPLAN_US] = replan_us
    return out


def _conflict_wide(counts: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """Long (keys..., type, count) -> wide with one conflicts_<type> column per known type plus total."""
    wide = counts.pivot_table(index=keys, columns=n.TYPE, values="count", aggfunc="sum", fill_value=0)
    unknown = sorted(str(c) for c in wide.columns if c not in CONFLICT_KINDS)  # kept: the total counts all
    wide = wide.reindex(columns=[*CONFLICT_KINDS, *unknown], fill_value=0)
    wide.columns = [n.conflict_col(str(k)) for k in wide.columns]
    wide[n.CONFLICTS] = wide.sum(axis=1)
    return wide.reset_index()


def _add_robot_conflicts(out: pd.DataFrame, conflicts: pd.DataFrame | None) -> pd.DataFrame:
    cols = [n.CONFLICTS, *n.CONFLICT_COLS]
    if conflicts is None or conflicts.empty:
        for c in cols:
            out[c] = 0
        return out
    c = conflicts
    both = pd.concat(
        [
            c[[n.RUN, n.TYPE]].assign(**{n.ROBOT: c[n.HIGHER]}),
            c[[n.RUN, n.TYPE]].assign(**{n.ROBOT: c[n.LOWER]})[c[n.LOWER] != c[n.HIGHER]],
        ]
    )
    counts = both.groupby([n.RUN, n.ROBOT, n.TYPE]).size().rename("count").reset_index()
    wide = _conflict_wide(counts, [n.RUN, n.ROBOT])
    wide[n.ROBOT] = wide[n.ROBOT].astype(out[n.ROBOT].dtype)
    out = out.merge(wide, on=[n.RUN, n.ROBOT], how="left")
    for col in cols:
        out[col] = out[col].fillna(0).astype(np.int64)
    return out


# ---- collisions (validator) ----------------------------------------------------------------------------
def run_model(settings: Settings | None) -> MoveModel | None:
    """The run's move model for the validator; None (8-connected, corner cutting unchecked) if unknown."""
    if settings is None:
        return None
    cc, conn, cost = settings
    return MoveModel(
        cost="octile" if cost == "octile" else "unit", corner_cutting=cc, connectivity=4 if conn == 4 else 8
    )


def trajectories(steps: pd.DataFrame) -> dict[str, list[npt.NDArray[np.int64]]]:
    """run -> per robot (robot index order) an ``(T + 1, 2)`` array of cells ``[x, y]``."""
    return _trajectories(sorted_steps(steps))


def _trajectories(s: pd.DataFrame) -> dict[str, list[npt.NDArray[np.int64]]]:
    out: dict[str, list[npt.NDArray[np.int64]]] = {}
    if s.empty:
        return out
    first = group_starts(s)
    bounds = np.r_[np.flatnonzero(first), len(s)]
    xy = s[[n.X, n.Y]].to_numpy(np.int64)
    runs = s[n.RUN].to_numpy()
    for a, b in itertools.pairwise(bounds):
        out.setdefault(str(runs[a]), []).append(xy[a:b])
    return out


def violations(steps: pd.DataFrame, maps: MapTable, runs: pd.DataFrame | None = None) -> pd.DataFrame:
    """Every validator violation of every run: (run, kind, step, robots_involved, cells).

    Robots are robot indices; ``step`` follows the validator (move kinds at the step the move completes).
    Obstacles are the true map's known and hidden obstacles.
    """
    return violations_in(sorted_steps(steps), maps, runs)


def violations_in(s: pd.DataFrame, maps: MapTable, runs: pd.DataFrame | None = None) -> pd.DataFrame:
    """``violations`` of sorted steps (``RunTables.sorted_steps`` or any view of it)."""
    rows: list[tuple[str, str, int, tuple[int, ...], tuple[tuple[int, int], ...]]] = []
    per_run = settings_map(runs)
    for run, trajs in _trajectories(s).items():
        if run not in maps:
            raise ValueError(f"no map for run {run!r}: collisions need the obstacle map")
        # (T + 1, 2) int arrays are valid trajectories for the validator (it stacks them with numpy)
        report = validate(
            cast(list[Sequence[Cell]], trajs), np.asarray(maps[run]) != 0, run_model(per_run.get(run))
        )
        rows.extend((run, v.kind, v.step, v.robots, v.cells) for v in report.violations)
    return pd.DataFrame(rows, columns=[n.RUN, n.KIND, n.STEP, n.ROBOTS_INVOLVED, n.CELLS])
