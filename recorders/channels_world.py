"""Channels of the map layer: where the robots are (``/positions``, their discs, labels, trails and
sensing windows), the cells sensed so far and the markers (docs/recording-schema.md)."""

from __future__ import annotations

from collections import deque

import numpy as np
import pyarrow as pa

from mrd import schema
from mrd.events import RobotStep, RunEnd, StepRecord
from mrd.moves import DIRECTIONS
from mrd.schema_types import Entity

from .arrow_columns import STRIP2, Columns, centres, rgba, strs, vec2
from .channels import RunInfo, comp
from .channels_scale import Escaping, MarkerLabels
from .style import (
    CONFLICT_COLOR,
    ESCAPE_COLOR,
    LABEL_ROBOTS,
    SENSED_COLOR,
    SENSING_LINE_RADIUS,
    TRAIL_STEPS,
    UNREACHED_COLOR,
)
from .style import heading_arrows as _arrows

_POS, _DISC, _LABELS = schema.POSITIONS_ENTITY, schema.DISC_ENTITY, schema.LABELS_ENTITY
_SENSING, _TRAILS = schema.SENSING_ENTITY, schema.TRAILS_ENTITY


def heading_after(rs: RobotStep) -> int:
    """The heading at the next step: the direction of this step's move, unchanged if it stayed."""
    d = (rs.next_position[0] - rs.position[0], rs.next_position[1] - rs.position[1])
    return DIRECTIONS.index(d) if d in DIRECTIONS else rs.heading


def _strips(points: pa.Array, sizes: list[int]) -> pa.Array:
    """``LineStrip2D`` strips of ``sizes[k]`` consecutive points each."""
    offsets = np.zeros(len(sizes) + 1, dtype=np.int32)
    np.cumsum(np.asarray(sizes, dtype=np.int32), out=offsets[1:])
    return pa.ListArray.from_arrays(pa.array(offsets, type=pa.int32()), points, type=STRIP2)


class Positions:
    """Every robot's cell at steps ``0..T`` (the final cells at ``T``): ``/positions`` (what analysis reads)
    and ``/world/labels``, and from standard detail on each robot's disc and heading arrow
    (``/world/robots/<id>``), its sensing window (``/world/sensing``) and its trail (``/world/trails``)."""

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.steps: list[int] = []
        self.xs: list[int] = []  # N per step, priority order
        self.ys: list[int] = []
        self.headings: list[int] = []
        self.last_headings = [0] * info.n
        self.trails: list[deque[tuple[float, float]]] = [deque(maxlen=TRAIL_STEPS) for _ in range(info.n)]

    def add(self, step: int, record: StepRecord) -> None:
        self.steps.append(step)
        for rs in record.robots:
            self.xs.append(rs.position[0])
            self.ys.append(rs.position[1])
            self.headings.append(rs.heading)
        self.last_headings = [heading_after(rs) for rs in record.robots]

    def end(self, end: RunEnd) -> None:
        self.steps.append(end.steps)
        self.xs.extend(c[0] for c in end.final_positions)
        self.ys.extend(c[1] for c in end.final_positions)
        self.headings.extend(self.last_headings)

    def columns(self) -> list[Columns]:
        info, n = self.info, self.info.n
        cols = Columns(self.steps)
        per_row = cols.offsets([n] * len(self.steps))
        xy = centres(self.xs, self.ys)
        cols.add(_POS.path, comp(_POS["Points2D:positions"]), vec2(xy), per_row)
        if n <= LABEL_ROBOTS:
            cols.add(_LABELS.path, comp(_LABELS["Points2D:positions"]), vec2(xy), per_row)
        if info.standard:
            self._discs(cols, xy)
            if n <= LABEL_ROBOTS:  # sensing windows: a square per robot (at 50 robots they cover the map)
                self._sensing(cols, xy, per_row)
            self._trails(cols, xy, per_row)
        self.steps, self.xs, self.ys, self.headings = [], [], [], []
        return [cols]

    def _discs(self, cols: Columns, xy: np.ndarray) -> None:
        # per robot (what the viewer draws): its own arrays, not slices of one (Rerun reads a plain column
        # that is a slice with an offset wrongly: nothing was drawn)
        info, rows = self.info, len(self.steps)
        robot_xy = xy.reshape(rows, info.n, 2)
        vectors = np.asarray(DIRECTIONS, dtype=np.float32)[np.asarray(self.headings, dtype=np.int64) % 8]
        arrows = _arrows(xy, vectors, info.width, info.height).reshape(rows, info.n, 2)
        pos, origins, vecs = (comp(_DISC[c]) for c in ("Points2D:positions", "Arrows2D:origins",
                                                       "Arrows2D:vectors"))  # fmt: skip
        for i, name in enumerate(info.names):
            disc = _DISC.at(name)
            own = vec2(robot_xy[:, i])
            cols.add(disc, pos, own)
            cols.add(disc, origins, own)
            cols.add(disc, vecs, vec2(arrows[:, i]))

    def _sensing(self, cols: Columns, xy: np.ndarray, per_row: pa.Array) -> None:
        info, rows = self.info, len(self.steps)
        half = np.full((len(xy), 2), info.radius + 0.5, dtype=np.float32)
        colors = pa.array(np.tile(np.asarray(info.sense_rgba, np.uint32), rows))
        cols.add(_SENSING.path, comp(_SENSING["Boxes2D:centers"]), vec2(xy), per_row)
        cols.add(_SENSING.path, comp(_SENSING["Boxes2D:half_sizes"]), vec2(half), per_row)
        radii = pa.array(np.full(len(xy), SENSING_LINE_RADIUS, dtype=np.float32))
        cols.add(_SENSING.path, comp(_SENSING["Boxes2D:radii"]), radii, per_row)
        cols.add(_SENSING.path, comp(_SENSING["Boxes2D:colors"]), colors, per_row)

    def _trails(self, cols: Columns, xy: np.ndarray, per_row: pa.Array) -> None:
        """Each robot's last ``TRAIL_STEPS`` cells (the history carries over flushes)."""
        info, rows = self.info, len(self.steps)
        robot_xy = xy.reshape(rows, info.n, 2)
        pts: list[tuple[float, float]] = []
        sizes: list[int] = []
        for t in range(rows):
            for i in range(info.n):
                trail = self.trails[i]
                trail.append((float(robot_xy[t, i, 0]), float(robot_xy[t, i, 1])))
                pts.extend(trail)
                sizes.append(len(trail))
        strips = _strips(vec2(np.asarray(pts, dtype=np.float32)), sizes)
        colors = pa.array(np.tile(np.asarray(info.trail_rgba, np.uint32), rows))
        cols.add(_TRAILS.path, comp(_TRAILS["LineStrips2D:strips"]), strips, per_row)
        cols.add(_TRAILS.path, comp(_TRAILS["LineStrips2D:colors"]), colors, per_row)


def _boxes(cols: Columns, entity: Entity, xs: list[int], ys: list[int], half: float,
           per_row: list[int]) -> pa.Array:  # fmt: skip
    """Boxes of half-size ``half`` centred on cells (``per_row[k]`` of them at row ``k``); the offsets."""
    counts = cols.offsets(per_row)
    cols.add(entity.path, comp(entity["Boxes2D:centers"]), vec2(centres(xs, ys)), counts)
    half_sizes = vec2(np.full((len(xs), 2), half, dtype=np.float32))
    cols.add(entity.path, comp(entity["Boxes2D:half_sizes"]), half_sizes, counts)
    return counts


class Sensed:
    """``/world/sensed``: the union of the cells the robots discovered so far, a row where it grows."""

    entity = schema.SENSED_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.known: set[tuple[int, int]] = set()
        self.steps: list[int] = []
        self.counts: list[int] = []
        self.xs: list[int] = []
        self.ys: list[int] = []

    def add(self, step: int, record: StepRecord) -> None:
        grew = False
        for rs in record.robots:
            for c in rs.discovered:
                if c not in self.known:
                    self.known.add(c)
                    grew = True
        if grew:
            cells = sorted(self.known, key=lambda cell: (cell[1], cell[0]))
            self.steps.append(step)
            self.counts.append(len(cells))
            self.xs.extend(cell[0] for cell in cells)
            self.ys.extend(cell[1] for cell in cells)

    def end(self, end: RunEnd) -> None:
        pass

    def columns(self) -> list[Columns]:
        if not self.steps:
            return []
        e, k = self.entity, len(self.xs)
        cols = Columns(self.steps)
        counts = _boxes(cols, e, self.xs, self.ys, 0.4, self.counts)
        cols.add(e.path, comp(e["Boxes2D:radii"]), pa.array(np.full(k, 0.06, dtype=np.float32)), counts)
        cols.add(e.path, comp(e["Boxes2D:colors"]), pa.array([rgba(SENSED_COLOR)] * k, pa.uint32()), counts)
        self.steps, self.counts, self.xs, self.ys = [], [], [], []
        return [cols]


class Markers:
    """``/world/markers``: from standard detail on, outlines on robots that got AUVs from a conflict (red)
    or that an escape event names (amber) at a step, cleared by an empty row at the next step without any;
    at every detail, at step ``T``, a grey outline on each robot not at its goal, labelled with why it stood
    still last (a failed run should not show robots sitting there with nothing said). Their labels on the
    map, one per cell (``/world/marker_labels``), and the robots under an escape plan (``/world/escaping``)
    are rows of ``channels_scale``, kept here."""

    entity = schema.MARKERS_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.marked = False
        self.why_still = [""] * info.n
        """Per robot: why it did not move at its latest step without a move ("" once it moves again)."""
        self.steps: list[int] = []
        self.counts: list[int] = []
        self.xs: list[int] = []
        self.ys: list[int] = []
        self.labels: list[str] = []
        self.colors: list[int] = []
        self.map_labels = MarkerLabels(info)
        self.escaping = Escaping(info)

    def add(self, step: int, record: StepRecord) -> None:
        for rs in record.robots:
            if rs.action == "move":
                self.why_still[rs.robot] = ""
            elif rs.action in ("wait", "stopped"):
                self.why_still[rs.robot] = rs.wait_reason or rs.action
        if not self.info.standard:
            return
        self.escaping.add(step, record)
        ids, pos = self.info.ids, [rs.position for rs in record.robots]
        marks: dict[int, tuple[list[str], int]] = {}
        for ev in record.escapes:
            if ev.action in ("start", "replan", "guard"):
                for r in ev.group:
                    marks[r] = ([f"escape {ev.action}"], rgba(ESCAPE_COLOR))
        for c in record.conflicts:
            text = f"{c.kind}: {ids[c.higher]} > {ids[c.lower]}"
            old = marks.get(c.target)
            marks[c.target] = ([*old[0], text] if old else [text], rgba(CONFLICT_COLOR))
        if marks or self.marked:
            self._row(step, [(pos[r], texts, color) for r, (texts, color) in sorted(marks.items())],
                      labelled=self.info.n <= LABEL_ROBOTS)  # fmt: skip
        self.marked = bool(marks)

    def end(self, end: RunEnd) -> None:
        """The row at step T (it also clears the markers of step T-1)."""
        self.escaping.end(end.steps)
        left = [i for i, ok in enumerate(end.reached) if not ok]
        if not left and not self.marked:
            return
        marks = []
        for i in left:
            why = self.why_still[i]
            label = f"{self.info.ids[i]} not at its goal" + (f" ({why})" if why else "")
            marks.append((end.final_positions[i], [label], rgba(UNREACHED_COLOR)))
        # labelled when few are left (140 labels would hide the map; hover shows each)
        self._row(end.steps, marks, labelled=self.info.n <= LABEL_ROBOTS or len(left) <= LABEL_ROBOTS)
        self.marked = False

    def _row(self, step: int, marks: list[tuple[tuple[int, int], list[str], int]], labelled: bool) -> None:
        self.steps.append(step)
        self.counts.append(len(marks))
        for (x, y), texts, color in marks:
            self.xs.append(x)
            self.ys.append(y)
            self.labels.append("; ".join(texts))
            self.colors.append(color)
        # on the map the rule only (the robots are the outlined ones; hover or the log names them)
        short = [(cell, [t.split(":")[0] if ": " in t else t for t in texts]) for cell, texts, _ in marks]
        self.map_labels.row(step, short if labelled else [])

    def columns(self) -> list[Columns]:
        out = self.map_labels.columns() + self.escaping.columns()
        if not self.steps:
            return out
        e = self.entity
        cols = Columns(self.steps)
        counts = _boxes(cols, e, self.xs, self.ys, 0.5, self.counts)
        cols.add(e.path, comp(e["Boxes2D:colors"]), pa.array(self.colors, pa.uint32()), counts)
        cols.add(e.path, comp(e["Boxes2D:labels"]), strs(self.labels), counts)
        self.steps, self.counts, self.xs, self.ys, self.labels, self.colors = [], [], [], [], [], []
        return [cols, *out]
