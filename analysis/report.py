"""Whole analyses of stored runs, and their tables for printing, JSON and side-by-side comparison.

``analyze`` turns loaded tables (one ``RunTables``) into metric tables (one vectorised pass over all runs,
every metric starting from the tables' cached views); ``analyze_files`` does load + analyze, loading in
worker processes only when they pay. Output formats are in ``mrd.analysis.output``, comparisons in
``mrd.analysis.compare`` (their names are re-exported here).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import pandas as pd
from mrd.analysis import deadlocks as dl
from mrd.analysis import metrics as m
from mrd.analysis import names as n
from mrd.analysis import per_run
from mrd.analysis.compare import compare as compare
from mrd.analysis.compare import compare_text as compare_text
from mrd.analysis.compare import select_planner as select_planner
from mrd.analysis.load import BATCH_SIZE, RecordingError, combine, find_recordings, iter_load
from mrd.analysis.output import COMPACT_COLS as COMPACT_COLS
from mrd.analysis.output import PER_ROBOT_LIMIT as PER_ROBOT_LIMIT
from mrd.analysis.output import ROBOT_JSON_COLS as ROBOT_JSON_COLS
from mrd.analysis.output import ROBOT_SUMMARY_COLS as ROBOT_SUMMARY_COLS
from mrd.analysis.output import RUN_SUMMARY_COLS as RUN_SUMMARY_COLS
from mrd.analysis.output import compact_table as compact_table
from mrd.analysis.output import natural_key as natural_key
from mrd.analysis.output import plain_value as plain_value
from mrd.analysis.output import shown_status as shown_status
from mrd.analysis.output import text_report as text_report
from mrd.analysis.output import to_json as to_json
from mrd.analysis.tables import RunTables


@dataclass(frozen=True)
class Options:
    """Detector settings (docs/analysis.md)."""

    k: int = dl.DEFAULT_K
    distance: dl.Distance = "octile"
    max_period: int = dl.DEFAULT_MAX_PERIOD
    min_repeats: int = dl.DEFAULT_MIN_REPEATS
    min_visits: int = dl.DEFAULT_MIN_VISITS


@dataclass
class Analysis:
    loaded: RunTables
    robot_table: pd.DataFrame
    run_table: pd.DataFrame
    deadlocks: pd.DataFrame
    violations: pd.DataFrame
    options: Options = field(default_factory=Options)

    @property
    def skipped(self) -> list[RecordingError]:
        return self.loaded.skipped

    def tables(self) -> dict[str, pd.DataFrame]:
        """Every table by name (what ``mrd analyze --out`` writes)."""
        lo = self.loaded
        viol = self.violations.copy()
        viol[n.ROBOTS_INVOLVED] = viol[n.ROBOTS_INVOLVED].map(list)
        viol[n.CELLS] = viol[n.CELLS].map(lambda cs: [list(c) for c in cs])
        dead = self.deadlocks.copy()
        dead[n.ROBOTS_INVOLVED] = dead[n.ROBOTS_INVOLVED].map(list)
        out = {
            "runs": lo.runs,
            "robots": lo.robots,
            "steps": lo.steps,
            "conflicts": lo.conflicts,
            "escapes": lo.escapes,
            "planner": lo.planner,
            "robot_metrics": self.robot_table,
            "run_metrics": self.run_table,
            "deadlocks": dead,
            "collisions": viol,
        }
        if not self.run_table.empty:
            out["success_vs_robots"] = per_run.success_vs_robots(self.run_table)
            out["conflicts_by_family"] = per_run.conflict_counts(lo.conflicts, lo.runs)
            out["deviation_distribution"] = per_run.deviation_distribution(self.robot_table, lo.runs)
        return out


def analyze(loaded: RunTables, options: Options | None = None, *, solo: bool = True) -> Analysis:
    """All metrics of all loaded runs.

    ``solo=False`` skips the robot-level single-robot optimum (``deviation_vs_solo``): no run-level
    metric uses it, and its Dijkstra per robot would dominate a batch of large maps.
    """
    o = options or Options()
    lo = loaded
    if lo.runs.empty:
        empty = pd.DataFrame(columns=[n.RUN])
        return Analysis(
            lo,
            empty,
            empty.copy(),
            dl.episodes_frame([]),
            pd.DataFrame(columns=[n.RUN, n.KIND, n.STEP, n.ROBOTS_INVOLVED, n.CELLS]),
            o,
        )
    return _analyze(lo, o, solo)


def run_table(loaded: RunTables, options: Options | None = None) -> pd.DataFrame:
    """``analyze(loaded, solo=False).run_table``, computing only what it reads: the robot table without
    its conflict and planner columns (no run metric uses them). ``mrd batch`` calls it once per run."""
    if loaded.runs.empty:
        return pd.DataFrame(columns=[n.RUN])
    return _analyze(loaded, options or Options(), solo=False, runs_only=True).run_table


def _analyze(lo: RunTables, o: Options, solo: bool, runs_only: bool = False) -> Analysis:
    s = lo.steps_with_goals  # computed once: every metric and detector starts from it
    robot_table = m.robot_table(
        s,
        lo.robots,
        runs=lo.runs,
        maps=lo.maps if solo else None,
        planner=None if runs_only else lo.planner,
        conflicts=None if runs_only else lo.conflicts,
    )
    dead = dl.detect_in(
        s,
        k=o.k,
        distance=o.distance,
        max_period=o.max_period,
        min_repeats=o.min_repeats,
        min_visits=o.min_visits,
        maps=lo.maps,
        runs=lo.runs,
    )
    viol = m.violations_in(s, lo.maps, lo.runs)
    run_table = per_run.run_metrics(
        robot_table,
        lo.steps,
        runs=lo.runs,
        conflicts=lo.conflicts,
        escapes=lo.escapes,
        deadlocks=dead,
        viol=viol,
        maps=lo.maps,
        robots=lo.robots,
    )
    extra = [c for c in (n.STATUS,) if c in lo.runs.columns]
    if extra:
        run_table = run_table.merge(lo.runs[[n.RUN, *extra]], on=n.RUN, how="left")
    return Analysis(lo, robot_table, _in_run_order(run_table), dead, viol, o)


def _in_run_order(run_table: pd.DataFrame) -> pd.DataFrame:
    """Runs by scenario (natural order: -10 before -80), planner, seed, run: not by file name (a
    batch's files are named by hash)."""
    by = [c for c in (n.SCENARIO, n.PLANNER, n.SEED, n.RUN) if c in run_table.columns]
    ordered = run_table.sort_values(
        by, key=lambda c: c.map(natural_key) if c.dtype == object else c, kind="stable"
    )
    return ordered.reset_index(drop=True)


def concat(parts: Sequence[Analysis], options: Options | None = None) -> Analysis:
    """Join analyses of disjoint sets of runs."""
    parts = list(parts)
    if len(parts) == 1:
        return parts[0]

    def cat(frames: Iterable[pd.DataFrame]) -> pd.DataFrame:
        fs = [f for f in frames if not f.empty]
        return pd.concat(fs, ignore_index=True) if fs else next(iter(frames), pd.DataFrame())

    lo = RunTables(
        runs=cat([p.loaded.runs for p in parts]),
        robots=cat([p.loaded.robots for p in parts]),
        steps=cat([p.loaded.steps for p in parts]),
        conflicts=cat([p.loaded.conflicts for p in parts]),
        escapes=cat([p.loaded.escapes for p in parts]),
        planner=cat([p.loaded.planner for p in parts]),
        maps={k: v for p in parts for k, v in p.loaded.maps.items()},
        sensed={k: v for p in parts for k, v in p.loaded.sensed.items()},
        skipped=[e for p in parts for e in p.loaded.skipped],
    )
    return Analysis(
        lo,
        cat([p.robot_table for p in parts]),
        cat([p.run_table for p in parts]),
        cat([p.deadlocks for p in parts]),
        cat([p.violations for p in parts]),
        options or parts[0].options,
    )


def analyze_files(
    files: Sequence[str | os.PathLike[str]],
    options: Options | None = None,
    workers: int | None = None,
    batch_size: int | None = None,
    progress: Callable[[int], None] | None = None,
    *,
    solo: bool = True,
) -> Analysis:
    """Load and analyse files and folders (every ``*.rrd`` below a folder, as ``load_many`` does); unreadable
    ones end up in ``skipped`` (``solo`` as in ``analyze``).

    Loading (decoding the .rrd files, nearly all of the time) uses worker processes only when they pay:
    by default only for long loads with idle CPUs (``mrd.analysis.load.iter_load``), or ``workers`` of
    them when asked. The analysis is one vectorised pass over all runs, in this process, so the result
    does not depend on how the files were split up.
    """
    explicit, found = find_recordings(files)
    items = iter_load([*explicit, *found], workers=workers, batch_size=batch_size or BATCH_SIZE,
                      progress=progress)  # fmt: skip
    return analyze(combine(items), options or Options(), solo=solo)


