"""Per-robot channels (``/robots/<id>/...``, ``/metrics/<id>/...``): moves, the planner's metrics, planned
paths, AUVs, beliefs, D* Lite keys and g/rhs fields (docs/recording-schema.md).

Rows of all robots are turned into one Arrow array per component, cut into zero-copy slices per robot:
~10x fewer conversions than one array per robot and component."""

from __future__ import annotations

from collections.abc import Sequence
from itertools import chain
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
import pyarrow as pa

from mrd import schema
from mrd.events import RunEnd, StepRecord
from mrd.grid import Cell
from mrd.schema_types import FLOAT, INT, STR, Component, Entity

from .arrow_columns import (
    STRIP2,
    Columns,
    cat_ints,
    centres,
    ints,
    slices,
    strs,
    tensors,
    vec2,
)
from .blueprint import LEGEND_ROBOTS
from .channels import Rows, RunInfo, comp
from .channels_fill import AuvFill
from .channels_scale import add_aggregates

FIELD_FLUSH_BYTES = 32 * 2**20
"""g/rhs fields are sent whenever this much is buffered, which bounds the memory ``full`` detail takes."""
_NUMPY = {INT: np.int64, FLOAT: np.float64}


def _per_robot(c: Component, values: list[list[Any]], sizes: list[int]) -> list[pa.Array]:
    """One plain component of every robot (``values[i]``: robot i's rows) as one array, sliced per robot."""
    if c.arrow == STR:
        return slices(strs(list(chain.from_iterable(values))), sizes)
    flat = np.fromiter(chain.from_iterable(values), _NUMPY[c.arrow], sum(sizes))
    return slices(pa.array(flat), sizes)


class Moves:
    """``/robots/<id>/move``: each robot's move at every step ``0..T-1``, one value per component in the
    schema's order (from, to, action, wait reason, heading at the start of the step)."""

    entity = schema.MOVE_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.steps: list[int] = []
        self.rows: list[list[list[Any]]] = [[[] for _ in self.entity.components] for _ in range(info.n)]

    def add(self, step: int, record: StepRecord) -> None:
        self.steps.append(step)
        for rs in record.robots:
            row = (*rs.position, *rs.next_position, rs.action, rs.wait_reason, rs.heading)
            for column, value in zip(self.rows[rs.robot], row, strict=True):
                column.append(value)

    def end(self, end: RunEnd) -> None:
        pass

    def columns(self) -> list[Columns]:
        if not self.steps:
            return []
        cols, every = Columns(self.steps), [len(self.steps)] * self.info.n
        components = self.entity.components
        arrays = [_per_robot(c, [robot[k] for robot in self.rows], every) for k, c in enumerate(components)]
        for i, name in enumerate(self.info.names):
            for c, array in zip(self.entity.components, arrays, strict=True):
                cols.add(self.entity.at(name), comp(c), array[i])
        self.steps = []
        for robot in self.rows:
            for column in robot:
                column.clear()
        return [cols]


class Series:
    """``/metrics/<id>/expansions`` and ``/metrics/<id>/replan_us`` at every step ``0..T-1``; beyond
    ``LEGEND_ROBOTS`` robots each row carries the series colour (else it is static). ``tops``: the largest
    value after step 0 (the plots' y ranges; step 0 is every robot's initial plan)."""

    entities = (schema.EXPANSIONS_ENTITY, schema.REPLAN_ENTITY)

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.steps: list[int] = []
        self.values: list[list[list[float]]] = [[[] for _ in range(info.n)] for _ in self.entities]
        self.tops = {"expansions": 0.0, "replan_us": 0.0}
        self.aggregated = info.n > LEGEND_ROBOTS
        """Beyond ``LEGEND_ROBOTS`` robots also ``/aggregates/<metric>``; ``tops`` are then the sums'."""

    def add(self, step: int, record: StepRecord) -> None:
        self.steps.append(step)
        expansions, replan = self.values
        for rs in record.robots:
            expansions[rs.robot].append(float(rs.keys.expansions) if rs.keys is not None else 0.0)
            replan[rs.robot].append(float(rs.replan_us))
            if step >= 1 and not self.aggregated:
                self.tops["expansions"] = max(self.tops["expansions"], expansions[rs.robot][-1])
                self.tops["replan_us"] = max(self.tops["replan_us"], replan[rs.robot][-1])
        if step >= 1 and self.aggregated:
            for metric, values in zip(self.tops, self.values, strict=True):
                self.tops[metric] = max(self.tops[metric], sum(v[-1] for v in values))

    def end(self, end: RunEnd) -> None:
        pass

    def columns(self) -> list[Columns]:
        m, info = len(self.steps), self.info
        if not m:
            return []
        cols, every = Columns(self.steps), [m] * info.n
        per_row_colors = info.n > LEGEND_ROBOTS  # else static
        if per_row_colors:
            colors = slices(pa.array(np.repeat(np.asarray(info.rgba, np.uint32), m)), every)
        series = [_per_robot(e["Scalars:scalars"], v, every) for e, v in zip(self.entities, self.values,
                                                                            strict=True)]  # fmt: skip
        for i, name in enumerate(info.names):
            for e, values in zip(self.entities, series, strict=True):
                cols.add(e.at(name), comp(e["Scalars:scalars"]), values[i])
                if per_row_colors:
                    cols.add(e.at(name), comp(e.temporal()[-1]), colors[i])
        if self.aggregated:
            for metric, values in zip(self.tops, self.values, strict=True):
                add_aggregates(cols, metric, values)
        self.steps = []
        self.values = [[[] for _ in range(info.n)] for _ in self.entities]
        return [cols]


class Paths:
    """``/robots/<id>/path``: each robot's planned path (at most ``path_cap`` points) at steps ``0..T``;
    a row without a strip when it has none, and an empty row at ``T``."""

    entity = schema.PATH_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.steps: list[int] = []
        self.strips: list[list[int]] = [[] for _ in range(info.n)]  # strips per row: 0 or 1
        self.lengths: list[list[int]] = [[] for _ in range(info.n)]
        self.points: list[list[int]] = [[] for _ in range(info.n)]  # points per strip
        self.paths: list[list[Sequence[Cell]]] = [[] for _ in range(info.n)]

    def add(self, step: int, record: StepRecord) -> None:
        self.steps.append(step)
        for rs in record.robots:
            i, path = rs.robot, rs.planned_path
            self.lengths[i].append(len(path))
            if path:
                kept = path[: self.info.path_cap]
                self.strips[i].append(1)
                self.points[i].append(len(kept))
                self.paths[i].append(kept)
            else:
                self.strips[i].append(0)

    def end(self, end: RunEnd) -> None:
        self.steps.append(end.steps)
        for i in range(self.info.n):
            self.strips[i].append(0)
            self.lengths[i].append(0)

    def columns(self) -> list[Columns]:
        info, e = self.info, self.entity
        cols = Columns(self.steps)
        n_pts = [sum(p) for p in self.points]
        n_strips = [len(p) for p in self.points]
        # cells -> flat x0, y0, x1, y1, ... in C (a per-cell Python loop costs more than planning)
        cells = chain.from_iterable(chain.from_iterable(chain.from_iterable(self.paths)))
        flat = np.fromiter(cells, np.float32, 2 * sum(n_pts)).reshape(-1, 2) + np.float32(0.5)
        points = slices(vec2(flat), n_pts)
        colors = slices(pa.array(np.repeat(np.asarray(info.rgba, np.uint32), n_strips)), n_strips)
        strips_c, colors_c, length_c = (comp(c) for c in e.components)
        for i, name in enumerate(info.names):
            offsets = np.zeros(len(self.points[i]) + 1, dtype=np.int32)
            np.cumsum(np.asarray(self.points[i], dtype=np.int32), out=offsets[1:])
            strips = pa.ListArray.from_arrays(pa.array(offsets, type=pa.int32()), points[i], type=STRIP2)
            per_strip = cols.offsets(self.strips[i])
            cols.add(e.at(name), strips_c, strips, per_strip)
            cols.add(e.at(name), colors_c, colors[i], per_strip)
            cols.add(e.at(name), length_c, ints(self.lengths[i]))
        self.steps = []
        for rows in (self.strips, self.lengths, self.points, self.paths):
            for r in rows:
                r.clear()
        return [cols]


class Auvs:
    """``/robots/<id>/auv``: each robot's AUVs (outlined boxes, and per instance the cell, template and
    source robot) at steps ``0..T``; 0 instances when it has none, and an empty row at ``T``. The filled
    squares of all robots, ``/world/auv_fill``, are its rows too (``channels_fill``)."""

    entity = schema.AUV_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.steps: list[int] = []
        self.counts: list[list[int]] = [[] for _ in range(info.n)]
        # per robot: x, y, template, source of each AUV
        self.cells: list[list[list[Any]]] = [[[], [], [], []] for _ in range(info.n)]
        self.fill = AuvFill(info)

    def add(self, step: int, record: StepRecord) -> None:
        self.steps.append(step)
        ids = self.info.ids
        fill: tuple[list[int], list[int], list[int]] = ([], [], [])  # this step's robot, x, y of each AUV
        for rs in record.robots:
            self.counts[rs.robot].append(len(rs.auvs))
            xs, ys, templates, sources = self.cells[rs.robot]
            for a in rs.auvs:
                xs.append(a.cell[0])
                ys.append(a.cell[1])
                templates.append(a.template)
                sources.append(ids[a.source])
                fill[0].append(rs.robot)
                fill[1].append(a.cell[0])
                fill[2].append(a.cell[1])
        self.fill.row(step, *fill)

    def end(self, end: RunEnd) -> None:
        self.steps.append(end.steps)
        for counts in self.counts:
            counts.append(0)
        self.fill.row(end.steps, [], [], [])

    def columns(self) -> list[Columns]:
        info, e = self.info, self.entity
        cols = Columns(self.steps)
        n_auv = [len(c[0]) for c in self.cells]
        auv_x, auv_y = cat_ints([c[0] for c in self.cells]), cat_ints([c[1] for c in self.cells])
        boxes = {
            "Boxes2D:centers": slices(vec2(centres(auv_x, auv_y)), n_auv),
            "Boxes2D:half_sizes": slices(vec2(np.full((len(auv_x), 2), 0.5, dtype=np.float32)), n_auv),
            "Boxes2D:colors": slices(pa.array(np.repeat(np.asarray(info.auv_rgba, np.uint32), n_auv)), n_auv),
        }
        plain = [c for c in e.components if c.rerun is None]  # x, y, template, source
        values = [_per_robot(c, [cells[k] for cells in self.cells], n_auv) for k, c in enumerate(plain)]
        for i, name in enumerate(info.names):
            counts = cols.offsets(self.counts[i])
            for c in e.components:
                array = boxes[c.name][i] if c.rerun is not None else values[plain.index(c)][i]
                cols.add(e.at(name), comp(c), array, counts)
        self.steps = []
        self.counts = [[] for _ in range(info.n)]
        self.cells = [[[], [], [], []] for _ in range(info.n)]
        return [cols, *self.fill.columns()]


class Beliefs:
    """``/robots/<id>/belief``: the obstacles a robot's sensors discovered, at the steps they did."""

    entity = schema.BELIEF_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.rows: list[tuple[list[int], list[int], list[int], list[int]]] = [
            ([], [], [], []) for _ in info.names
        ]  # per robot: steps, cells per step, x, y

    def add(self, step: int, record: StepRecord) -> None:
        for rs in record.robots:
            if rs.discovered:
                steps, counts, xs, ys = self.rows[rs.robot]
                steps.append(step)
                counts.append(len(rs.discovered))
                xs.extend(c[0] for c in rs.discovered)
                ys.extend(c[1] for c in rs.discovered)

    def end(self, end: RunEnd) -> None:
        pass

    def columns(self) -> list[Columns]:
        out = []
        for name, (steps, counts, xs, ys) in zip(self.info.names, self.rows, strict=True):
            if steps:
                cols = Columns(steps)
                offsets = cols.offsets(counts)
                arrays = {"Points2D:positions": vec2(centres(xs, ys)), "x": ints(xs), "y": ints(ys)}
                for c in self.entity.components:
                    cols.add(self.entity.at(name), comp(c), arrays[c.name], offsets)
                out.append(cols)
        self.rows = [([], [], [], []) for _ in self.info.names]
        return out


class DStarKeys:
    """``/robots/<id>/dstar``: the D* Lite keys at the steps the robot ran UpdatePath."""

    entity = schema.DSTAR_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.rows = [Rows(self.entity, many=False) for _ in info.names]

    def add(self, step: int, record: StepRecord) -> None:
        for rs in record.robots:
            k = rs.keys
            if k is not None:
                self.rows[rs.robot].add(step, [(k.km, *k.start_key, *k.top_key, k.g_start, k.rhs_start,
                                                k.queue_size, k.expansions)])  # fmt: skip

    def end(self, end: RunEnd) -> None:
        pass

    def columns(self) -> list[Columns]:
        named = zip(self.info.names, self.rows, strict=True)
        out = (rows.columns(self.entity.at(name)) for name, rows in named)
        return [c for c in out if c is not None]


def encode_field(field: npt.NDArray[np.floating[Any]]) -> npt.NDArray[np.uint16] | npt.NDArray[np.float32]:
    """A g or rhs field as it is stored (schema 3, docs/decisions.md): ``uint16`` when every finite value
    is a whole number below ``schema.FIELD_UNREACHED`` (unit cost: exact, half the bytes), ``inf`` as
    ``FIELD_UNREACHED``; else (octile costs, ``a + b*sqrt(2)``) ``float32`` as before, ``inf`` as NaN."""
    data = np.asarray(field)
    finite = np.isfinite(data)
    values = data[finite]
    whole = values.size == 0 or (
        float(values.min()) >= 0 and float(values.max()) < schema.FIELD_UNREACHED
        and bool(np.all(values == np.floor(values)))
    )  # fmt: skip
    if whole:
        out = np.full(data.shape, schema.FIELD_UNREACHED, dtype=np.uint16)
        out[finite] = values
        return out
    return np.where(finite, data, np.nan).astype(np.float32)


class Fields:
    """``/robots/<id>/g`` and ``/rhs``: g/rhs fields (``encode_field``), a row only where a robot's field
    differs from its previous row (the viewer shows the latest row: what is in force). They are big:
    ``full()`` says when ``FIELD_FLUSH_BYTES`` have piled up, and the recorder sends them then."""

    entities: ClassVar[dict[str, Entity]] = {"g": schema.G_ENTITY, "rhs": schema.RHS_ENTITY}

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.rows: dict[tuple[int, str], tuple[list[int], list[npt.NDArray[Any]]]] = {}
        self.last: dict[tuple[int, str], npt.NDArray[Any]] = {}
        self.bytes = 0

    def add(self, step: int, record: StepRecord) -> None:
        for rs in record.robots:
            for label, arr in (("g", rs.g_field), ("rhs", rs.rhs_field)):
                if arr is None:
                    continue
                key = (rs.robot, label)
                last = self.last.get(key)
                if last is not None and last.shape == arr.shape and np.array_equal(last, arr):
                    continue  # unchanged (inf == inf; a NaN never comes from the planner): no row
                self.last[key] = np.array(arr, copy=True)  # the planner may reuse its array
                data = encode_field(arr)
                steps, values = self.rows.setdefault(key, ([], []))
                steps.append(step)
                values.append(data)
                self.bytes += data.nbytes

    def full(self) -> bool:
        return self.bytes >= FIELD_FLUSH_BYTES

    def end(self, end: RunEnd) -> None:
        pass

    def columns(self) -> list[Columns]:
        out = []
        for (i, label), (steps, values) in self.rows.items():
            if steps:
                e = self.entities[label]
                cols = Columns(steps)
                cols.add(e.at(self.info.names[i]), comp(e["Tensor:data"]), tensors(values, ("y", "x")))
                out.append(cols)
        self.rows.clear()
        self.bytes = 0
        return out
