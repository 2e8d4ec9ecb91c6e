"""Deadlock detectors over recorded positions: stalls, livelocks, and the paper's revisit definition.

Three different questions, reported separately (kind ``stall``, ``livelock``, ``revisit``), because each
alone misleads: the paper's definition (section 2.2, "p_j1 = p_j2 = ... = p_jn, n > 1") literally flags
every wait, a stall detector misses robots that shuffle back and forth, and a cycle detector misses robots
that simply stand still. Definitions and defaults are in docs/analysis.md; in short:

* **stall**: a robot not at its goal makes ``k`` (default 10) consecutive moves none of which brings it
  strictly closer to its goal than the best distance it had reached so far. Distance is octile by default
  (``chebyshev`` or ``geodesic``, the true-map shortest path, on request). One report per episode: the
  step of the first non-progressing move (the move at step t goes p_t -> p_{t+1}) and its length.
* **livelock**: the joint configuration of a set of robots repeats with a period P >= 2 (2..``max_period``,
  default 8): for a robot, p_{s+P} = p_s for every s of a window whose first configuration recurs at least
  ``min_repeats`` (default 2) times, and the robot actually moves inside it. Periods are tried from 2 up;
  a longer period is only looked for on the steps outside the windows already found (where it must
  qualify by itself), so a long cycle that starts right after a short one is reported too. Robots whose
  windows overlap in time form one episode, reported once with its first step, the period of the joint
  configuration (lcm of the members' periods) and the robots.
* **revisit**: the paper's definition made usable: a robot visits the same vertex at >= ``min_visits``
  (default 3) separate times (a visit is a maximal run of consecutive steps on the cell, so waiting is one
  visit). Reported once per (robot, vertex) at the step its ``min_visits``-th visit begins, with the total
  number of visits.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Collection, Mapping
from typing import Literal

import numpy as np
import numpy.typing as npt
import pandas as pd
from mrd.analysis import names as n
from mrd.analysis.metrics import (
    distance_field,
    field_settings,
    group_starts,
    settings_map,
    sorted_steps,
    steps_with_goals,
)

# The detector defaults (defined in the pandas-free names module, so that the CLI can show them in its
# --help without importing pandas); re-exported here, where they belong.
from mrd.analysis.names import DEFAULT_K as DEFAULT_K
from mrd.analysis.names import DEFAULT_MAX_PERIOD as DEFAULT_MAX_PERIOD
from mrd.analysis.names import DEFAULT_MIN_REPEATS as DEFAULT_MIN_REPEATS
from mrd.analysis.names import DEFAULT_MIN_VISITS as DEFAULT_MIN_VISITS

from mrd.moves import MoveModel

Distance = Literal["octile", "chebyshev", "geodesic"]
_EPS = 1e-9
COLUMNS = [
    n.RUN, n.KIND, n.STEP, n.ROBOTS_INVOLVED, n.PERIOD, n.DURATION, n.CELL_X, n.CELL_Y, n.VISITS, n.RESOLVED,
]  # fmt: skip


def episodes_frame(rows: list[dict[str, object]]) -> pd.DataFrame:
    """The deadlock-episode table (``COLUMNS``, nullable integer dtypes) of ``rows``; empty when none."""
    if not rows:
        return _empty_frame().copy()
    return _typed(pd.DataFrame(rows, columns=COLUMNS))


def _typed(df: pd.DataFrame) -> pd.DataFrame:
    for c in (n.STEP, n.PERIOD, n.DURATION, n.CELL_X, n.CELL_Y, n.VISITS):
        df[c] = df[c].astype("Int64")
    return df


@functools.cache
def _empty_frame() -> pd.DataFrame:
    """No episodes (most detector calls on one run): built once, handed out as copies."""
    return _typed(pd.DataFrame([], columns=COLUMNS))


def _distances(
    s: pd.DataFrame,
    distance: Distance,
    maps: Mapping[str, npt.NDArray[np.uint8]] | None,
    runs: pd.DataFrame | None,
) -> npt.NDArray[np.float64]:
    dx = s[n.GOAL_X].to_numpy(np.int64) - s[n.X].to_numpy(np.int64)
    dy = s[n.GOAL_Y].to_numpy(np.int64) - s[n.Y].to_numpy(np.int64)
    if distance in ("chebyshev", "octile"):  # the move model's own free-space distances
        return MoveModel(cost="unit" if distance == "chebyshev" else "octile").distances(dx, dy)
    if distance != "geodesic":
        raise ValueError(f"distance must be octile, chebyshev or geodesic, not {distance!r}")
    if maps is None:
        raise ValueError("geodesic distances need the maps")
    d = np.empty(len(s))
    per_run = settings_map(runs)
    for (run, gx, gy), idx in s.groupby([n.RUN, n.GOAL_X, n.GOAL_Y], sort=False).indices.items():
        cc, conn = field_settings(per_run.get(str(run)))
        field = distance_field(maps[str(run)], (int(gx), int(gy)), cc, conn)
        d[idx] = field[s[n.Y].to_numpy(np.int64)[idx], s[n.X].to_numpy(np.int64)[idx]]
    return d


def stalls(
    steps: pd.DataFrame,
    robots: pd.DataFrame,
    k: int = DEFAULT_K,
    distance: Distance = "octile",
    maps: Mapping[str, npt.NDArray[np.uint8]] | None = None,
    runs: pd.DataFrame | None = None,
    *,
    final_for: Collection[tuple[str, int]] = (),
) -> pd.DataFrame:
    """Stall episodes: >= k consecutive moves from off-goal cells without a new best distance to the goal.

    For the robots in ``final_for`` (``(run, robot index)``) also the episode, however short, that lasts
    to the end of the run with the robot off its goal: ``detect`` asks for it for robots that never
    arrived and are in no other episode (a planner that gave up after one step leaves them stuck)."""
    return stalls_in(steps_with_goals(steps, robots), k, distance, maps, runs, final_for=final_for)


def stalls_in(
    s: pd.DataFrame,
    k: int = DEFAULT_K,
    distance: Distance = "octile",
    maps: Mapping[str, npt.NDArray[np.uint8]] | None = None,
    runs: pd.DataFrame | None = None,
    *,
    final_for: Collection[tuple[str, int]] = (),
) -> pd.DataFrame:
    """``stalls`` of the steps with goals (``RunTables.steps_with_goals``)."""
    if k < 1:
        raise ValueError(f"k must be at least 1, got {k}")
    if s.empty:
        return episodes_frame([])
    first = group_starts(s)
    last = np.r_[first[1:], True]
    d = _distances(s, distance, maps, runs)
    gid = np.cumsum(first) - 1
    best = pd.Series(d).groupby(gid).cummin().to_numpy()
    at_goal = (s[n.X].to_numpy() == s[n.GOAL_X].to_numpy()) & (s[n.Y].to_numpy() == s[n.GOAL_Y].to_numpy())
    nxt = np.r_[d[1:], np.inf]
    # row i stands for the move at step t_i: p_t -> p_{t+1}; the last row of a robot has no move
    stuck = ~last & ~at_goal & ~(nxt < best - _EPS)
    begins = stuck & ~np.r_[False, stuck[:-1]]
    run_id = np.cumsum(begins) - 1
    rows: list[dict[str, object]] = []
    if stuck.any():
        lengths = np.bincount(run_id[stuck])
        starts = np.flatnonzero(begins)
        wanted = set(final_for)
        for b, length in zip(starts.tolist(), lengths.tolist(), strict=True):
            after = b + length  # the robot's row after the episode: its last row if the episode lasts
            final = bool(last[after] and not at_goal[after])
            if length >= k or (final and (str(s[n.RUN].iat[b]), int(s[n.ROBOT].iat[b])) in wanted):
                rows.append(
                    {
                        n.RUN: s[n.RUN].iat[b],
                        n.KIND: n.STALL,
                        n.STEP: int(s[n.STEP].iat[b]),
                        n.ROBOTS_INVOLVED: (int(s[n.ROBOT].iat[b]),),
                        n.DURATION: int(length),
                        n.CELL_X: int(s[n.X].iat[b]),
                        n.CELL_Y: int(s[n.Y].iat[b]),
                    }
                )
    return episodes_frame(rows)


def _runs_of(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, end inclusive) of the maximal runs of True."""
    if not mask.any():
        return []
    padded = np.concatenate(([False], mask, [False]))
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _all_cycles(
    xy: npt.NDArray[np.int64], group: npt.NDArray[np.int64], max_period: int, min_repeats: int
) -> list[tuple[int, int, int]]:
    """The windows in which robots' positions cycle, every robot at once: (period, first row, last row)
    over the rows of a sorted steps table, ``group`` numbering its (run, robot) groups.

    Periods are tried from 2 up. Steps inside a window already found (for a shorter period) are set aside:
    for period p only the s with s .. s + p all outside such windows count, and what is left must qualify
    by itself. A window for p that merely restates a shorter cycle (a multiple of its period) is thus not
    reported again, while a cycle that goes on beyond it is, from the first step after it (the windows
    are exactly those ``tests/reference_metrics.robot_cycles_reference`` finds robot by robot).

    Each period is one vectorised pass over all rows. Runs of ``p_{s+P} = p_s`` that cannot hold a window
    (too short for ``min_repeats``, or the robot never moves in them) are dropped before the per-run loop,
    which thus only sees real cycles; since a robot's rows are contiguous and runs never cross robots,
    marking rows as covered works on one array for everyone.
    """
    n_rows = len(xy)
    found: list[tuple[int, int, int]] = []
    covered = np.zeros(n_rows, dtype=bool)
    moved = np.zeros(n_rows, dtype=np.int64)
    moved[1:] = np.any(xy[1:] != xy[:-1], axis=1)
    moves = np.cumsum(moved)  # moves[j] - moves[i]: changes of position between rows i and j
    for p in range(2, max_period + 1):
        if n_rows <= p:
            break
        eq = np.all(xy[p:] == xy[:-p], axis=1) & (group[p:] == group[:-p])
        if not eq.any():
            continue
        edges = np.flatnonzero(np.diff(np.concatenate(([False], eq, [False])).astype(np.int8)))
        first, last = edges[::2], edges[1::2] - 1
        need = (min_repeats - 1) * p + 1
        keep = (last - first + 1 >= need) & (moves[last + p] - moves[first] > 0)
        for a0, b0 in zip(first[keep].tolist(), last[keep].tolist(), strict=True):
            window = covered[a0 : b0 + p + 1]
            if window.any():  # s in a0 .. b0 is usable only when none of s .. s + p is covered yet
                hits = np.convolve(window, np.ones(p + 1, dtype=np.int64), mode="valid")
                parts = [(a + a0, b + a0) for a, b in _runs_of(hits == 0)]
            else:
                parts = [(a0, b0)]
            for a, b in parts:
                if b - a + 1 < need:
                    continue
                if np.all(xy[a : a + p] == xy[a]):
                    continue  # constant: waiting, not cycling
                found.append((p, a, b + p))
                covered[a : b + p + 1] = True
    return found


Segment = tuple[int, int, int, int]
"""(first step, last step, period, robot) of one robot's cycling window."""


def _overlapping(segs: list[Segment]) -> list[list[Segment]]:
    """Group segments sorted by first step into episodes of windows that overlap in time."""
    episodes: list[list[Segment]] = []
    end = -1
    for seg in segs:
        if not episodes or seg[0] > end:
            episodes.append([seg])
            end = seg[1]
        else:
            episodes[-1].append(seg)
            end = max(end, seg[1])
    return episodes


def livelocks(
    steps: pd.DataFrame, max_period: int = DEFAULT_MAX_PERIOD, min_repeats: int = DEFAULT_MIN_REPEATS
) -> pd.DataFrame:
    """Livelock episodes: robots whose positions cycle with period >= 2 during overlapping windows."""
    return livelocks_in(sorted_steps(steps), max_period, min_repeats)


def livelocks_in(
    s: pd.DataFrame, max_period: int = DEFAULT_MAX_PERIOD, min_repeats: int = DEFAULT_MIN_REPEATS
) -> pd.DataFrame:
    """``livelocks`` of sorted steps (``RunTables.sorted_steps`` or any view of it)."""
    if min_repeats < 1 or max_period < 2:
        raise ValueError("livelock detection needs min_repeats >= 1 and max_period >= 2")
    rows: list[dict[str, object]] = []
    if s.empty:
        return episodes_frame(rows)
    first = group_starts(s)
    group = np.cumsum(first) - 1
    starts = np.flatnonzero(first)
    xy = s[[n.X, n.Y]].to_numpy(np.int64)
    per_group: dict[int, list[tuple[int, int, int]]] = {}
    for p, a, b in _all_cycles(xy, group, max_period, min_repeats):
        g = int(group[a])
        per_group.setdefault(g, []).append((p, a - int(starts[g]), b - int(starts[g])))
    robot_of, run_of = s[n.ROBOT].to_numpy()[starts], s[n.RUN].to_numpy()[starts]
    per_run: dict[object, list[Segment]] = {}
    for g in sorted(per_group):  # runs in the order of their first cycling robot, as robot by robot
        robot = int(robot_of[g])
        for p, t0, t1 in per_group[g]:
            per_run.setdefault(run_of[g], []).append((t0, t1, p, robot))
    for run, segs in per_run.items():
        for ep in _overlapping(sorted(segs)):
            t0 = min(e[0] for e in ep)
            rows.append(
                {
                    n.RUN: run,
                    n.KIND: n.LIVELOCK,
                    n.STEP: t0,
                    n.ROBOTS_INVOLVED: tuple(sorted({e[3] for e in ep})),
                    n.PERIOD: math.lcm(*(e[2] for e in ep)),
                    n.DURATION: max(e[1] for e in ep) - t0,
                }
            )
    return episodes_frame(rows)


def revisits(steps: pd.DataFrame, min_visits: int = DEFAULT_MIN_VISITS) -> pd.DataFrame:
    """The paper's deadlock: a robot on the same vertex at >= min_visits separate (non-consecutive) times."""
    return revisits_in(sorted_steps(steps), min_visits)


def revisits_in(s: pd.DataFrame, min_visits: int = DEFAULT_MIN_VISITS) -> pd.DataFrame:
    """``revisits`` of sorted steps (``RunTables.sorted_steps`` or any view of it)."""
    if min_visits < 2:
        raise ValueError(f"min_visits must be at least 2, got {min_visits}")
    if s.empty:
        return episodes_frame([])
    first = group_starts(s)
    x, y = s[n.X].to_numpy(np.int64), s[n.Y].to_numpy(np.int64)
    arrives = first.copy()
    arrives[1:] |= (x[1:] != x[:-1]) | (y[1:] != y[:-1])
    at = np.flatnonzero(arrives)  # the rows where a robot arrives on a cell (its start counts)
    # one integer per (run, robot, cell): the robot's group number, then the cell
    xs, ys = x[at] - x[at].min(), y[at] - y[at].min()
    w, h = int(xs.max()) + 1, int(ys.max()) + 1
    key = ((np.cumsum(first) - 1)[at] * h + ys) * w + xs
    order = np.argsort(key, kind="stable")  # equal keys keep table (= step) order
    sk = key[order]
    starts = np.flatnonzero(np.r_[True, sk[1:] != sk[:-1]])
    sizes = np.diff(np.r_[starts, len(sk)])
    nth = np.empty(len(at), dtype=np.int64)
    nth[order] = np.arange(len(sk)) - np.repeat(starts, sizes)  # earlier arrivals on the same cell
    total = np.empty(len(at), dtype=np.int64)
    total[order] = np.repeat(sizes, sizes)
    hit = np.flatnonzero(nth == min_visits - 1)  # in table order
    run, robot, step = s[n.RUN].to_numpy(), s[n.ROBOT].to_numpy(np.int64), s[n.STEP].to_numpy(np.int64)
    rows = [
        {
            n.RUN: run[at[i]],
            n.KIND: n.REVISIT,
            n.STEP: int(step[at[i]]),
            n.ROBOTS_INVOLVED: (int(robot[at[i]]),),
            n.CELL_X: int(x[at[i]]),
            n.CELL_Y: int(y[at[i]]),
            n.VISITS: int(total[i]),
        }
        for i in hit.tolist()
    ]
    return episodes_frame(rows)


def _unreached(s: pd.DataFrame) -> list[tuple[str, int]]:
    """(run, robot index) of the robots not on their goals at the end of their runs (steps with goals)."""
    if s.empty:
        return []
    lasts = np.r_[np.flatnonzero(group_starts(s))[1:] - 1, len(s) - 1]
    off = (s[n.X].to_numpy()[lasts] != s[n.GOAL_X].to_numpy()[lasts]) | (
        s[n.Y].to_numpy()[lasts] != s[n.GOAL_Y].to_numpy()[lasts]
    )
    run, robot = s[n.RUN].to_numpy()[lasts], s[n.ROBOT].to_numpy()[lasts]
    return [(str(r), int(x)) for r, x in zip(run[off], robot[off], strict=True)]


def _resolved(episodes: pd.DataFrame, unreached: set[tuple[str, int]]) -> list[bool]:
    """Per episode: is every robot involved at its goal at the end of its run (none is ``unreached``)."""
    return [
        not any((str(run), int(r)) in unreached for r in involved)
        for run, involved in zip(episodes[n.RUN], episodes[n.ROBOTS_INVOLVED], strict=True)
    ]


def detect(
    steps: pd.DataFrame,
    robots: pd.DataFrame,
    *,
    k: int = DEFAULT_K,
    distance: Distance = "octile",
    max_period: int = DEFAULT_MAX_PERIOD,
    min_repeats: int = DEFAULT_MIN_REPEATS,
    min_visits: int = DEFAULT_MIN_VISITS,
    maps: Mapping[str, npt.NDArray[np.uint8]] | None = None,
    runs: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """All three detectors, one table sorted by run, step, kind."""
    return detect_in(
        steps_with_goals(steps, robots), k=k, distance=distance, max_period=max_period,
        min_repeats=min_repeats, min_visits=min_visits, maps=maps, runs=runs,
    )  # fmt: skip


def detect_in(
    s: pd.DataFrame,
    *,
    k: int = DEFAULT_K,
    distance: Distance = "octile",
    max_period: int = DEFAULT_MAX_PERIOD,
    min_repeats: int = DEFAULT_MIN_REPEATS,
    min_visits: int = DEFAULT_MIN_VISITS,
    maps: Mapping[str, npt.NDArray[np.uint8]] | None = None,
    runs: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """``detect`` of the steps with goals (``RunTables.steps_with_goals``)."""
    parts = [
        stalls_in(s, k=k, distance=distance, maps=maps, runs=runs),
        livelocks_in(s, max_period=max_period, min_repeats=min_repeats),
        revisits_in(s, min_visits=min_visits),
    ]
    parts = [p for p in parts if not p.empty]
    # a robot that never arrived but is in no episode (its run ended before any detector could see it
    # stuck, e.g. the planner gave up): its last moves without progress, however few, are its stall
    covered = {(str(r), int(x)) for p in parts for r, xs in zip(p[n.RUN], p[n.ROBOTS_INVOLVED], strict=True)
               for x in xs}  # fmt: skip
    unreached = set(_unreached(s))
    missing = sorted(unreached - covered)
    if missing:  # k beyond any run's length: only the final episodes of the missing robots
        parts.append(stalls_in(s, k=2**62, distance=distance, maps=maps, runs=runs, final_for=missing))
        parts = [p for p in parts if not p.empty]
    if not parts:
        return episodes_frame([])
    out = pd.concat(parts, ignore_index=True)
    out[n.RESOLVED] = _resolved(out, unreached)
    order = {kind: i for i, kind in enumerate(n.DEADLOCK_KINDS)}
    out["_k"] = out[n.KIND].map(order)
    return out.sort_values([n.RUN, n.STEP, "_k"], kind="stable").drop(columns="_k").reset_index(drop=True)
