"""Metrics of stored runs: pure functions from tidy DataFrames to DataFrames (definitions: docs/analysis.md).

Inputs are the tables ``mrd.analysis.load`` produces (or hand-made ones with the same columns):

* ``steps``: one row per (run, robot, step) with ``x, y``; steps of a robot run 0..T without gaps;
* ``robots``: one row per (run, robot) with ``goal_x, goal_y`` (and optionally ``robot_id``);
* ``runs``: one row per run (scenario, planner, cost, corner_cutting, connectivity, ...), optional;
* ``maps``: run -> ground-truth ``[y, x]`` uint8 map (0 free, 1 known obstacle, 2 hidden obstacle);
* ``planner`` / ``conflicts``: per-step planner bookkeeping and conflict events, optional.

Nothing here looks at planner internals: everything is computed from recorded positions, and collision
counts come from ``mrd.validate.validate`` (the project's single definition of a collision) applied to
those positions.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from functools import lru_cache
from typing import Any, cast

import numpy as np
import numpy.typing as npt
import pandas as pd
from mrd.analysis import names as n

from mrd.events import CONFLICT_KINDS
from mrd.grid import Cell
from mrd.moves import MoveModel
from mrd.validate import COLLISION_KINDS, VIOLATION_KINDS, validate

MapTable = Mapping[str, npt.NDArray[np.uint8]]


# ---- preparation ---------------------------------------------------------------------------------------
def _require(df: pd.DataFrame, cols: list[str], what: str) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ValueError(f"{what} table lacks column(s) {', '.join(missing)}")


_PRESORTED: dict[int, list[pd.DataFrame | None]] = {}
_WITH_GOALS: dict[tuple[int, int], tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]] = {}


@contextmanager
def presorted(steps: pd.DataFrame) -> Iterator[None]:
    """Inside the block, ``sorted_steps`` of this very table (and ``steps_with_goals`` of it) is computed
    once and shared (``analyze`` runs five metrics on one table; none of them changes it or its copies)."""
    key = id(steps)
    if key in _PRESORTED:  # nested
        yield
        return
    _PRESORTED[key] = [steps, None]
    try:
        yield
    finally:
        _PRESORTED.pop(key, None)
        for k in [k for k in _WITH_GOALS if k[0] == key]:
            del _WITH_GOALS[k]


def steps_with_goals(steps: pd.DataFrame, robots: pd.DataFrame) -> pd.DataFrame:
    """``sorted_steps`` with each row's goal_x, goal_y; shared inside ``presorted`` like the sort."""
    shared = _PRESORTED.get(id(steps))
    if shared is None or shared[0] is not steps:
        return _with_goals(sorted_steps(steps), robots)
    key = (id(steps), id(robots))
    hit = _WITH_GOALS.get(key)
    if hit is not None and hit[0] is steps and hit[1] is robots:
        return hit[2]
    out = _with_goals(sorted_steps(steps), robots)
    _WITH_GOALS[key] = (steps, robots, out)
    return out


def sorted_steps(steps: pd.DataFrame) -> pd.DataFrame:
    """Steps sorted by (run, robot, step), checked to run 0..T without gaps for every robot.

    The checks matter because every metric below relies on row t+1 following row t of the same robot.
    """
    shared = _PRESORTED.get(id(steps))
    if shared is not None and shared[0] is steps:
        if shared[1] is None:
            shared[1] = _sorted_steps(steps)
        return shared[1]
    return _sorted_steps(steps)


def _sorted_steps(steps: pd.DataFrame) -> pd.DataFrame:
    _require(steps, [n.RUN, n.ROBOT, n.STEP, n.X, n.Y], "steps")
    s = steps.sort_values([n.RUN, n.ROBOT, n.STEP], kind="stable").reset_index(drop=True)
    if s.empty:
        return s
    first = group_starts(s)
    step = s[n.STEP].to_numpy(np.int64)
    expected = np.arange(len(s)) - np.repeat(
        np.flatnonzero(first), np.diff(np.r_[np.flatnonzero(first), len(s)])
    )
    if not np.array_equal(step, expected):
        bad = int(np.flatnonzero(step != expected)[0])
        raise ValueError(
            f"steps of run {s[n.RUN].iat[bad]!r} robot {s[n.ROBOT].iat[bad]} do not run 0..T without gaps "
            f"(found step {step[bad]} where {expected[bad]} was expected)"
        )
    return s


def group_starts(s: pd.DataFrame) -> npt.NDArray[np.bool_]:
    """True at the first row of every (run, robot) group of a sorted steps table."""
    run = s[n.RUN].to_numpy()
    robot = s[n.ROBOT].to_numpy()
    first = np.ones(len(s), dtype=bool)
    first[1:] = (run[1:] != run[:-1]) | (robot[1:] != robot[:-1])
    return first


def _with_goals(s: pd.DataFrame, robots: pd.DataFrame) -> pd.DataFrame:
    """A sorted steps table with each row's goal_x, goal_y from the robots table: the left merge on
    (run, robot), done as one lookup per robot (the rows of a robot are contiguous) instead of per row."""
    _require(robots, [n.RUN, n.ROBOT, n.GOAL_X, n.GOAL_Y], "robots")
    goals = robots[[n.RUN, n.ROBOT, n.GOAL_X, n.GOAL_Y]]
    if s.empty or goals.duplicated([n.RUN, n.ROBOT]).any():  # the merge raises the MergeError for these
        out = s.merge(goals, on=[n.RUN, n.ROBOT], how="left", validate="many_to_one", sort=False)
    else:
        first = group_starts(s)
        starts = np.flatnonzero(first)
        keys = pd.MultiIndex.from_arrays([goals[n.RUN], goals[n.ROBOT]])
        wanted = pd.MultiIndex.from_arrays([s[n.RUN].to_numpy()[starts], s[n.ROBOT].to_numpy()[starts]])
        found = keys.get_indexer(wanted)
        if (found < 0).any():
            i = int(starts[np.flatnonzero(found < 0)[0]])
            run, robot = s[n.RUN].iat[i], s[n.ROBOT].iat[i]
            raise ValueError(f"no goal for run {run!r} robot {robot} in the robots table")
        rows = np.repeat(found, np.diff(np.r_[starts, len(s)]))
        out = s.assign(**{c: goals[c].to_numpy()[rows] for c in (n.GOAL_X, n.GOAL_Y)})
    if out[n.GOAL_X].isna().any():
        row = out[out[n.GOAL_X].isna()].iloc[0]
        raise ValueError(f"no goal for run {row[n.RUN]!r} robot {row[n.ROBOT]} in the robots table")
    return out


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
@lru_cache(maxsize=256)
def _distance_field_cached(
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
    s = steps_with_goals(steps, robots)
    cols = [
        n.RUN,
        n.ROBOT,
        n.REACHED,
        n.ARRIVAL_STEP,
        n.MOVES,
        n.WAITS,
        n.LENGTH,
        n.STRAIGHT_LINE,
        n.DEVIATION,
        n.SOLO_LENGTH,
        n.DEVIATION_VS_SOLO,
        n.REPLANS,
        n.EXPANSIONS,
        n.REPLAN_US,
        n.CONFLICTS,
        *n.CONFLICT_COLS,
    ]
    if s.empty:
        return pd.DataFrame(columns=cols)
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

    solo = np.full(n_groups, np.nan)
    if maps is not None:
        per_run = settings_map(runs)
        blocked: dict[str, tuple[bytes, int, int] | None] = {}  # one map conversion per run, not per robot
        for i, run_key in enumerate(out[n.RUN].to_numpy().tolist()):
            run = str(run_key)
            if run not in blocked:
                blocked[run] = _blocked(maps[run]) if run in maps else None
            key = blocked[run]
            if key is None:
                continue
            cc, conn = field_settings(per_run.get(run))
            field = _distance_field_cached(*key, (int(gx[firsts[i]]), int(gy[firsts[i]])), cc, conn)
            h, w = field.shape
            if 0 <= sx[i] < w and 0 <= sy[i] < h:
                solo[i] = field[sy[i], sx[i]]
    out[n.SOLO_LENGTH] = solo
    out[n.DEVIATION_VS_SOLO] = _clean(np.where(reached, length - solo, np.nan))

    out = _add_planner(out, planner)
    out = _add_robot_conflicts(out, conflicts)
    if n.ROBOT_ID in robots.columns:
        out = out.merge(robots[[n.RUN, n.ROBOT, n.ROBOT_ID]], on=[n.RUN, n.ROBOT], how="left")
        cols.insert(2, n.ROBOT_ID)
    return out[cols]


def _add_planner(out: pd.DataFrame, planner: pd.DataFrame | None) -> pd.DataFrame:
    if planner is None or planner.empty or n.EXPANSIONS not in planner.columns:
        out[n.REPLANS] = pd.array([pd.NA] * len(out), dtype="Int64")
        out[n.EXPANSIONS] = pd.array([pd.NA] * len(out), dtype="Int64")
        out[n.REPLAN_US] = np.nan
        return out
    if not (
        planner[n.EXPANSIONS].dtype in ("Int64", "int64")
        and planner[n.ROBOT].dtype == out[n.ROBOT].dtype == np.int64
        and (n.REPLAN_US not in planner.columns or planner[n.REPLAN_US].dtype == np.float64)
    ):
        return _add_planner_grouped(out, planner)
    # Sums per robot with numpy, exactly as the grouped version computes them: counts and integer sums,
    # and each robot's replan_us summed by numpy over its rows in table order, NaN as 0 (pandas' nansum).
    rows = pd.MultiIndex.from_arrays([out[n.RUN], out[n.ROBOT]]).get_indexer(
        pd.MultiIndex.from_arrays([planner[n.RUN], planner[n.ROBOT]])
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
        gs, us = g[order], planner[n.REPLAN_US].to_numpy(dtype=np.float64)[valid][order]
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


def _add_planner_grouped(out: pd.DataFrame, planner: pd.DataFrame) -> pd.DataFrame:
    """``_add_planner`` for hand-made planner tables of other dtypes."""
    p = planner.copy()
    p["_replanned"] = p[n.EXPANSIONS].fillna(0) > 0
    if n.REPLAN_US not in p.columns:
        p[n.REPLAN_US] = np.nan
    agg = (
        p.groupby([n.RUN, n.ROBOT], sort=False)
        .agg(
            **{
                n.REPLANS: ("_replanned", "sum"),
                n.EXPANSIONS: (n.EXPANSIONS, "sum"),
                n.REPLAN_US: (n.REPLAN_US, lambda v: v.sum(min_count=1)),
            }
        )
        .reset_index()
    )
    out = out.merge(agg, on=[n.RUN, n.ROBOT], how="left")
    out[n.REPLANS] = out[n.REPLANS].fillna(0).astype("Int64")
    out[n.EXPANSIONS] = out[n.EXPANSIONS].fillna(0).astype("Int64")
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
    s = sorted_steps(steps)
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
    rows: list[tuple[str, str, int, tuple[int, ...], tuple[tuple[int, int], ...]]] = []
    per_run = settings_map(runs)
    for run, trajs in trajectories(steps).items():
        if run not in maps:
            raise ValueError(f"no map for run {run!r}: collisions need the obstacle map")
        # (T + 1, 2) int arrays are valid trajectories for the validator (it stacks them with numpy)
        report = validate(
            cast(list[Sequence[Cell]], trajs), np.asarray(maps[run]) != 0, run_model(per_run.get(run))
        )
        rows.extend((run, v.kind, v.step, v.robots, v.cells) for v in report.violations)
    return pd.DataFrame(rows, columns=[n.RUN, n.KIND, n.STEP, n.ROBOTS_INVOLVED, n.CELLS])


# ---- per run -------------------------------------------------------------------------------------------
def run_metrics(
    robot_table: pd.DataFrame,
    steps: pd.DataFrame,
    *,
    runs: pd.DataFrame | None = None,
    maps: MapTable | None = None,
    conflicts: pd.DataFrame | None = None,
    escapes: pd.DataFrame | None = None,
    deadlocks: pd.DataFrame | None = None,
    viol: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """One row per run: success, makespan, sum_of_costs, sum_of_lengths, collisions, conflicts, deadlocks.

    Collision columns need ``maps`` (or precomputed ``viol`` from ``violations``); without either they are
    left out rather than reported as a misleading zero.

    Per-run sums and counts are taken with numpy over run codes (``mrd batch`` calls this once per run,
    where pandas' group-bys and merges cost 10x the arithmetic); ``tests/reference_metrics.py`` keeps
    the plain group-by version, and a test checks the two give the same table.
    """
    r = robot_table
    keys = list(pd.unique(r[n.RUN]))
    index = pd.Index(keys)
    k = len(keys)

    def codes(values: pd.Series) -> npt.NDArray[np.intp]:
        return np.asarray(index.get_indexer(values), dtype=np.intp)

    def count(values: pd.Series) -> npt.NDArray[np.int64]:
        c = codes(values)
        return np.bincount(c[c >= 0], minlength=k).astype(np.int64)

    g = codes(r[n.RUN])
    reached = r[n.REACHED].to_numpy(dtype=bool)
    arrival = r[n.ARRIVAL_STEP].to_numpy(dtype=np.float64, na_value=np.nan)
    known = ~np.isnan(arrival)
    reached_all = np.ones(k, dtype=bool)
    np.logical_and.at(reached_all, g, reached)
    last_arrival = np.full(k, -1, dtype=np.int64)
    np.maximum.at(last_arrival, g[known], arrival[known].astype(np.int64))
    soc = np.zeros(k, dtype=np.int64)
    np.add.at(soc, g[known], arrival[known].astype(np.int64))
    # pandas' group-by sum (its own compensated summation), so that the sums stay bit for bit as before
    lengths = r.groupby(n.RUN, sort=False)[n.LENGTH].sum().reindex(keys).to_numpy(dtype=np.float64)
    last_step = np.full(k, -1, dtype=np.int64)
    sc = codes(steps[n.RUN])
    np.maximum.at(last_step, sc[sc >= 0], steps[n.STEP].to_numpy(dtype=np.int64)[sc >= 0])

    def maybe(values: npt.NDArray[np.int64], present: npt.NDArray[np.bool_]) -> pd.api.extensions.ExtensionArray:  # noqa: E501
        arr = pd.array(np.where(present, values, 0), dtype="Int64")
        arr[~present] = pd.NA
        return arr

    cols: dict[str, Any] = {
        n.RUN: keys,
        n.ROBOTS: np.bincount(g, minlength=k).astype(np.int64),
        n.SUCCESS: None,  # filled below from arrivals and the validator
        n.REACHED_ALL: reached_all,
        n.SUM_OF_LENGTHS: lengths,
        n.STEPS_TAKEN: maybe(last_step, last_step >= 0),
        n.MAKESPAN: maybe(last_arrival, reached_all & (last_arrival >= 0)),
        n.SUM_OF_COSTS: maybe(soc, reached_all & (last_arrival >= 0)),
    }

    if viol is None and maps is not None:
        viol = violations(steps, maps, runs)
    if viol is not None:
        vc = codes(viol[n.RUN])
        kinds = viol[n.KIND].to_numpy()
        for vkind in VIOLATION_KINDS:
            hit = (kinds == vkind) & (vc >= 0)
            cols[n.collision_col(vkind)] = np.bincount(vc[hit], minlength=k).astype(np.int64)
        cols[n.COLLISIONS] = sum(cols[n.collision_col(c)] for c in COLLISION_KINDS)
        clean = sum(cols[c] for c in n.COLLISION_COLS) == 0
        cols[n.SUCCESS] = reached_all & clean
    else:  # without the map there is no validator verdict: success is unknown, not assumed
        cols[n.SUCCESS] = pd.array([pd.NA] * k, dtype="boolean")

    conflict_kinds: list[str] = list(CONFLICT_KINDS)
    zeros = np.zeros(k, dtype=np.int64)
    if conflicts is not None and not conflicts.empty:
        present = {str(t) for t in pd.unique(conflicts[n.TYPE])}
        conflict_kinds += sorted(t for t in present if t not in CONFLICT_KINDS)  # the total counts all
        cc = codes(conflicts[n.RUN])
        types = conflicts[n.TYPE].astype(str).to_numpy()
        for kind in conflict_kinds:
            hit = (types == kind) & (cc >= 0)
            cols[n.conflict_col(kind)] = np.bincount(cc[hit], minlength=k).astype(np.int64)
    else:
        for kind in conflict_kinds:
            cols[n.conflict_col(kind)] = zeros
    cols[n.CONFLICTS] = sum((cols[n.conflict_col(t)] for t in conflict_kinds), zeros)

    started = zeros
    if escapes is not None and not escapes.empty:
        started = count(escapes[n.RUN][escapes[n.ACTION] == n.ESCAPE_START])
    cols[n.ESCAPES] = started

    if deadlocks is not None:
        unresolved = ~deadlocks[n.RESOLVED].astype(bool) if not deadlocks.empty else deadlocks[n.RUN].isna()
        cols[n.UNRESOLVED] = count(deadlocks[n.RUN][unresolved])
        for kind, col in ((n.STALL, n.STALLS), (n.LIVELOCK, n.LIVELOCKS), (n.REVISIT, n.REVISITS)):
            cols[col] = count(deadlocks[n.RUN][deadlocks[n.KIND] == kind])
    if runs is None:
        return pd.DataFrame(cols)
    info = [c for c in (n.SCENARIO, n.PLANNER, n.SEED, n.FILE) if c in runs.columns]
    rows = pd.Index(runs[n.RUN]).get_indexer(keys) if runs[n.RUN].is_unique else None
    if rows is None or (rows < 0).any():  # duplicate or missing runs: the merge says what they mean
        out = runs[[n.RUN, *info]].merge(pd.DataFrame(cols), on=n.RUN, how="right")
    else:
        front = {n.RUN: cols.pop(n.RUN)}
        for c in info:
            front[c] = runs[c].iloc[rows].reset_index(drop=True)
        out = pd.DataFrame({**front, **cols})
    if n.SCENARIO in out.columns:
        out.insert(out.columns.get_loc(n.SCENARIO) + 1, n.FAMILY, out[n.SCENARIO].map(family))
    return out


# ---- across runs ---------------------------------------------------------------------------------------
def _group_keys(table: pd.DataFrame, runs: pd.DataFrame | None) -> pd.DataFrame:
    """Attach planner and family to a table keyed by run (from ``runs`` unless already there)."""
    t = table
    if n.PLANNER not in t.columns or n.FAMILY not in t.columns:
        if runs is None:
            raise ValueError("grouping by planner and family needs the runs table")
        info = runs[[n.RUN, n.PLANNER, n.SCENARIO]].copy()
        info[n.FAMILY] = info[n.SCENARIO].map(family)
        t = t.drop(columns=[c for c in (n.PLANNER, n.FAMILY, n.SCENARIO) if c in t.columns])
        t = t.merge(info, on=n.RUN, how="left")
    return t


def conflict_counts(conflicts: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """Conflict events by type per planner and scenario family (plus the number of runs in each group)."""
    r = _group_keys(runs[[n.RUN]], runs)
    n_runs = r.groupby([n.PLANNER, n.FAMILY]).size().rename(n.RUNS).reset_index()
    if conflicts.empty:
        wide = n_runs.copy()
    else:
        c = _group_keys(conflicts[[n.RUN, n.TYPE]], runs)
        counts = c.groupby([n.PLANNER, n.FAMILY, n.TYPE]).size().rename("count").reset_index()
        wide = n_runs.merge(
            _conflict_wide(counts, [n.PLANNER, n.FAMILY]), on=[n.PLANNER, n.FAMILY], how="left"
        )
    for col in [*n.CONFLICT_COLS, n.CONFLICTS]:
        wide[col] = wide[col].fillna(0).astype(np.int64) if col in wide.columns else 0
    return wide.sort_values([n.PLANNER, n.FAMILY]).reset_index(drop=True)


def success_vs_robots(run_table: pd.DataFrame, runs: pd.DataFrame | None = None) -> pd.DataFrame:
    """Success rate per planner and number of robots: runs, successes, success_rate."""
    t = run_table if n.PLANNER in run_table.columns else _group_keys(run_table, runs)
    g = t.groupby([n.PLANNER, n.ROBOTS])[n.SUCCESS]
    out = pd.DataFrame({n.RUNS: g.size(), n.SUCCESSES: g.sum().astype(np.int64)})
    out[n.SUCCESS_RATE] = out[n.SUCCESSES] / out[n.RUNS]
    return out.reset_index().sort_values([n.PLANNER, n.ROBOTS]).reset_index(drop=True)


def deviation_distribution(robot_table: pd.DataFrame, runs: pd.DataFrame | None = None) -> pd.DataFrame:
    """Distribution of deviation and deviation_vs_solo per planner and family (robots that reached)."""
    t = _group_keys(robot_table, runs)
    t = t[t[n.REACHED].astype(bool)]
    rows = []
    for metric in (n.DEVIATION, n.DEVIATION_VS_SOLO):
        d = t.groupby([n.PLANNER, n.FAMILY])[metric].describe()
        d.insert(0, "metric", metric)
        rows.append(d.reset_index())
    return pd.concat(rows, ignore_index=True)
