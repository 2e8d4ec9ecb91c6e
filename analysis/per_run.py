"""Run-level metrics (one row per run) and the summaries across runs (definitions: docs/analysis.md).

Each run metric is a small function registered with ``@run_metric`` next to its definition; ``run_metrics``
calls them in registration order (that order is the table's column order) over one ``RunInputs``.
Per-run sums and counts are taken with numpy over run codes (``mrd batch`` calls this once per run, where
pandas' group-bys and merges cost 10x the arithmetic); ``tests/reference_metrics.py`` keeps the plain
group-by version, and a test checks the two give the same table.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from mrd.analysis import names as n
from mrd.analysis.metrics import MapTable, _conflict_wide, family, violations

from mrd.events import CONFLICT_KINDS
from mrd.validate import COLLISION_KINDS, VIOLATION_KINDS


@dataclass(frozen=True, eq=False)
class RunInputs:
    """What run metrics are computed from: the robot table (its runs, in order, are the rows), the steps
    and the optional event tables, plus the run codes every metric counts over; ``columns`` holds the
    columns of the metrics registered before (a metric may build on them)."""

    robot_table: pd.DataFrame
    steps: pd.DataFrame
    conflicts: pd.DataFrame | None
    escapes: pd.DataFrame | None
    deadlocks: pd.DataFrame | None
    viol: pd.DataFrame | None
    runs: pd.DataFrame | None = None
    maps: MapTable | None = None
    robots: pd.DataFrame | None = None
    """The robots table (starts and goals), for the lower bounds (``mrd.analysis.community``)."""
    columns: dict[str, Any] = field(default_factory=dict)

    @functools.cached_property
    def keys(self) -> list[Any]:
        return list(pd.unique(self.robot_table[n.RUN]))

    @functools.cached_property
    def index(self) -> pd.Index:
        return pd.Index(self.keys)

    @property
    def k(self) -> int:
        return len(self.keys)

    def codes(self, values: pd.Series) -> npt.NDArray[np.intp]:
        """Each value's row (run) number, -1 for runs not in the robot table."""
        return np.asarray(self.index.get_indexer(values), dtype=np.intp)

    def count(self, values: pd.Series) -> npt.NDArray[np.int64]:
        """Occurrences of each run in ``values``."""
        c = self.codes(values)
        return self.tally(c[c >= 0])

    def tally(self, codes: npt.NDArray[np.intp]) -> npt.NDArray[np.int64]:
        """Occurrences of each run code in ``codes`` (all valid)."""
        return np.bincount(codes, minlength=self.k).astype(np.int64)

    @functools.cached_property
    def reached_all(self) -> npt.NDArray[np.bool_]:
        out = np.ones(self.k, dtype=bool)
        reached = self.robot_table[n.REACHED].to_numpy(dtype=bool)
        np.logical_and.at(out, self.codes(self.robot_table[n.RUN]), reached)
        return out

    @functools.cached_property
    def violation_counts(self) -> dict[str, npt.NDArray[np.int64]] | None:
        """Validator violations per kind and run (None without a validator verdict)."""
        if self.viol is None:
            return None
        vc = self.codes(self.viol[n.RUN])
        kinds = self.viol[n.KIND].to_numpy()
        return {
            n.collision_col(kind): self.tally(vc[(kinds == kind) & (vc >= 0)]) for kind in VIOLATION_KINDS
        }


RunMetric = Callable[[RunInputs], dict[str, Any]]
REGISTERED_METRICS: list[RunMetric] = []
"""The run metrics in column order: each maps ``RunInputs`` to its columns (none when its input is
missing)."""


def run_metric(fn: RunMetric) -> RunMetric:
    """Register a run metric (its columns follow those of the metrics registered before it)."""
    REGISTERED_METRICS.append(fn)
    return fn


def _maybe(values: npt.NDArray[np.int64], present: npt.NDArray[np.bool_]) -> pd.api.extensions.ExtensionArray:
    """Nullable integers: NA where not ``present``."""
    arr = pd.array(np.where(present, values, 0), dtype="Int64")
    arr[~present] = pd.NA
    return arr


@run_metric
def robots(x: RunInputs) -> dict[str, Any]:
    """robots: the number of robots of the run."""
    return {n.ROBOTS: x.tally(x.codes(x.robot_table[n.RUN]))}


@run_metric
def success(x: RunInputs) -> dict[str, Any]:
    """success: every robot on its goal at the end and the validator found no collision (NA without the
    map: there is no verdict, and none is assumed)."""
    counts = x.violation_counts
    if counts is None:
        return {n.SUCCESS: pd.array([pd.NA] * x.k, dtype="boolean")}
    clean = sum(counts[c] for c in n.COLLISION_COLS) == 0
    return {n.SUCCESS: x.reached_all & clean}


@run_metric
def arrivals(x: RunInputs) -> dict[str, Any]:
    """reached_all, sum_of_lengths, steps_taken, makespan (last arrival) and sum_of_costs (sum of arrival
    steps), the last two only when every robot arrived."""
    r = x.robot_table
    g = x.codes(r[n.RUN])
    arrival = r[n.ARRIVAL_STEP].to_numpy(dtype=np.float64, na_value=np.nan)
    known = ~np.isnan(arrival)
    last_arrival = np.full(x.k, -1, dtype=np.int64)
    np.maximum.at(last_arrival, g[known], arrival[known].astype(np.int64))
    soc = np.zeros(x.k, dtype=np.int64)
    np.add.at(soc, g[known], arrival[known].astype(np.int64))
    # pandas' group-by sum (its own compensated summation), so that the sums stay bit for bit as before
    lengths = r.groupby(n.RUN, sort=False)[n.LENGTH].sum().reindex(x.keys).to_numpy(dtype=np.float64)
    last_step = np.full(x.k, -1, dtype=np.int64)
    sc = x.codes(x.steps[n.RUN])
    np.maximum.at(last_step, sc[sc >= 0], x.steps[n.STEP].to_numpy(dtype=np.int64)[sc >= 0])
    everyone = x.reached_all & (last_arrival >= 0)
    return {
        n.REACHED_ALL: x.reached_all,
        n.SUM_OF_LENGTHS: lengths,
        n.STEPS_TAKEN: _maybe(last_step, last_step >= 0),
        n.MAKESPAN: _maybe(last_arrival, everyone),
        n.SUM_OF_COSTS: _maybe(soc, everyone),
    }


@run_metric
def collisions(x: RunInputs) -> dict[str, Any]:
    """collisions_<kind> per validator kind and collisions (the robot-robot kinds), with a verdict only."""
    counts = x.violation_counts
    if counts is None:
        return {}
    return {**counts, n.COLLISIONS: sum(counts[n.collision_col(c)] for c in COLLISION_KINDS)}


@run_metric
def conflicts(x: RunInputs) -> dict[str, Any]:
    """conflicts_<type> per known type (and any other type recorded) and conflicts, their total."""
    kinds: list[str] = list(CONFLICT_KINDS)
    zeros = np.zeros(x.k, dtype=np.int64)
    cols: dict[str, Any] = {}
    c = x.conflicts
    if c is not None and not c.empty:
        present = {str(t) for t in pd.unique(c[n.TYPE])}
        kinds += sorted(t for t in present if t not in CONFLICT_KINDS)  # the total counts all
        cc = x.codes(c[n.RUN])
        types = c[n.TYPE].astype(str).to_numpy()
        for kind in kinds:
            cols[n.conflict_col(kind)] = x.tally(cc[(types == kind) & (cc >= 0)])
    else:
        for kind in kinds:
            cols[n.conflict_col(kind)] = zeros
    cols[n.CONFLICTS] = sum((cols[n.conflict_col(t)] for t in kinds), zeros)
    return cols


@run_metric
def escapes(x: RunInputs) -> dict[str, Any]:
    """escapes: escape plans started."""
    e = x.escapes
    if e is None or e.empty:
        return {n.ESCAPES: np.zeros(x.k, dtype=np.int64)}
    return {n.ESCAPES: x.count(e[n.RUN][e[n.ACTION] == n.ESCAPE_START])}


@run_metric
def deadlock_counts(x: RunInputs) -> dict[str, Any]:
    """unresolved deadlock episodes, and stalls, livelocks, revisits (with the detectors' table only)."""
    d = x.deadlocks
    if d is None:
        return {}
    unresolved = ~d[n.RESOLVED].astype(bool) if not d.empty else d[n.RUN].isna()
    cols = {n.UNRESOLVED: x.count(d[n.RUN][unresolved])}
    for kind, col in ((n.STALL, n.STALLS), (n.LIVELOCK, n.LIVELOCKS), (n.REVISIT, n.REVISITS)):
        cols[col] = x.count(d[n.RUN][d[n.KIND] == kind])
    return cols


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
    robots: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """One row per run: success, makespan, sum_of_costs, sum_of_lengths, collisions, conflicts, deadlocks,
    isr, csr and the lower bounds (the registered ``REGISTERED_METRICS``), after the run's scenario,
    family, planner, seed and file.

    Collision columns need ``maps`` (or precomputed ``viol`` from ``violations``); without either they are
    left out rather than reported as a misleading zero. The lower bounds need ``maps`` and ``robots``.
    """
    if viol is None and maps is not None:
        viol = violations(steps, maps, runs)
    x = RunInputs(robot_table, steps, conflicts, escapes, deadlocks, viol, runs, maps, robots)
    cols = x.columns
    cols[n.RUN] = x.keys
    for metric in REGISTERED_METRICS:
        cols.update(metric(x))
    return _with_run_info(cols, x.keys, runs)


def _with_run_info(cols: dict[str, Any], keys: list[Any], runs: pd.DataFrame | None) -> pd.DataFrame:
    """The metric columns after the run's scenario, family, planner, seed and file (from ``runs``)."""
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


# the community's metrics (ISR, CSR, lower bounds) register after the ones above: their columns follow
from mrd.analysis import community as _community  # noqa: E402, F401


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
    """Success rate per planner and number of robots: runs, successes, success_rate, and the means of
    isr and csr."""
    t = run_table if n.PLANNER in run_table.columns else _group_keys(run_table, runs)
    groups = t.groupby([n.PLANNER, n.ROBOTS])
    g = groups[n.SUCCESS]
    out = pd.DataFrame({n.RUNS: g.size(), n.SUCCESSES: g.sum().astype(np.int64)})
    out[n.SUCCESS_RATE] = out[n.SUCCESSES] / out[n.RUNS]
    for col in (n.ISR, n.CSR):  # means over the group's runs
        if col in t.columns:
            out[col] = groups[col].mean()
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
