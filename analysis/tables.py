"""The analysis tables of many runs (``RunTables``) and the one builder that makes them from per-run
columns, whether those were decoded from ``.rrd`` files (``mrd.analysis.decode``) or collected from a
run's events (``mrd.analysis.from_events``): one builder, so dtypes, column order and row order agree.

Tables (all keyed by ``run``; see ``mrd.analysis.names``):

* ``runs``: one row per file (file, scenario, planner, seed, width, height, robots, version, cost, ...);
* ``robots``: (run, robot, robot_id, start_x, start_y, goal_x, goal_y), robot = priority index;
* ``steps``: (run, step, robot, x, y, action) for steps 0..T; ``action`` is empty at step T (no move);
* ``conflicts``: (run, step, higher, lower, target, type, template, n_cells, n_cells_total), robots
  as indices;
* ``escapes``: (run, step, action, trigger, cause, chain, group_size, plan_steps, lower_bound, method);
* ``planner``: (run, step, robot, km, k1, k2, top_k1, top_k2, queue_size, expansions, g, rhs, replan_us),
  steps 0..T-1 (D* fields empty at steps where the robot did not run UpdatePath);
* ``maps``: run -> ground truth ``[y, x]`` uint8; ``sensed``: run -> bool ``[y, x]`` of cells some robot's
  sensors discovered during the run (empty mask when the file has no ``/world/sensed``).
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from mrd.analysis import names as n
from mrd.analysis import views
from mrd.analysis.read import RecordingError

Columns = dict[str, Any]
"""One table of one run as column name -> numpy array (the run column is added when tables are built)."""


@dataclass
class RawRun:
    """One decoded run before it becomes DataFrames: batches build one DataFrame per table, not per run."""

    run: str
    file: str
    info: dict[str, Any]
    tables: dict[str, Columns]
    truth: npt.NDArray[np.uint8]
    sensed: npt.NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class RunTables:
    """Many runs concatenated, plus the files that could not be read and why.

    The derived views every metric starts from (``sorted_steps``, ``steps_with_goals``) are computed on
    first use and kept with the tables (the tables are not replaced: the dataclass is frozen; build a new
    ``RunTables`` for other tables)."""

    runs: pd.DataFrame
    robots: pd.DataFrame
    steps: pd.DataFrame
    conflicts: pd.DataFrame
    escapes: pd.DataFrame
    planner: pd.DataFrame
    maps: dict[str, npt.NDArray[np.uint8]] = field(default_factory=dict)
    sensed: dict[str, npt.NDArray[np.bool_]] = field(default_factory=dict)
    skipped: list[RecordingError] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.runs)

    @functools.cached_property
    def sorted_steps(self) -> pd.DataFrame:
        """``steps`` sorted by (run, robot, step) and checked (``views.sorted_steps``)."""
        return views.sorted_steps(self.steps)

    @functools.cached_property
    def steps_with_goals(self) -> pd.DataFrame:
        """``sorted_steps`` with each row's goal_x, goal_y (``views.with_goals``)."""
        return views.with_goals(self.sorted_steps, self.robots)


PLANNER_COLUMNS = [n.RUN, n.STEP, n.ROBOT, n.KM, n.K1, n.K2, n.TOP_K1, n.TOP_K2, n.QUEUE_SIZE, n.EXPANSIONS,
                   n.G, n.RHS, n.REPLAN_US]  # fmt: skip
PLANNER_INTS = (n.QUEUE_SIZE, n.EXPANSIONS)
TABLE_COLUMNS: dict[str, list[str]] = {
    "runs": [n.RUN, n.FILE, n.SCENARIO, n.PLANNER, n.SEED, n.WIDTH, n.HEIGHT, n.ROBOTS, n.VERSION,
             n.SCHEMA_VERSION, n.COST, n.CORNER_CUTTING, n.CONNECTIVITY, n.SENSING_RADIUS, n.MAX_STEPS,
             n.STATUS, n.STEPS_TAKEN, n.DESCRIPTION],
    "robots": [n.RUN, n.ROBOT, n.ROBOT_ID, n.START_X, n.START_Y, n.GOAL_X, n.GOAL_Y],
    "steps": [n.RUN, n.STEP, n.ROBOT, n.X, n.Y, n.ACTION],
    "conflicts": [n.RUN, n.STEP, n.HIGHER, n.LOWER, n.TARGET, n.TYPE, n.TEMPLATE, n.N_CELLS, n.N_CELLS_TOTAL],
    "escapes": [n.RUN, n.STEP, n.ACTION, n.TRIGGER, n.CAUSE, n.CHAIN, n.GROUP_SIZE, n.PLAN_STEPS,
                n.LOWER_BOUND, n.PLAN_METHOD],
    "planner": PLANNER_COLUMNS,
}  # fmt: skip
_INT_COLUMNS = {n.STEP, n.ROBOT, n.X, n.Y, n.START_X, n.START_Y, n.GOAL_X, n.GOAL_Y, n.HIGHER, n.LOWER,
                n.TARGET, n.N_CELLS_TOTAL, n.TRIGGER, n.GROUP_SIZE, n.PLAN_STEPS, n.LOWER_BOUND}  # fmt: skip
MISSING_INT = -1
"""Stands for "not recorded" in an integer event column until the table makes it a nullable NA."""
_STR_COLUMNS = {n.ACTION}


def build_tables(raws: Sequence[RawRun]) -> dict[str, pd.DataFrame]:
    """One DataFrame per table for many runs at once (a DataFrame per run would dominate the cost)."""
    out: dict[str, pd.DataFrame] = {}
    for name, cols in TABLE_COLUMNS.items():
        if name == "runs":
            out[name] = pd.DataFrame([r.info for r in raws], columns=cols)
            continue
        parts = [(r.run, r.tables[name]) for r in raws if r.tables[name]]
        if not parts:
            out[name] = pd.DataFrame(
                {c: pd.Series(dtype="int64" if c in _INT_COLUMNS else object) for c in cols}
            )
            continue
        lengths = [len(t[cols[1]]) for _, t in parts]
        data: dict[str, Any] = {n.RUN: np.repeat(np.array([r for r, _ in parts], dtype=object), lengths)}
        for c in cols[1:]:
            data[c] = np.concatenate([t[c] for _, t in parts])
        if name == "planner":
            for c in PLANNER_INTS:
                data[c] = pd.array(np.round(data[c]), dtype="Int64")
        if name == "conflicts":  # NA where the recording did not say (files before new_cells)
            data[n.N_CELLS] = pd.array(data[n.N_CELLS], dtype="Int64")
            data[n.N_CELLS][data[n.N_CELLS] == MISSING_INT] = pd.NA
        for c in _STR_COLUMNS & set(cols):
            data[c] = pd.array(data[c], dtype="string")
        out[name] = pd.DataFrame(data, columns=cols)
    return out


def combine(items: Iterable[RawRun | RecordingError]) -> RunTables:
    """Concatenate decoded runs into tables (errors go to ``skipped``)."""
    raws: list[RawRun] = []
    skipped: list[RecordingError] = []
    for item in items:
        if isinstance(item, RecordingError):
            skipped.append(item)
        else:
            raws.append(item)
    t = build_tables(raws)
    return RunTables(
        runs=t["runs"], robots=t["robots"], steps=t["steps"], conflicts=t["conflicts"], escapes=t["escapes"],
        planner=t["planner"], maps={r.run: r.truth for r in raws}, sensed={r.run: r.sensed for r in raws},
        skipped=skipped,
    )  # fmt: skip
