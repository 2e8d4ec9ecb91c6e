"""What keeps a run of many robots readable in the viewer (issue 21; docs/recording-schema.md): per-step
aggregates of the per-robot series (``/aggregates/<metric>``), the robots under an escape plan
(``/world/escaping``) and the markers' labels, one per marked cell (``/world/marker_labels``).

They are parts of the channels that own their data (``Series``, ``Markers``): those call them, so the
recorder's channel list is unchanged."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mrd import schema_viewer as viewer_schema
from mrd.events import StepRecord
from mrd.grid import Cell

from .arrow_columns import Columns, centres, floats, strs, vec2
from .channels import RunInfo, comp

AGGREGATE_ENTITIES = {"expansions": viewer_schema.EXPANSIONS_AGGREGATE_ENTITY,
                      "replan_us": viewer_schema.REPLAN_AGGREGATE_ENTITY}  # fmt: skip
ESCAPING_HALF_SIZE = 0.4


def aggregates(values: Sequence[float]) -> tuple[float, float, float]:
    """Sum, mean and max of one step's values over the robots (``viewer_schema.AGGREGATE_STATS``' order)."""
    total = float(sum(values))
    return total, total / len(values), float(max(values))


def add_aggregates(cols: Columns, metric: str, per_robot: Sequence[Sequence[float]]) -> None:
    """``/aggregates/<metric>`` on ``cols``' steps: ``per_robot[i][k]`` is robot i's value at row k."""
    e = AGGREGATE_ENTITIES[metric]
    rows = [aggregates(step) for step in zip(*per_robot, strict=True)]
    flat = floats([v for row in rows for v in row])
    counts = cols.offsets([len(viewer_schema.AGGREGATE_STATS)] * len(rows))
    cols.add(e.path, comp(e["Scalars:scalars"]), flat, counts)


def label_anchor(cell: Cell, width: int, height: int) -> tuple[float, float]:
    """Where a marker's label is drawn (Rerun draws it below the point): the bottom edge of the cell,
    or for a cell of the bottom row the top of the row above; horizontally kept ``min(w/2, max(1.5,
    w/8))`` cells from the map's sides, so that a label centred on it stays on the map."""
    x, y = cell
    margin = min(width / 2, max(1.5, width / 8))
    ax = min(max(x + 0.5, margin), width - margin)
    ay = float(y + 1) if y + 1 < height else float(max(y - 1, 0))
    return float(ax), ay


def cell_label(texts: Sequence[str]) -> str:
    """One cell's label on the map: its first marker's text, ``+k`` when it has k more."""
    return texts[0] + (f" +{len(texts) - 1}" if len(texts) > 1 else "")


class MarkerLabels:
    """Rows of ``/world/marker_labels``: a row wherever ``/world/markers`` has one."""

    entity = viewer_schema.MARKER_LABELS_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.steps: list[int] = []
        self.counts: list[int] = []
        self.xy: list[tuple[float, float]] = []
        self.labels: list[str] = []

    def row(self, step: int, marks: Sequence[tuple[Cell, Sequence[str]]]) -> None:
        self.steps.append(step)
        self.counts.append(len(marks))
        for cell, texts in marks:
            self.xy.append(label_anchor(cell, self.info.width, self.info.height))
            self.labels.append(cell_label(texts))

    def columns(self) -> list[Columns]:
        if not self.steps:
            return []
        e, cols = self.entity, Columns(self.steps)
        counts = cols.offsets(self.counts)
        xy = np.asarray(self.xy, dtype=np.float32).reshape(-1, 2)
        cols.add(e.path, comp(e["Points2D:positions"]), vec2(xy), counts)
        cols.add(e.path, comp(e["Points2D:labels"]), strs(self.labels), counts)
        self.steps, self.counts, self.xy, self.labels = [], [], [], []
        return [cols]


class Escaping:
    """Rows of ``/world/escaping``: at each step the robots that follow an escape plan. A ``start`` or
    ``replan`` event puts its group under a plan, a ``done`` or ``failed`` one takes its group off
    (events of a step are applied before its row); an empty row clears the last marks."""

    entity = viewer_schema.ESCAPING_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.active: set[int] = set()
        self.marked = False
        self.steps: list[int] = []
        self.counts: list[int] = []
        self.xs: list[int] = []
        self.ys: list[int] = []

    def add(self, step: int, record: StepRecord) -> None:
        for ev in record.escapes:
            if ev.action in ("start", "replan"):
                self.active |= set(ev.group)
            elif ev.action in ("done", "failed"):
                self.active -= set(ev.group)
        if self.active or self.marked:
            self._row(step, [rs.position for rs in record.robots if rs.robot in self.active])
        self.marked = bool(self.active)

    def end(self, step: int) -> None:
        if self.marked:
            self._row(step, [])
            self.marked = False

    def _row(self, step: int, cells: list[Cell]) -> None:
        self.steps.append(step)
        self.counts.append(len(cells))
        self.xs.extend(c[0] for c in cells)
        self.ys.extend(c[1] for c in cells)

    def columns(self) -> list[Columns]:
        if not self.steps:
            return []
        e, cols = self.entity, Columns(self.steps)
        counts = cols.offsets(self.counts)
        cols.add(e.path, comp(e["Boxes2D:centers"]), vec2(centres(self.xs, self.ys)), counts)
        half = np.full((len(self.xs), 2), ESCAPING_HALF_SIZE, dtype=np.float32)
        cols.add(e.path, comp(e["Boxes2D:half_sizes"]), vec2(half), counts)
        self.steps, self.counts, self.xs, self.ys = [], [], [], []
        return [cols]
