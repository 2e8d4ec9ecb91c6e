"""The analysis tables of one run, built from its events instead of from its ``.rrd`` file.

A batch row and ``mrd run --json`` must agree with what ``mrd analyze`` reports for the same run, so the
metrics are not recomputed elsewhere: the run's events are turned into exactly the tables
``mrd.analysis.load`` reads back from a recording (same columns, dtypes and row order, through the same
builder, ``mrd.analysis.tables.combine``; ``tests/test_batch.py`` checks that they are equal), and the
analysis functions are applied to them. That also works with ``detail = "none"``, when there is no
recording to read.

``RunCollector`` keeps only positions, actions, conflicts and escapes of each step (not the planners'
bulky step records), so a long run does not hold its whole event stream in memory.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np
from mrd.analysis import names as n
from mrd.analysis.tables import Columns, RawRun, RunTables, combine

from mrd.events import Event, RunEnd, RunStart, StepRecord
from mrd.grid import Cell


class RunCollector:
    """Watches an event stream (``observe``) and keeps what the analysis tables need."""

    def __init__(self) -> None:
        self.start: RunStart | None = None
        self.end: RunEnd | None = None
        self.positions: list[tuple[Cell, ...]] = []
        """Cells of all robots at steps 0..T (filled as steps arrive)."""
        self.actions: list[tuple[str, ...]] = []
        self.conflicts: list[tuple[int, int, int, int, str, str, int, int]] = []
        self.escapes: list[tuple[int, str, int, str, str, int, int, int, str]] = []

    @property
    def steps_done(self) -> int:
        return len(self.actions)

    def observe(self, events: Iterable[Event]) -> Iterator[Event]:
        for ev in events:
            self.add(ev)
            yield ev

    def add(self, ev: Event) -> None:
        if isinstance(ev, RunStart):
            self.start = ev
            self.positions = [tuple(ev.starts)]
        elif isinstance(ev, StepRecord):
            self.positions.append(tuple(rs.next_position for rs in ev.robots))
            self.actions.append(tuple(rs.action for rs in ev.robots))
            for c in ev.conflicts:
                self.conflicts.append(
                    (ev.step, c.higher, c.lower, c.target, c.kind, c.template, c.new_cells, len(c.cells))
                )
            for e in ev.escapes:
                self.escapes.append((ev.step, e.action, e.trigger, e.cause, _chain(e.chain, self.start),
                                     len(e.group), e.plan_steps, e.lower_bound, e.method))  # fmt: skip
        else:
            self.end = ev

    def tables(self, run: str, connectivity: int | None = None, file: str = "") -> RunTables:
        """The tables of this one run, keyed by ``run`` (as ``mrd.analysis.load`` builds them);
        ``connectivity`` None: the run's own (``RunStart.connectivity``)."""
        if self.start is None or self.end is None:
            raise ValueError("the run has not finished: no RunStart or RunEnd seen")
        return run_tables(self, run, connectivity, file)


def _chain(chain: tuple[int, ...], start: RunStart | None) -> str:
    """A wait-for chain as the recording spells it: robot ids joined by '>'."""
    ids = start.robot_ids if start is not None else ()
    return ">".join(ids[i] for i in chain)


def run_tables(c: RunCollector, run: str, connectivity: int | None = None, file: str = "") -> RunTables:
    """Per-run columns laid out as the decoders lay them out, turned into tables by the same ``combine``.

    Going through the loader's own table builder (rather than building DataFrames here) is what keeps
    dtypes, column order and row order identical to a loaded recording.
    """
    start, end = c.start, c.end
    if start is None or end is None:
        raise ValueError("the run has not finished: no RunStart or RunEnd seen")
    tables = {
        "robots": _robots(start), "steps": _steps(c, len(start.robot_ids)), "conflicts": _conflicts(c),
        "escapes": _escapes(c), "planner": {},
    }  # fmt: skip
    truth = np.array(start.truth, dtype=np.uint8, copy=True)
    info = _info(start, end, run, file, len(c.actions), connectivity)
    return combine([RawRun(run, file, info, tables, truth, np.zeros(truth.shape, dtype=bool))])


def _steps(c: RunCollector, n_robots: int) -> Columns:
    """Positions 0..T and actions, robot-major (all steps of robot 0, then robot 1, ...) as decoded."""
    n_steps = len(c.actions)
    cells = np.asarray(c.positions, dtype=np.int64).reshape(n_steps + 1, n_robots, 2)
    actions = np.full((n_steps + 1, n_robots), None, dtype=object)
    if n_steps:
        actions[:-1] = np.asarray(c.actions, dtype=object).reshape(n_steps, n_robots)
    return {
        n.STEP: np.tile(np.arange(n_steps + 1, dtype=np.int64), n_robots),
        n.ROBOT: np.repeat(np.arange(n_robots, dtype=np.int64), n_steps + 1),
        n.X: cells[:, :, 0].T.reshape(-1),
        n.Y: cells[:, :, 1].T.reshape(-1),
        n.ACTION: actions.T.reshape(-1),
    }


def _robots(start: RunStart) -> Columns:
    n_robots = len(start.robot_ids)
    starts = np.asarray(start.starts, dtype=np.int64).reshape(-1, 2)
    goals = np.asarray(start.goals, dtype=np.int64).reshape(-1, 2)
    return {
        n.ROBOT: np.arange(n_robots, dtype=np.int64),
        n.ROBOT_ID: np.array(list(start.robot_ids), dtype=object),
        n.START_X: starts[:, 0],
        n.START_Y: starts[:, 1],
        n.GOAL_X: goals[:, 0],
        n.GOAL_Y: goals[:, 1],
    }


_CONFLICT_TYPES = (
    (n.STEP, np.int64), (n.HIGHER, np.int64), (n.LOWER, np.int64), (n.TARGET, np.int64), (n.TYPE, object),
    (n.TEMPLATE, object), (n.N_CELLS, np.int64), (n.N_CELLS_TOTAL, np.int64),
)  # fmt: skip
"""The conflicts table's columns in ``RunCollector.conflicts`` tuple order, with their dtypes."""
_ESCAPE_TYPES = (
    (n.STEP, np.int64), (n.ACTION, object), (n.TRIGGER, np.int64), (n.CAUSE, object), (n.CHAIN, object),
    (n.GROUP_SIZE, np.int64), (n.PLAN_STEPS, np.int64), (n.LOWER_BOUND, np.int64), (n.PLAN_METHOD, object),
)  # fmt: skip
"""The escapes table's columns in ``RunCollector.escapes`` tuple order, with their dtypes."""


def _columns(rows: list[tuple[Any, ...]], types: tuple[tuple[str, Any], ...]) -> Columns:
    if not rows:
        return {}
    cols = list(zip(*rows, strict=True))
    return {name: np.asarray(values, dtype=dtype) for (name, dtype), values in zip(types, cols, strict=True)}


def _conflicts(c: RunCollector) -> Columns:
    return _columns(list(c.conflicts), _CONFLICT_TYPES)


def _escapes(c: RunCollector) -> Columns:
    return _columns(list(c.escapes), _ESCAPE_TYPES)


def _info(
    start: RunStart, end: RunEnd, run: str, file: str, n_steps: int, connectivity: int | None
) -> dict[str, Any]:
    """The run's ``runs`` row (no version: the run was not read from a file)."""
    height, width = (int(v) for v in start.truth.shape)
    return {
        n.RUN: run,
        n.FILE: file,
        n.SCENARIO: start.scenario,
        n.PLANNER: start.planner,
        n.SEED: int(start.seed),
        n.WIDTH: width,
        n.HEIGHT: height,
        n.ROBOTS: len(start.robot_ids),
        n.VERSION: None,
        n.SCHEMA_VERSION: None,
        n.COST: start.cost,
        n.CORNER_CUTTING: bool(start.corner_cutting),
        n.CONNECTIVITY: int(start.connectivity if connectivity is None else connectivity),
        n.SENSING_RADIUS: int(start.sensing_radius),
        n.MAX_STEPS: int(start.max_steps),
        n.STATUS: end.status,
        n.STEPS_TAKEN: n_steps,
        n.DESCRIPTION: start.description,
    }
