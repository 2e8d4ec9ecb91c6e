"""Reference implementations kept as oracles for the fast ones in ``mrd.analysis`` (tests only)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pandas as pd
from mrd.analysis import deadlocks as dl
from mrd.analysis import metrics as m
from mrd.analysis import names as n
from mrd.analysis.metrics import MapTable

from mrd.validate import COLLISION_KINDS, VIOLATION_KINDS


def run_metrics_reference(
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
    """``mrd.analysis.per_run.run_metrics`` as plain pandas group-bys and merges: the readable version,
    kept as the oracle of the numpy one (same table, bit for bit).

    Collision columns need ``maps`` (or precomputed ``viol`` from ``violations``); without either they are
    left out rather than reported as a misleading zero.
    """
    r = robot_table
    keys = list(pd.unique(r[n.RUN]))
    grouped = r.groupby(n.RUN, sort=False)
    out = pd.DataFrame(
        {
            n.ROBOTS: grouped.size(),
            n.SUCCESS: pd.NA,  # filled below from arrivals and the validator
            n.REACHED_ALL: grouped[n.REACHED].all(),
            "_makespan": grouped[n.ARRIVAL_STEP].max(),
            "_soc": grouped[n.ARRIVAL_STEP].sum(min_count=1),
            n.SUM_OF_LENGTHS: grouped[n.LENGTH].sum(),
        }
    ).reindex(keys)
    out[n.STEPS_TAKEN] = steps.groupby(n.RUN)[n.STEP].max().reindex(keys).astype("Int64")
    out[n.MAKESPAN] = out["_makespan"].astype("Int64").where(out[n.REACHED_ALL], pd.NA)
    out[n.SUM_OF_COSTS] = out["_soc"].astype("Int64").where(out[n.REACHED_ALL], pd.NA)
    out = out.drop(columns=["_makespan", "_soc"])
    out.index.name = n.RUN
    out = out.reset_index()

    if viol is None and maps is not None:
        viol = m.violations(steps, maps, runs)
    if viol is not None:
        out = out.merge(collision_counts(viol, keys), on=n.RUN, how="left")
        clean = out[list(n.COLLISION_COLS)].sum(axis=1) == 0
        out[n.SUCCESS] = (out[n.REACHED_ALL] & clean).astype(bool)
    else:  # without the map there is no validator verdict: success is unknown, not assumed
        out[n.SUCCESS] = pd.array([pd.NA] * len(out), dtype="boolean")

    if conflicts is not None and not conflicts.empty:
        counts = conflicts.groupby([n.RUN, n.TYPE]).size().rename("count").reset_index()
        out = out.merge(m._conflict_wide(counts, [n.RUN]), on=n.RUN, how="left")
    # every conflicts_<kind> column, also of kinds outside CONFLICT_KINDS: 0 in runs without them (the
    # version this replaced left NaN there, in a float column)
    extra = [c for c in out.columns if c.startswith("conflicts_") and c not in n.CONFLICT_COLS]
    for c in [*n.CONFLICT_COLS, *extra, n.CONFLICTS]:
        out[c] = out[c].fillna(0).astype(np.int64) if c in out.columns else 0

    started = 0
    if escapes is not None and not escapes.empty:
        per_run = escapes[escapes[n.ACTION] == n.ESCAPE_START].groupby(n.RUN).size()
        started = per_run.reindex(keys, fill_value=0).to_numpy().astype(np.int64)
    out[n.ESCAPES] = started

    if deadlocks is not None:
        open_ = deadlocks[~deadlocks[n.RESOLVED].astype(bool)] if not deadlocks.empty else deadlocks
        per_run = open_.groupby(n.RUN).size().reindex(keys, fill_value=0)
        out[n.UNRESOLVED] = per_run.to_numpy().astype(np.int64)

    for kind, col in ((n.STALL, n.STALLS), (n.LIVELOCK, n.LIVELOCKS), (n.REVISIT, n.REVISITS)):
        if deadlocks is None:
            continue
        per = deadlocks[deadlocks[n.KIND] == kind].groupby(n.RUN).size()
        out[col] = per.reindex(keys, fill_value=0).to_numpy().astype(np.int64)

    # the community's rates (mrd.analysis.community): a mean of reached, and reached_all as 0/1
    out[n.ISR] = grouped[n.REACHED].mean().reindex(keys).to_numpy(dtype=np.float64)
    out[n.CSR] = out[n.REACHED_ALL].astype(np.float64).to_numpy()

    if runs is not None:
        info = [c for c in (n.SCENARIO, n.PLANNER, n.SEED, n.FILE) if c in runs.columns]
        out = runs[[n.RUN, *info]].merge(out, on=n.RUN, how="right")
        if n.SCENARIO in out.columns:
            out.insert(out.columns.get_loc(n.SCENARIO) + 1, n.FAMILY, out[n.SCENARIO].map(m.family))
    return out


def revisits_reference(steps: pd.DataFrame, min_visits: int = dl.DEFAULT_MIN_VISITS) -> pd.DataFrame:
    """``mrd.analysis.deadlocks.revisits`` as pandas group-bys: the oracle of its numpy version."""
    if min_visits < 2:
        raise ValueError(f"min_visits must be at least 2, got {min_visits}")
    s = m.sorted_steps(steps)
    if s.empty:
        return dl.episodes_frame([])
    first = m.group_starts(s)
    x, y = s[n.X].to_numpy(), s[n.Y].to_numpy()
    arrives = first.copy()
    arrives[1:] |= (x[1:] != x[:-1]) | (y[1:] != y[:-1])
    v = s.loc[arrives, [n.RUN, n.ROBOT, n.STEP, n.X, n.Y]].copy()
    keys = [n.RUN, n.ROBOT, n.X, n.Y]
    v["_nth"] = v.groupby(keys, sort=False).cumcount()
    v["_total"] = v.groupby(keys, sort=False)[n.STEP].transform("size")
    hit = v[v["_nth"] == min_visits - 1]
    rows = [
        {
            n.RUN: r[n.RUN],
            n.KIND: n.REVISIT,
            n.STEP: int(r[n.STEP]),
            n.ROBOTS_INVOLVED: (int(r[n.ROBOT]),),
            n.CELL_X: int(r[n.X]),
            n.CELL_Y: int(r[n.Y]),
            n.VISITS: int(r["_total"]),
        }
        for r in hit.to_dict("records")
    ]
    return dl.episodes_frame(rows)


def collision_counts(viol: pd.DataFrame, run_keys: list[str]) -> pd.DataFrame:
    """Per run: collisions_<kind> for every validator kind (0 when absent) and collisions (robot-robot),
    as the group-by run metrics computed them."""
    counts = viol.groupby([n.RUN, n.KIND]).size().unstack(fill_value=0) if not viol.empty else pd.DataFrame()
    counts = (
        counts.reindex(index=run_keys, columns=list(VIOLATION_KINDS), fill_value=0).fillna(0).astype(np.int64)
    )
    counts.columns = [n.collision_col(k) for k in counts.columns]
    counts[n.COLLISIONS] = counts[[n.collision_col(k) for k in COLLISION_KINDS]].sum(axis=1)
    counts.index.name = n.RUN
    return counts.reset_index()


def robot_cycles_reference(
    xy: npt.NDArray[np.int64], max_period: int, min_repeats: int
) -> list[tuple[int, int, int]]:
    """(period, first step, last step) of the windows in which one robot's positions cycle: robot by
    robot, the oracle of ``mrd.analysis.deadlocks._all_cycles`` (all robots at once).

    Periods are tried from 2 up. Steps inside a window already found (for a shorter period) are set aside:
    for period p only the s with s .. s + p all outside such windows count, and what is left must qualify
    by itself. A window for p that merely restates a shorter cycle (a multiple of its period) is thus not
    reported again, while a cycle that goes on beyond it is, from the first step after it.
    """
    found: list[tuple[int, int, int]] = []
    covered = np.zeros(len(xy), dtype=bool)
    for p in range(2, max_period + 1):
        if len(xy) <= p:
            break
        eq = np.all(xy[p:] == xy[:-p], axis=1)
        for a0, b0 in dl._runs_of(eq):
            # s in a0 .. b0 is usable only when none of s .. s + p is covered yet
            hits = np.convolve(covered[a0 : b0 + p + 1], np.ones(p + 1, dtype=np.int64), mode="valid")
            for a, b in dl._runs_of(hits == 0):
                a, b = a + a0, b + a0
                if b - a + 1 < (min_repeats - 1) * p + 1:
                    continue
                if np.all(xy[a : a + p] == xy[a]):
                    continue  # constant: waiting, not cycling
                found.append((p, a, b + p))
                covered[a : b + p + 1] = True
    return found


def add_planner_reference(out: pd.DataFrame, planner: pd.DataFrame) -> pd.DataFrame:
    """``mrd.analysis.metrics._add_planner`` (replans, expansions, replan time per robot) as a pandas
    group-by and merge: the oracle of the numpy sums, for a non-empty planner table with expansions."""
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
