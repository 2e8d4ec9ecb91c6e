"""The MAPF community's run metrics: ISR, CSR and the lower bounds of SoC and makespan (docs/analysis.md).

* ``isr`` (individual success rate): the share of the run's robots on their goal at the end;
* ``csr`` (complete success rate): 1 if every robot is on its goal at the end, else 0 (its mean over runs,
  in ``success_vs_robots``, is the share of runs that reached all goals); unlike ``success`` it does not
  look at collisions;
* ``soc_lb`` / ``makespan_lb``: the sum / max over robots of the fewest steps from start to goal alone on
  the run's true map and move graph (its connectivity and corner cutting; each move takes one step, so
  the cost model does not change it), by a breadth-first search of our own (not the planner's);
* ``soc_ratio`` = ``sum_of_costs / soc_lb``, ``makespan_ratio`` = ``makespan / makespan_lb`` (>= 1; 1 is
  optimal; empty when the run did not reach all goals or the bound is 0).

The bounds need the map and each robot's start and goal (``run_metrics(..., maps=, robots=)``); without
them their columns are left out. A robot whose goal it cannot reach leaves its run's bounds empty.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from mrd.analysis import names as n
from mrd.analysis.field_cache import FieldCache
from mrd.analysis.metrics import field_settings, settings_map
from mrd.analysis.per_run import RunInputs, _maybe, run_metric

from mrd.moves import MoveModel
from mrd.settings import Connectivity

STEP_FIELD_CACHE_BYTES = 64 << 20
"""Step-distance fields kept across runs (least recently used out), like the distance-field cache."""
_StepKey = tuple[bytes, int, int, tuple[int, int], bool, int]
_step_fields: FieldCache[_StepKey, npt.NDArray[np.int64]] = FieldCache(STEP_FIELD_CACHE_BYTES)


def step_field(
    blocked: npt.NDArray[np.bool_], goal: tuple[int, int], corner_cutting: bool, connectivity: Connectivity
) -> npt.NDArray[np.int64]:
    """Fewest moves from every cell to ``goal`` (``[y, x]``; -1 where it cannot be reached), by a
    level-by-level breadth-first search from the goal (moves are symmetric: a move and its reverse need
    the same cells free)."""
    mask = np.ascontiguousarray(blocked, dtype=bool)
    h, w = mask.shape
    key = (mask.tobytes(), h, w, (int(goal[0]), int(goal[1])), bool(corner_cutting), connectivity)
    return _step_fields.get(key, len(key[0]), lambda: _bfs(mask, key[3], bool(corner_cutting), connectivity))


def _bfs(
    blocked: npt.NDArray[np.bool_], goal: tuple[int, int], corner_cutting: bool, connectivity: Connectivity
) -> npt.NDArray[np.int64]:
    h, w = blocked.shape
    pw = w + 2
    free = np.zeros((h + 2, pw), dtype=bool)
    free[1:-1, 1:-1] = ~blocked
    flat = free.ravel()
    dist = np.full(flat.size, -1, dtype=np.int64)
    gx, gy = goal
    if 0 <= gx < w and 0 <= gy < h and not blocked[gy, gx]:
        table = MoveModel("unit", corner_cutting=corner_cutting, connectivity=connectivity).table(pw)
        cols = (table.offsets.tolist(), table.corner_a.tolist(), table.corner_b.tolist())
        moves = list(zip(*cols, strict=True))
        frontier = np.array([(gy + 1) * pw + gx + 1], dtype=np.int64)
        dist[frontier] = 0
        level = 0
        while frontier.size:
            level += 1
            reached = []
            for off, side_a, side_b in moves:
                ok = flat[frontier + off]
                if side_a:
                    ok &= flat[frontier + side_a] & flat[frontier + side_b]
                reached.append(frontier[ok] + off)
            nxt = np.unique(np.concatenate(reached))
            frontier = nxt[dist[nxt] < 0]
            dist[frontier] = level
    out = dist.reshape(h + 2, pw)[1:-1, 1:-1].copy()
    out.setflags(write=False)
    return out


@run_metric
def success_rates(x: RunInputs) -> dict[str, Any]:
    """isr: robots on their goal at the end / robots; csr: 1.0 if all of them are, else 0.0."""
    reached = x.robot_table[n.REACHED].to_numpy(dtype=bool)
    codes = x.codes(x.robot_table[n.RUN])
    home = np.bincount(codes, weights=reached, minlength=x.k)
    total = x.tally(codes)
    return {n.ISR: home / np.maximum(total, 1), n.CSR: x.reached_all.astype(np.float64)}


def _solo_steps(x: RunInputs) -> npt.NDArray[np.int64] | None:
    """Each robot row's fewest moves alone (-2 where its run has no map), in ``x.robots``' order."""
    robots, maps = x.robots, x.maps
    if robots is None or maps is None or robots.empty or n.START_X not in robots.columns:
        return None
    per_run = settings_map(x.runs)
    cols = [robots[c].to_numpy(dtype=np.int64) for c in (n.START_X, n.START_Y, n.GOAL_X, n.GOAL_Y)]
    out = np.full(len(robots), -2, dtype=np.int64)
    blocked: dict[str, npt.NDArray[np.bool_] | None] = {}
    for i, (run_key, sx, sy, gx, gy) in enumerate(zip(robots[n.RUN].tolist(), *cols, strict=True)):
        run = str(run_key)
        if run not in blocked:
            blocked[run] = np.asarray(maps[run]) != 0 if run in maps else None
        mask = blocked[run]
        if mask is None:
            continue
        cc, conn = field_settings(per_run.get(run))
        field = step_field(mask, (int(gx), int(gy)), cc, 4 if conn == 4 else 8)
        h, w = field.shape
        out[i] = field[sy, sx] if 0 <= sx < w and 0 <= sy < h else -1
    return out


@run_metric
def lower_bounds(x: RunInputs) -> dict[str, Any]:
    """soc_lb, makespan_lb (fewest solo steps summed / maxed per run) and soc_ratio, makespan_ratio."""
    solo = _solo_steps(x)
    if solo is None:
        return {}
    assert x.robots is not None  # _solo_steps returns None without it
    codes = x.codes(x.robots[n.RUN])
    mine = codes >= 0
    codes, solo = codes[mine], solo[mine]
    soc = np.zeros(x.k, dtype=np.int64)
    np.add.at(soc, codes, np.maximum(solo, 0))
    worst = np.zeros(x.k, dtype=np.int64)
    np.maximum.at(worst, codes, solo)
    missing = np.zeros(x.k, dtype=bool)
    np.logical_or.at(missing, codes, solo < 0)
    known = ~missing & (x.tally(codes) == x.tally(x.codes(x.robot_table[n.RUN])))
    soc_lb, makespan_lb = _maybe(soc, known), _maybe(worst, known)
    return {
        n.SOC_LB: soc_lb,
        n.MAKESPAN_LB: makespan_lb,
        n.SOC_RATIO: _ratio(x.columns[n.SUM_OF_COSTS], soc_lb),
        n.MAKESPAN_RATIO: _ratio(x.columns[n.MAKESPAN], makespan_lb),
    }


def _ratio(value: Any, bound: Any) -> npt.NDArray[np.float64]:
    v = pd.array(value, dtype="Int64").to_numpy(dtype=np.float64, na_value=np.nan)
    b = pd.array(bound, dtype="Int64").to_numpy(dtype=np.float64, na_value=np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b > 0, v / np.where(b > 0, b, 1.0), np.nan)
