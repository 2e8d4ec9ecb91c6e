"""Decoding read recordings (``mrd.analysis.read``) into the per-run columns of ``mrd.analysis.tables``:
what both decoders share (the components analysis reads, the file's head: properties and map, and the
column helpers). ``mrd.analysis.decode_bulk`` decodes many files in one Arrow/numpy pass per kind of
column; ``mrd.analysis.decode_one`` decodes a file that pass finds unusual (split or unsorted entities, or
something to refuse), robot by robot, with the checks that name the problem.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.compute as pc
from mrd.analysis import names as n
from mrd.analysis import read
from mrd.analysis.read import RecordingError, _prop
from mrd.analysis.tables import MISSING_INT, PLANNER_INTS, Columns

from mrd import schema
from mrd.errors import quote

_CONTENT = [
    schema.PROPERTIES,
    schema.MAP,
    schema.ROBOTS,  # schema 1's positions
    schema.POSITIONS,  # schema 2's
    schema.SENSED,
    f"{schema.ROBOTS_ROOT}/**",
    f"{schema.METRICS}/**",
    schema.CONFLICTS,
    schema.ESCAPES,
]
_PLANNER_FLOATS = (n.KM, n.K1, n.K2, n.TOP_K1, n.TOP_K2, n.G, n.RHS)
_PLANNER_INTS = PLANNER_INTS
_PLANNER_FIELDS = (*_PLANNER_FLOATS, *_PLANNER_INTS)
_ROW_ID = "rerun.controls.RowId"  # increases in log order: breaks ties within a step

# ---- chunk decoding ------------------------------------------------------------------------------------
# What analysis reads, per component (docs/recording-schema.md). Chunks are filtered by entity *and*
# component inside the SDK, so columns nobody reads (headings, wait reasons, series colours, g/rhs tensors
# of full-detail files, ...) are never converted to Arrow record batches.
_PROPERTY_FIELDS = schema.read_properties()
_MOVE = schema.MOVE_ENTITY.read()  # from_x, from_y, to_x, to_y, action
_CONFLICT = schema.CONFLICTS_ENTITY.read()  # new_cells last: optional (older files have none)
_ESCAPE = schema.ESCAPES_ENTITY.read()
_POSITIONS = schema.POSITIONS_ENTITY.read()[0]
_SCALARS = schema.EXPANSIONS_ENTITY.read()[0]
_SENSED_CENTERS = schema.SENSED_ENTITY.read()[0]
_MAP_BUFFER, _MAP_FORMAT = schema.MAP_ENTITY.read()
_COMPONENTS = sorted(
    {*_PROPERTY_FIELDS, *_MOVE, *_PLANNER_FLOATS, *_PLANNER_INTS, *_CONFLICT, *_ESCAPE, _POSITIONS, _SCALARS,
     _SENSED_CENTERS, _MAP_BUFFER, _MAP_FORMAT}
)  # fmt: skip


def gather(p: Path, run: str | None = None) -> read.ReadFile:
    """One file read with the chunks and components decoding needs (``read.gather``)."""
    return read.gather(p, run, _CONTENT, _COMPONENTS)


class _Entity:
    """Rows of one entity gathered from all its temporal chunks, sorted by (step, row id)."""

    __slots__ = ("data", "steps")

    def __init__(self, batches: list[pa.RecordBatch]) -> None:
        data: pa.RecordBatch | pa.Table
        if len(batches) == 1:
            data = batches[0]
        else:
            data = pa.concat_tables([pa.Table.from_batches([b]) for b in batches], promote_options="default")
        steps = np.asarray(data.column(n.STEP).to_numpy(), dtype=np.int64)
        if len(steps) > 1 and not bool(np.all(steps[1:] > steps[:-1])):
            data = data.sort_by([(n.STEP, "ascending"), (_ROW_ID, "ascending")])
            steps = np.asarray(data.column(n.STEP).to_numpy(), dtype=np.int64)
        self.data = data
        self.steps = steps

    def has(self, name: str) -> bool:
        return name in self.data.schema.names

    def column(self, name: str) -> pa.Array:
        col = self.data.column(name)
        if isinstance(col, pa.ChunkedArray):
            col = col.chunk(0) if col.num_chunks == 1 else col.combine_chunks()
        return col

    def lists(self, name: str) -> tuple[npt.NDArray[Any], npt.NDArray[np.int64]]:
        """Flattened instances of a list component and the number of instances per row."""
        return _lists(self.column(name))

    def scalars(self, name: str) -> npt.NDArray[Any]:
        """One value per row (a list component logged with exactly one instance per row)."""
        return _scalars(self.column(name), name)


def _flat(arr: pa.Array) -> tuple[pa.Array, npt.NDArray[np.int64]]:
    """The instances of a list array (as Arrow) and the number of instances per row (nulls = none)."""
    if arr.null_count:
        arr = pc.fill_null(arr, pa.scalar([], arr.type))
    offsets = arr.offsets.to_numpy()
    values = arr.values.slice(int(offsets[0]), int(offsets[-1] - offsets[0]))
    return values, np.diff(offsets).astype(np.int64)


def _lists(arr: pa.Array) -> tuple[npt.NDArray[Any], npt.NDArray[np.int64]]:
    values, lengths = _flat(arr)
    return values.to_numpy(zero_copy_only=False), lengths


def _scalars(arr: pa.Array, name: str) -> npt.NDArray[Any]:
    values, lengths = _flat(arr)
    if not np.all(lengths == 1):
        raise ValueError(f"{name} must have exactly one instance per row")
    out: npt.NDArray[Any] = values.to_numpy(zero_copy_only=False)
    return out


def _points(values: pa.Array) -> npt.NDArray[np.float64]:
    """Instances of a fixed_size_list<float, 2> component as an ``(n, 2)`` float64 array."""
    if values.null_count == 0 and pa.types.is_fixed_size_list(values.type) and values.type.list_size == 2:
        flat = values.flatten()
        if flat.null_count == 0:
            return np.asarray(flat.to_numpy(zero_copy_only=False), dtype=np.float64).reshape(-1, 2)
    arr = values.to_numpy(zero_copy_only=False)  # anything else: one array per instance, as before
    return np.stack(list(arr)).astype(np.float64) if len(arr) else np.empty((0, 2))


def _map_image(scalar: Any) -> npt.NDArray[np.uint8]:
    """Instance 0 of the map's ``SegmentationImage:buffer`` (one list<list<uint8>> row), flat uint8."""
    inst = scalar.values
    if inst is not None and len(inst) and inst.null_count == 0:
        cells = inst[0].values
        if cells is not None and cells.null_count == 0 and pa.types.is_uint8(cells.type):
            return np.asarray(cells.to_numpy(zero_copy_only=False), dtype=np.uint8)
    return np.asarray(scalar.as_py()[0], dtype=np.uint8)  # anything unusual: the generic (error) path


@dataclass
class _Head:
    """What a file's properties and map say (checked against each other)."""

    ids: list[str]
    paths: list[str]
    starts: npt.NDArray[np.int64]
    goals: npt.NDArray[np.int64]
    width: int
    height: int
    n_steps: int
    connectivity: int
    truth: npt.NDArray[np.uint8]


def _head(p: Path, props: dict[str, Any], static: dict[str, dict[str, Any]]) -> _Head:
    ids = [str(v) for v in _prop(props, "robot_ids", p, many=True)]
    paths = [str(v) for v in _prop(props, "robot_paths", p, many=True)]
    starts = np.asarray(_prop(props, "starts", p, many=True), dtype=np.int64).reshape(-1, 2)
    goals = np.asarray(_prop(props, "goals", p, many=True), dtype=np.int64).reshape(-1, 2)
    n_robots = len(ids)
    if not (len(paths) == len(starts) == len(goals) == n_robots) or n_robots == 0:
        raise RecordingError(p, "robot_ids, robot_paths, starts and goals disagree on the number of robots")
    width, height = int(_prop(props, "width", p)), int(_prop(props, "height", p))
    n_steps = int(_prop(props, "steps", p))
    connectivity = _connectivity(props)

    # map
    img = static.get(schema.MAP, {})
    if _MAP_BUFFER not in img:
        raise RecordingError(p, "no /world/map segmentation image")
    buf = _map_image(img[_MAP_BUFFER])
    fmt = img[_MAP_FORMAT].as_py()[0]
    if (int(fmt["width"]), int(fmt["height"])) != (width, height) or buf.size != width * height:
        raise RecordingError(p, f"{schema.MAP} is not a {width}x{height} uint8 image")
    truth = buf.reshape(height, width).copy()
    for what, xy in (("start", starts), ("goal", goals)):
        off = (xy[:, 0] < 0) | (xy[:, 0] >= width) | (xy[:, 1] < 0) | (xy[:, 1] >= height)
        if off.any():
            k = int(np.argmax(off))
            where = f"({xy[k, 0]}, {xy[k, 1]}) is off the {width}x{height} map"
            raise RecordingError(p, f"the {what} of robot {_quote(ids[k])} {where}")
    return _Head(ids, paths, starts, goals, width, height, n_steps, connectivity, truth)


def _connectivity(props: dict[str, Any]) -> int:
    """The ``connectivity`` property; files written before it existed keep it in ``extra`` (8 if absent)."""
    value = props.get("connectivity")
    if value:
        return int(value[0])
    try:
        extra = json.loads(props.get("extra", ["{}"])[0] or "{}")
    except (json.JSONDecodeError, TypeError):
        extra = {}
    return int(extra.get("connectivity", 8)) if isinstance(extra, dict) else 8


def _cells(p: Path, pts: npt.NDArray[np.float64], h: _Head, n_steps: int) -> npt.NDArray[np.int64]:
    """Positions (``(n, 2)`` floats, step-major) as cells; a NaN, infinite or off-map position is a
    RecordingError naming its step and robot (mrd never records one: the file is corrupt or crafted)."""
    finite = np.logical_and(np.isfinite(pts[:, 0]), np.isfinite(pts[:, 1]))
    x, y = pts[:, 0], pts[:, 1]  # a comparison with NaN is False: NaN is not inside
    inside = (x >= 0) & (x < h.width) & (y >= 0) & (y < h.height)
    if not inside.all():
        k = int(np.argmin(inside))
        step, robot = divmod(k, max(len(h.ids), 1))
        what = "is not a finite number" if not finite[k] else f"is off the {h.width}x{h.height} map"
        at = f"({pts[k, 0]:g}, {pts[k, 1]:g})"
        raise RecordingError(p, f"the position of robot {_quote(h.ids[robot])} at step {step} {at} {what}")
    return np.floor(pts).astype(np.int64)


def _quote(text: str, limit: int = 40) -> str:
    """A name from a file, for an error line: escaped and bounded (it may hold anything)."""
    return quote(text, limit)


def _robots_table(h: _Head) -> Columns:
    return {
        n.ROBOT: np.arange(len(h.ids), dtype=np.int64),
        n.ROBOT_ID: np.array(h.ids, dtype=object),
        n.START_X: h.starts[:, 0],
        n.START_Y: h.starts[:, 1],
        n.GOAL_X: h.goals[:, 0],
        n.GOAL_Y: h.goals[:, 1],
    }


def _info(p: Path, run: str, props: dict[str, Any], h: _Head) -> dict[str, Any]:
    return {
        n.RUN: run,
        n.FILE: str(p),
        n.SCENARIO: _prop(props, "scenario", p),
        n.PLANNER: _prop(props, "planner", p),
        n.SEED: int(_prop(props, "seed", p)),
        n.WIDTH: h.width,
        n.HEIGHT: h.height,
        n.ROBOTS: len(h.ids),
        n.VERSION: props.get("mrd_version", [None])[0],
        n.SCHEMA_VERSION: int(_prop(props, "schema_version", p)),
        n.COST: _prop(props, "cost", p),
        n.CORNER_CUTTING: bool(_prop(props, "corner_cutting", p)),
        n.CONNECTIVITY: h.connectivity,
        n.SENSING_RADIUS: props.get("sensing_radius", [None])[0],
        n.MAX_STEPS: props.get("max_steps", [None])[0],
        n.STATUS: _prop(props, "status", p),
        n.STEPS_TAKEN: h.n_steps,
        n.DESCRIPTION: props.get("description", [""])[0],
    }


def _sensed(temporal: dict[str, list[pa.RecordBatch]], width: int, height: int) -> npt.NDArray[np.bool_]:
    """Cells in the last row of ``/world/sensed`` (the union of what was sensed), as a ``[y, x]`` mask."""
    sensed = np.zeros((height, width), dtype=bool)
    if schema.SENSED not in temporal:
        return sensed
    se = _Entity(temporal[schema.SENSED])
    col = se.column(_SENSED_CENTERS)
    if len(col) == 0:
        return sensed
    values, _ = _flat(col.slice(len(col) - 1, 1))  # only the last row matters: it holds the union
    xy = np.floor(_points(values))
    if not np.all(np.isfinite(xy)):
        raise ValueError("cannot convert float NaN to integer")
    x, y = xy[:, 0].astype(np.int64), xy[:, 1].astype(np.int64)
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    sensed[y[inside], x[inside]] = True
    return sensed


_PLANNER_SOURCES = (None, n.REPLAN_US, n.EXPANSIONS)
"""Where planner rows come from, in order: D* rows (``/robots/<id>/dstar``), then the series
``/metrics/<id>/replan_us`` and ``/metrics/<id>/expansions``; a series only fills steps still empty."""


def _planner_entity(name: str, metric: str | None) -> str:
    return schema.robot_entity(name, "dstar") if metric is None else schema.metric_entity(name, metric)


# ---- event tables (conflicts, escapes): one file's, also used by the bulk decoder ---------------------
def _event_columns(p: Path, entity: str, e: _Entity, components: Sequence[str]) -> tuple[Columns, Any]:
    """The per-instance lists of an event entity (one row per step, N instances), and their counts."""
    data: Columns = {}
    lengths = None
    for c in components:
        values, ls = e.lists(c)
        if lengths is None:
            lengths = ls
        elif not np.array_equal(lengths, ls):
            raise RecordingError(p, f"{entity} components have different instance counts")
        data[c] = values
    assert lengths is not None
    return data, lengths


def _robot_indices(p: Path, what: str, values: Any, index: dict[str, int]) -> npt.NDArray[np.int64]:
    try:
        return np.array([index[str(v)] for v in values], dtype=np.int64)
    except KeyError as exc:
        raise RecordingError(p, f"{what} names unknown robot {exc.args[0]!r}") from None


def _conflict_table(p: Path, ids: list[str], temporal: dict[str, list[pa.RecordBatch]]) -> Columns:
    ent = temporal.get(schema.CONFLICTS)
    if ent is None:
        return {}
    e = _Entity(ent)
    index = {rid: i for i, rid in enumerate(ids)}
    cols = (n.HIGHER, n.LOWER, n.TARGET, n.TYPE, n.TEMPLATE, "n_cells")
    has_new = e.has("new_cells")  # older recordings store only the rule's cells
    data, lengths = _event_columns(p, schema.CONFLICTS, e, (*cols, "new_cells") if has_new else cols)
    for c in (n.HIGHER, n.LOWER, n.TARGET):
        data[c] = _robot_indices(p, "conflict", data[c], index)
    data[n.N_CELLS_TOTAL] = np.asarray(data.pop("n_cells"), dtype=np.int64)
    new = data.pop("new_cells") if has_new else np.full(len(data[n.N_CELLS_TOTAL]), MISSING_INT)
    data[n.N_CELLS] = np.asarray(new, dtype=np.int64)
    return {n.STEP: np.repeat(e.steps, lengths), **data}


def _escape_table(p: Path, ids: list[str], temporal: dict[str, list[pa.RecordBatch]]) -> Columns:
    ent = temporal.get(schema.ESCAPES)
    if ent is None:
        return {}
    e = _Entity(ent)
    index = {rid: i for i, rid in enumerate(ids)} | {"": -1}
    cols = (n.ACTION, n.TRIGGER, n.CAUSE, n.CHAIN, "group", n.PLAN_STEPS)
    has_bound = e.has(n.LOWER_BOUND)  # older recordings have no plan bound and method
    extra = (n.LOWER_BOUND, n.PLAN_METHOD) if has_bound else ()
    data, lengths = _event_columns(p, schema.ESCAPES, e, (*cols, *extra))
    data[n.TRIGGER] = _robot_indices(p, "escape", data[n.TRIGGER], index)
    groups = data.pop("group")
    data[n.GROUP_SIZE] = np.array([len(str(g).split(",")) if g else 0 for g in groups], dtype=np.int64)
    data[n.PLAN_STEPS] = np.asarray(data[n.PLAN_STEPS], dtype=np.int64)
    size = len(data[n.PLAN_STEPS])
    bound = data[n.LOWER_BOUND] if has_bound else np.full(size, MISSING_INT)
    data[n.LOWER_BOUND] = np.asarray(bound, dtype=np.int64)
    data[n.PLAN_METHOD] = np.asarray(data[n.PLAN_METHOD] if has_bound else [""] * size, dtype=object)
    return {n.STEP: np.repeat(e.steps, lengths), **data}




def field_values(tensor: Any) -> npt.NDArray[np.float64]:
    """One g/rhs field (an instance of ``Tensor:data``, an Arrow struct scalar) as float64 ``[height,
    width]``, ``inf`` where unreached, exactly as the planner had it: schema 3's ``uint16`` buffer
    (``schema.FIELD_UNREACHED`` = ``inf``) and the ``float32`` of schema 2 and of octile fields (NaN)."""
    shape = tuple(int(d) for d in tensor["shape"].as_py())
    buffer = tensor["buffer"]
    union = buffer.type
    kind = union.field(list(union.type_codes).index(buffer.type_code)).name
    data = np.asarray(buffer.value.values.to_numpy(zero_copy_only=False), dtype=np.float64).reshape(shape)
    unreached = data == schema.FIELD_UNREACHED if kind == "U16" else np.isnan(data)
    return np.where(unreached, np.inf, data)
