"""Read mrd ``.rrd`` recordings (docs/recording-schema.md, schema versions 1 and 2) into tidy pandas tables.

One pass over the file's chunks with the Rerun SDK's RRD reader (no viewer, no server), keeping only the
entities and components the tables below hold. Files are decoded together (``_decode_bulk``: one
Arrow/numpy pass per kind of column for a batch of files); entities may be split over several chunks in
any order, and such a file, or anything else unusual, is decoded alone by ``_decode``, which gathers rows
per entity and sorts them by ``step``. Anything that is not a complete mrd recording of a schema version we
know is refused with a ``RecordingError`` naming the file, because metrics computed from half a run look
just like real ones.

Tables (all keyed by ``run``; see ``mrd.analysis.names``):

* ``runs``: one row per file (file, scenario, planner, seed, width, height, robots, version, cost, ...);
* ``robots``: (run, robot, robot_id, start_x, start_y, goal_x, goal_y), robot = priority index;
* ``steps``: (run, step, robot, x, y, action) for steps 0..T; ``action`` is empty at step T (no move);
* ``conflicts``: (run, step, higher, lower, target, type, template, n_cells, n_cells_total), robots
  as indices;
* ``planner``: (run, step, robot, km, k1, k2, top_k1, top_k2, queue_size, expansions, g, rhs, replan_us),
  steps 0..T-1 (D* fields empty at steps where the robot did not run UpdatePath);
* ``maps``: run -> ground truth ``[y, x]`` uint8; ``sensed``: run -> bool ``[y, x]`` of cells some robot's
  sensors discovered during the run (empty mask when the file has no ``/world/sensed``).
"""

from __future__ import annotations

import json
import os
import shlex
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
from mrd.analysis import names as n

from mrd import schema
from mrd.errors import MrdError, quote, shown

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
_PLANNER_INTS = (n.QUEUE_SIZE, n.EXPANSIONS)
_PLANNER_FIELDS = (*_PLANNER_FLOATS, *_PLANNER_INTS)
_UNUSED = ("/path", "/auv", "/belief", "/g", "/rhs")
_ROW_ID = "rerun.controls.RowId"  # increases in log order: breaks ties within a step


class RecordingError(MrdError):
    """A file is not a complete, readable mrd recording of a supported schema version."""

    def __init__(self, file: str | os.PathLike[str], reason: str) -> None:
        self.file = str(file)
        self.reason = reason
        super().__init__(f"{shown(file)}: {reason}")

    def __reduce__(self) -> tuple[type[RecordingError], tuple[str, str]]:
        # rebuilt from (file, reason) when sent back from a worker process
        return (type(self), (self.file, self.reason))


@dataclass
class RunData:
    """Everything analysis needs from one recording."""

    run: str
    file: str
    info: dict[str, Any]
    robots: pd.DataFrame
    steps: pd.DataFrame
    conflicts: pd.DataFrame
    escapes: pd.DataFrame
    planner: pd.DataFrame
    truth: npt.NDArray[np.uint8]
    sensed: npt.NDArray[np.bool_]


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


@dataclass
class Loaded:
    """Many runs concatenated, plus the files that could not be read and why."""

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

def _open(path: Path) -> Any:
    """A reader of the file (opening reads its footer), through the SDK's public ``rr.chunk.RrdReader``."""
    import rerun as rr

    return rr.chunk.RrdReader(str(path))


def _chunks(reader: Any) -> list[Any]:
    """The analysed chunks of the file's first recording, decoded by the SDK (entities and components
    nobody reads are dropped before they are converted to Arrow)."""
    # through the footer's manifest: only the chunks asked for are decoded (a sequential scan decodes every
    # chunk, and Rerun 0.41 aborts the process on some damaged ones: a fuzz case)
    return list(reader.store().stream().filter(content=_CONTENT, components=_COMPONENTS).to_chunks())


def _has_footer(path: Path) -> bool:
    """Whether the file ends with an RRD footer (``schema.RRD_FOOTER_MAGIC`` and a 4-byte version), read
    from its bytes: the writer writes it last, so a truncated or unfinished file has none."""
    try:
        with open(path, "rb") as fh:
            size = fh.seek(0, os.SEEK_END)
            if size < 12:
                return False
            fh.seek(size - 12)
            return fh.read(8) == schema.RRD_FOOTER_MAGIC
    except OSError:
        return False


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


def _read_chunks(path: Path) -> tuple[dict[str, dict[str, Any]], dict[str, list[pa.RecordBatch]]]:
    """Static components per entity and temporal record batches per entity, in one sequential scan.

    Static components are Python values, except the map's, which stay Arrow scalars (a map can have
    millions of cells)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the SDK warns on footer-less files: checked from the bytes below
        try:
            reader = _open(path)
        except Exception as exc:  # the SDK raises various types for garbage input
            raise _unreadable(path, exc) from None
    # A finished mrd file always ends with a footer (the recorder writes it whole or not at all), so no
    # footer = truncated or unfinished.
    if not _has_footer(path):
        raise RecordingError(path, "truncated or unfinished recording: the file has no footer")
    try:
        static: dict[str, dict[str, Any]] = {}
        temporal: dict[str, list[pa.RecordBatch]] = {}
        for chunk in _chunks(reader):
            entity = chunk.entity_path
            if entity.endswith(_UNUSED):
                continue  # planned paths, AUV boxes, beliefs, fields: drawn by the viewer, not analysed
            rb = chunk.to_record_batch()
            if chunk.is_static:
                comps = static.setdefault(entity, {})
                last = rb.num_rows - 1
                for f in rb.schema:
                    if (f.metadata or {}).get(b"rerun:kind") == b"data":
                        value = rb.column(f.name)[last]
                        comps[f.name] = value if entity == schema.MAP else value.as_py()
            elif rb.schema.get_field_index(n.STEP) >= 0:
                temporal.setdefault(entity, []).append(rb)
    except Exception as exc:
        raise _unreadable(path, exc) from None
    if schema.POSITIONS in temporal:  # schema 2 keeps the positions batch outside /world: the same table
        temporal[schema.ROBOTS] = temporal.pop(schema.POSITIONS)
    return static, temporal


def _unreadable(path: Path, exc: BaseException) -> RecordingError:
    """The SDK could not read the file. One that starts like an ``.rrd`` may come from a Rerun too old for
    this one (Rerun 0.47 migrates 0.41 files itself while loading, docs/recording-schema.md): the error
    names the command that rewrites such a file in the current format."""
    reason = f"not a readable .rrd file ({_short(exc, path)})"
    try:
        with open(path, "rb") as fh:
            rrd = fh.read(len(schema.RRD_HEADER_MAGIC)) == schema.RRD_HEADER_MAGIC
    except OSError:
        rrd = False
    if rrd:
        reason += f"; if an older Rerun wrote it, `rerun rrd migrate {shlex.quote(str(path))}` converts it"
    return RecordingError(path, reason)


def _application_id(path: Path) -> str | None:
    """Application id of the first recording (only for error messages)."""
    try:
        import rerun as rr

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            stores = rr.chunk.RrdReader(str(path)).recordings()
        return stores[0].application_id if stores else None
    except Exception:
        return None


def _short(exc: BaseException, path: Path | None = None) -> str:
    """First line of an SDK error, without the file name it repeats (the RecordingError names it)."""
    text = str(exc).strip().splitlines()
    line = text[0] if text else type(exc).__name__
    if path is not None:
        line = line.replace(f"Failed to read RRD file at {path}: ", "").replace(str(path), "the file")
    return line[:200]


def _prop(props: dict[str, Any], name: str, path: Path, many: bool = False) -> Any:
    if name not in props or props[name] is None:
        raise RecordingError(path, f"property {name!r} missing from {schema.PROPERTIES}")
    value = props[name]
    return list(value) if many else (value[0] if value else None)


# ---- one file ------------------------------------------------------------------------------------------
def load_run(path: str | os.PathLike[str], run: str | None = None) -> RunData:
    """Read one recording; raises RecordingError (naming the file) for anything but a complete mrd run."""
    raw = _read(path, run)
    t = _tables([raw])
    return RunData(raw.run, raw.file, raw.info, t["robots"], t["steps"], t["conflicts"], t["escapes"],
                   t["planner"], raw.truth, raw.sensed)  # fmt: skip


def _read(path: str | os.PathLike[str], run: str | None = None) -> RawRun:
    item = _decode_files([_gather(Path(path), run)])[0]
    if isinstance(item, RecordingError):
        raise item
    return item


@dataclass
class _File:
    """One complete mrd recording of a known schema version, read but not decoded yet."""

    p: Path
    run: str
    props: dict[str, Any]
    static: dict[str, dict[str, Any]]
    temporal: dict[str, list[pa.RecordBatch]]


def _gather(p: Path, run: str | None = None) -> _File:
    if not p.is_file():
        raise RecordingError(p, "no such file" if not p.exists() else "not a file")
    static, temporal = _read_chunks(p)
    props = static.get(schema.PROPERTIES)
    if not props:
        if not static and not temporal and _application_id(p) is None:
            raise RecordingError(p, "the file holds no recording")
        raise RecordingError(
            p,
            f"not an mrd recording (application id {_application_id(p)!r}, no {schema.PROPERTIES} "
            "properties)",
        )
    version = _prop(props, "schema_version", p)
    if version not in schema.READABLE_SCHEMA_VERSIONS:
        raise RecordingError(
            p,
            f"schema version {version} is not supported (this mrd reads "
            f"{', '.join(map(str, schema.READABLE_SCHEMA_VERSIONS))})",
        )
    if "status" not in props:
        raise RecordingError(p, "incomplete run: the end-of-run properties (status, steps) are missing")
    return _File(p, run or p.stem, props, static, temporal)


def _decode_files(files: Sequence[_File]) -> list[RawRun | RecordingError]:
    """Decode files, in order: all together (``_decode_bulk``), except those it finds unusual, which
    ``_decode_one`` decodes alone and either accepts or refuses with the reason."""
    if not files:
        return []
    try:
        return list(_decode_bulk(files))
    except _Anomaly as exc:
        if len(files) == 1:
            return [_one_or_error(files[0])]
        if exc.files:  # known culprits: alone; the rest together again
            out: list[RawRun | RecordingError | None] = [None] * len(files)
            rest = [i for i in range(len(files)) if i not in exc.files]
            for i in exc.files:
                out[i] = _one_or_error(files[i])
            for i, item in zip(rest, _decode_files([files[i] for i in rest]), strict=True):
                out[i] = item
            return [x for x in out if x is not None]
        half = len(files) // 2
        return _decode_files(files[:half]) + _decode_files(files[half:])


def _one_or_error(f: _File) -> RawRun | RecordingError:
    try:
        return _decode_one(f)
    except RecordingError as exc:
        return exc


def _decode_one(f: _File) -> RawRun:
    try:
        return _decode(f.p, f.run, f.props, f.static, f.temporal)
    except RecordingError:
        raise
    except (ValueError, KeyError, TypeError, IndexError, pa.ArrowException) as exc:
        raise RecordingError(f.p, f"corrupt recording ({_short(exc, f.p)})") from None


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


def _decode(
    p: Path,
    run: str,
    props: dict[str, Any],
    static: dict[str, dict[str, Any]],
    temporal: dict[str, list[pa.RecordBatch]],
) -> RawRun:
    """One file, robot by robot: the reference decoder (``_decode_bulk`` must agree with it), whose checks
    name the first problem of a file that is not a well-formed recording."""
    h = _head(p, props, static)
    ids, paths, n_steps = h.ids, h.paths, h.n_steps
    n_robots = len(ids)

    # positions 0..T
    if schema.ROBOTS not in temporal:
        raise RecordingError(p, "no robot positions (/world/robots)")
    pos_e = _Entity(temporal[schema.ROBOTS])
    values, lengths = _flat(pos_e.column(_POSITIONS))
    # ``steps`` is checked against the rows the file holds before anything is sized by it (a crafted
    # steps = 2**40 would otherwise allocate 8 TiB)
    if n_steps < 0 or len(pos_e.steps) != n_steps + 1:
        raise RecordingError(
            p, f"its steps property says {n_steps} steps, but it holds positions at {len(pos_e.steps)} steps "
            "(truncated or corrupt)",
        )
    if not np.array_equal(pos_e.steps, np.arange(n_steps + 1)) or not np.all(lengths == n_robots):
        raise RecordingError(
            p, f"positions do not cover steps 0..{n_steps} with {n_robots} robots each (truncated or corrupt)"
        )
    cells = _cells(p, _points(values), h, n_steps).reshape(n_steps + 1, n_robots, 2)

    # moves: actions, cross-checked against positions
    actions = np.full((n_steps + 1, n_robots), None, dtype=object)
    for i, name in enumerate(paths):
        ent = temporal.get(schema.robot_entity(name, "move"))
        if ent is None:
            if n_steps == 0:
                continue
            raise RecordingError(p, f"no moves for robot {ids[i]} (/robots/{name}/move)")
        mv = _Entity(ent)
        if not np.array_equal(mv.steps, np.arange(n_steps)):
            raise RecordingError(p, f"moves of robot {ids[i]} do not cover steps 0..{n_steps - 1}")
        fx, fy, tx, ty = (mv.scalars(c).astype(np.int64) for c in ("from_x", "from_y", "to_x", "to_y"))
        if not (
            np.array_equal(fx, cells[:-1, i, 0])
            and np.array_equal(fy, cells[:-1, i, 1])
            and np.array_equal(tx, cells[1:, i, 0])
            and np.array_equal(ty, cells[1:, i, 1])
        ):
            raise RecordingError(p, f"moves of robot {ids[i]} disagree with /world/robots positions")
        actions[:-1, i] = mv.scalars("action")

    # robot-major order (all steps of robot 0, then robot 1, ...), the order metrics sort into anyway
    steps: Columns = {
        n.STEP: np.tile(np.arange(n_steps + 1, dtype=np.int64), n_robots),
        n.ROBOT: np.repeat(np.arange(n_robots, dtype=np.int64), n_steps + 1),
        n.X: cells[:, :, 0].T.reshape(-1),
        n.Y: cells[:, :, 1].T.reshape(-1),
        n.ACTION: actions.T.reshape(-1),
    }
    robots = _robots_table(h)
    planner = _planner_table(paths, temporal, n_steps)
    conflicts = _conflict_table(p, ids, temporal)
    escapes = _escape_table(p, ids, temporal)
    sensed = _sensed(temporal, h.width, h.height)
    info = _info(p, run, props, h)
    tables = {
        "robots": robots, "steps": steps, "conflicts": conflicts, "escapes": escapes, "planner": planner,
    }  # fmt: skip
    return RawRun(run, str(p), info, tables, h.truth, sensed)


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


PLANNER_COLUMNS = [n.RUN, n.STEP, n.ROBOT, n.KM, n.K1, n.K2, n.TOP_K1, n.TOP_K2, n.QUEUE_SIZE, n.EXPANSIONS,
                   n.G, n.RHS, n.REPLAN_US]  # fmt: skip
_PLANNER_SOURCES = (None, n.REPLAN_US, n.EXPANSIONS)
"""Where planner rows come from, in order: D* rows (``/robots/<id>/dstar``), then the series
``/metrics/<id>/replan_us`` and ``/metrics/<id>/expansions``; a series only fills steps still empty."""


def _planner_entity(name: str, metric: str | None) -> str:
    return schema.robot_entity(name, "dstar") if metric is None else schema.metric_entity(name, metric)


def _planner_table(paths: list[str], temporal: dict[str, list[pa.RecordBatch]], n_steps: int) -> Columns:
    """Planner bookkeeping for steps 0..T-1 of every robot that has any (filled by step index, no joins)."""
    value_cols = PLANNER_COLUMNS[3:]
    blocks: list[Columns] = []
    for i, name in enumerate(paths):
        cols = {c: np.full(n_steps, np.nan) for c in value_cols}
        found = False
        for metric in _PLANNER_SOURCES:
            entity = _planner_entity(name, metric)
            if entity not in temporal:
                continue
            e = _Entity(temporal[entity])
            ok = (e.steps >= 0) & (e.steps < n_steps)
            idx = e.steps[ok]
            found = True
            if metric is None:
                for c in _PLANNER_FIELDS:
                    if e.has(c):
                        cols[c][idx] = e.scalars(c)[ok].astype(np.float64)
            else:
                values = e.scalars(_SCALARS)[ok].astype(np.float64)
                target = cols[metric]
                fill = np.isnan(target[idx])  # expansions: D* rows win, the metric fills steps without them
                target[idx[fill]] = values[fill]
        if found:
            cols[n.STEP] = np.arange(n_steps, dtype=np.int64)
            cols[n.ROBOT] = np.full(n_steps, i, dtype=np.int64)
            blocks.append(cols)
    if not blocks:
        return {}
    return {c: np.concatenate([b[c] for b in blocks]) for c in PLANNER_COLUMNS[1:]}


# ---- many files at once ----------------------------------------------------------------------------------
class _Anomaly(Exception):
    """``_decode_bulk`` met something it does not handle: ``files`` (indices) if it knows where."""

    def __init__(self, files: Iterable[int] = ()) -> None:
        super().__init__()
        self.files = set(files)


def _owners(counts: npt.NDArray[np.int64]) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """For consecutive segments of ``counts`` rows: each row's segment, and each row's index within it."""
    starts = np.cumsum(counts) - counts
    owner = np.repeat(np.arange(len(counts)), counts)
    return owner, np.arange(int(counts.sum())) - starts[owner]


def _segments(
    rbs: list[pa.RecordBatch], owner_file: npt.NDArray[np.int64]
) -> tuple[pa.RecordBatch, npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Record batches of one kind of entity (one per segment) as one batch: (batch, per row: segment, row
    within the segment, step). Steps must increase strictly within a segment."""
    big = rbs[0] if len(rbs) == 1 else pa.concat_batches(rbs)  # ArrowInvalid unless the schemas agree
    counts = np.array([rb.num_rows for rb in rbs], dtype=np.int64)
    seg, row = _owners(counts)
    steps = np.asarray(big.column(n.STEP).to_numpy(), dtype=np.int64)
    unsorted = (row[1:] > 0) & (steps[1:] <= steps[:-1])
    if unsorted.any():
        raise _Anomaly(owner_file[seg[1:][unsorted]].tolist())
    return big, seg, row, steps


def _bulk_scalars(
    big: pa.RecordBatch, names: Sequence[str], file_of_row: npt.NDArray[np.int64]
) -> dict[str, npt.NDArray[Any]]:
    """Columns that must hold exactly one instance per row, as numpy (``_Anomaly`` naming the files of rows
    that do not)."""
    out: dict[str, npt.NDArray[Any]] = {}
    for c in names:
        arr = big.column(c)
        offsets = arr.offsets.to_numpy()
        bad = offsets[1:] - offsets[:-1] != 1
        if arr.null_count:
            bad |= arr.is_null().to_numpy(zero_copy_only=False)
        if bad.any():
            raise _Anomaly(file_of_row[bad].tolist())
        values = arr.values.slice(int(offsets[0]), len(arr))
        if values.null_count:
            raise _Anomaly()
        out[c] = values.to_numpy(zero_copy_only=False)
    return out


def _decode_bulk(files: Sequence[_File]) -> list[RawRun]:
    """Decode many files with one Arrow/numpy pass per kind of column instead of one per robot and file.

    Exactly ``_decode``'s result for well-formed files; anything else (a missing or split entity, a file
    ``_decode`` would refuse, ...) raises ``_Anomaly`` so that those files are decoded one by one."""
    try:
        return _bulk(files)
    except _Anomaly:
        raise
    except Exception as exc:  # an unexpected shape somewhere: the careful path decides
        raise _Anomaly() from exc


def _one_batch(f: _File, entity: str) -> pa.RecordBatch | None:
    batches = f.temporal.get(entity)
    if batches is None:
        return None
    if len(batches) != 1:  # split over chunks: _decode gathers and sorts them
        raise _Anomaly()
    return batches[0]


def _bulk(files: Sequence[_File]) -> list[RawRun]:
    bad: set[int] = set()
    heads: list[_Head] = []
    infos: list[dict[str, Any]] = []
    for i, f in enumerate(files):
        try:
            h = _head(f.p, f.props, f.static)
            heads.append(h)
            infos.append(_info(f.p, f.run, f.props, h))
            if h.n_steps < 1:
                bad.add(i)
        except Exception:
            bad.add(i)
    if bad:
        raise _Anomaly(bad)
    n_files = len(files)
    T = np.array([h.n_steps for h in heads], dtype=np.int64)
    R = np.array([len(h.ids) for h in heads], dtype=np.int64)

    # positions: one row per step 0..T, R instances each
    pos: list[pa.RecordBatch] = []
    for i, f in enumerate(files):
        try:
            rb = _one_batch(f, schema.ROBOTS)
        except _Anomaly:
            rb = None
        if rb is None or rb.num_rows != T[i] + 1:
            bad.add(i)
        else:
            pos.append(rb)
    if bad:
        raise _Anomaly(bad)
    big, seg, row, steps = _segments(pos, np.arange(n_files))
    values, lengths = _flat(big.column(_POSITIONS))
    wrong = (steps != row) | (lengths != R[seg])
    if wrong.any():
        raise _Anomaly(seg[wrong].tolist())
    pts = _points(values)
    wide = np.array([h.width for h in heads], dtype=np.float64)[seg]
    high = np.array([h.height for h in heads], dtype=np.float64)[seg]
    row_of = np.repeat(np.arange(len(lengths)), lengths)  # the position row of each point
    x, y = pts[:, 0], pts[:, 1]  # a comparison with NaN is False: NaN is not inside
    inside = (x >= 0) & (y >= 0) & (x < wide[row_of]) & (y < high[row_of])
    off = np.logical_not(inside)
    if off.any():  # NaN, infinite or off the map: _decode names the step and robot
        raise _Anomaly(seg[row_of[off]].tolist())
    cells = np.floor(pts).astype(np.int64)  # (sum (T+1) R, 2): file by file, step-major
    cell0 = np.cumsum((T + 1) * R) - (T + 1) * R

    # moves: R entities per file, rows at steps 0..T-1; cross-checked against positions
    mv: list[pa.RecordBatch] = []
    mv_file: list[int] = []
    mv_robot: list[int] = []
    for i, f in enumerate(files):
        try:
            rbs = [_one_batch(f, schema.robot_entity(name, "move")) for name in heads[i].paths]
        except _Anomaly:
            bad.add(i)
            continue
        if any(rb is None or rb.num_rows != T[i] for rb in rbs):
            bad.add(i)
            continue
        mv.extend(rb for rb in rbs if rb is not None)
        mv_file.extend([i] * len(rbs))
        mv_robot.extend(range(len(rbs)))
    if bad:
        raise _Anomaly(bad)
    seg_file, seg_robot = np.array(mv_file, dtype=np.int64), np.array(mv_robot, dtype=np.int64)
    big, seg, row, steps = _segments(mv, seg_file)
    f_of, r_of = seg_file[seg], seg_robot[seg]
    if not np.array_equal(steps, row):
        raise _Anomaly(f_of[steps != row].tolist())
    v = _bulk_scalars(big, _MOVE, f_of)
    at = cell0[f_of] + steps * R[f_of] + r_of  # the cell row of p_t; p_{t+1} is R rows further
    wrong = np.zeros(len(steps), dtype=bool)
    for k, c in enumerate(_MOVE[:4]):  # from_x, from_y = p_t; to_x, to_y = p_{t+1}
        wrong |= np.asarray(v[c], dtype=np.int64) != cells[at + (R[f_of] if k >= 2 else 0), k % 2]
    if wrong.any():
        raise _Anomaly(f_of[wrong].tolist())

    # steps tables, robot-major per file: cell rows gathered, actions placed (None at step T)
    f_s, local = _owners((T + 1) * R)
    r_s, t_s = local // (T[f_s] + 1), local % (T[f_s] + 1)
    gathered = cells[cell0[f_s] + t_s * R[f_s] + r_s]
    actions = np.full(len(local), None, dtype=object)
    actions[cell0[f_of] + r_of * (T[f_of] + 1) + steps] = v[n.ACTION]

    planner = _bulk_planner(files, heads, T)
    conflicts_of = _bulk_conflicts(files, heads)
    out: list[RawRun] = []
    for i, f in enumerate(files):
        h = heads[i]
        a, b = int(cell0[i]), int(cell0[i] + (T[i] + 1) * R[i])
        conflicts = conflicts_of[i]
        try:
            escapes = _escape_table(f.p, h.ids, f.temporal)
            sensed = _sensed(f.temporal, h.width, h.height)
        except Exception:
            bad.add(i)
            continue
        steps_t: Columns = {
            n.STEP: t_s[a:b], n.ROBOT: r_s[a:b], n.X: gathered[a:b, 0], n.Y: gathered[a:b, 1],
            n.ACTION: actions[a:b],
        }  # fmt: skip
        tables = {
            "robots": _robots_table(h), "steps": steps_t, "conflicts": conflicts, "escapes": escapes,
            "planner": planner[i],
        }  # fmt: skip
        out.append(RawRun(f.run, str(f.p), infos[i], tables, h.truth, sensed))
    if bad:
        raise _Anomaly(bad)
    return out


def _bulk_conflicts(files: Sequence[_File], heads: list[_Head]) -> list[Columns]:
    """``_conflict_table`` of every file: the columns decoded once, robot ids mapped through one table."""
    out: list[Columns] = [{} for _ in files]
    groups: dict[bool, list[int]] = {}  # recordings with and without new_cells have different schemas
    bad: set[int] = set()
    for i, f in enumerate(files):
        try:
            rb = _one_batch(f, schema.CONFLICTS)
        except _Anomaly:
            bad.add(i)
            continue
        if rb is not None:
            groups.setdefault(rb.schema.get_field_index("new_cells") >= 0, []).append(i)
    if bad:
        raise _Anomaly(bad)
    for has_new, members in groups.items():
        idx = np.array(members, dtype=np.int64)
        big, seg, _, steps = _segments([files[i].temporal[schema.CONFLICTS][0] for i in members], idx)
        file_of_row = idx[seg]
        values: dict[str, pa.Array] = {}
        lengths: npt.NDArray[np.int64] | None = None
        for c in _CONFLICT if has_new else _CONFLICT[:-1]:
            values[c], ls = _flat(big.column(c))
            if lengths is None:
                lengths = ls
            elif not np.array_equal(ls, lengths):  # _conflict_table names this
                raise _Anomaly(file_of_row[ls != lengths].tolist())
            if values[c].null_count:
                raise _Anomaly(np.unique(file_of_row[lengths > 0]).tolist())
        assert lengths is not None
        owner = np.repeat(file_of_row, lengths)  # the file of each conflict
        cols: Columns = {n.STEP: np.repeat(steps, lengths)}
        for c in (n.HIGHER, n.LOWER, n.TARGET):
            encoded = values[c].dictionary_encode()
            names = encoded.dictionary.to_pylist()
            lookup = np.full((len(files), max(len(names), 1)), -1, dtype=np.int64)
            for i in members:
                index = {rid: k for k, rid in enumerate(heads[i].ids)}
                lookup[i, : len(names)] = [index.get(name, -1) for name in names]
            robots = lookup[owner, encoded.indices.to_numpy(zero_copy_only=False)]
            if (robots < 0).any():  # a robot id the file does not have: _conflict_table names it
                raise _Anomaly(owner[robots < 0].tolist())
            cols[c] = robots
        for c in (n.TYPE, n.TEMPLATE):
            cols[c] = values[c].to_numpy(zero_copy_only=False)
        cols[n.N_CELLS_TOTAL] = np.asarray(values["n_cells"].to_numpy(zero_copy_only=False), dtype=np.int64)
        cols[n.N_CELLS] = (
            np.asarray(values["new_cells"].to_numpy(zero_copy_only=False), dtype=np.int64)
            if has_new
            else np.full(len(owner), MISSING_INT, dtype=np.int64)
        )
        first = np.searchsorted(owner, idx, side="left")
        last = np.searchsorted(owner, idx, side="right")
        for i, a, b in zip(members, first.tolist(), last.tolist(), strict=True):
            out[i] = {c: v[a:b] for c, v in cols.items()}
    return out


def _bulk_planner(files: Sequence[_File], heads: list[_Head], T: npt.NDArray[np.int64]) -> list[Columns]:
    """``_planner_table`` of every file: each source decoded once for all files and robots."""
    value_cols = PLANNER_COLUMNS[3:]
    bad: set[int] = set()
    found: list[list[int]] = []  # per file: the robots with planner rows
    for i, f in enumerate(files):
        robots = []
        for r, name in enumerate(heads[i].paths):
            try:
                present = [_one_batch(f, _planner_entity(name, m)) is not None for m in _PLANNER_SOURCES]
            except _Anomaly:
                bad.add(i)
                break
            if any(present):
                robots.append(r)
        found.append(robots)
    if bad:
        raise _Anomaly(bad)
    blocks = np.array([len(r) for r in found], dtype=np.int64)
    block0 = np.cumsum(blocks) - blocks  # first block of each file
    rank = [{r: k for k, r in enumerate(robots)} for robots in found]
    total = int((blocks * T).sum())
    cols = {c: np.full(total, np.nan) for c in value_cols}
    row0 = np.cumsum(blocks * T) - blocks * T  # first planner row of each file
    for metric in _PLANNER_SOURCES:
        rbs: list[pa.RecordBatch] = []
        seg_file: list[int] = []
        seg_block: list[int] = []
        for i, f in enumerate(files):
            for r, name in enumerate(heads[i].paths):
                rb = _one_batch(f, _planner_entity(name, metric))
                if rb is not None:
                    rbs.append(rb)
                    seg_file.append(i)
                    seg_block.append(rank[i][r])
        if not rbs:
            continue
        sf = np.array(seg_file, dtype=np.int64)
        big, seg, _, steps = _segments(rbs, sf)
        f_of = sf[seg]
        ok = (steps >= 0) & (steps < T[f_of])
        idx = (row0[f_of] + np.array(seg_block, dtype=np.int64)[seg] * T[f_of] + steps)[ok]
        if metric is None:
            names = [c for c in _PLANNER_FIELDS if big.schema.get_field_index(c) >= 0]
            for c, values in _bulk_scalars(big, names, f_of).items():
                cols[c][idx] = values[ok].astype(np.float64)
        else:
            values = _bulk_scalars(big, [_SCALARS], f_of)[_SCALARS][ok].astype(np.float64)
            target = cols[metric]
            fill = np.isnan(target[idx])  # expansions: D* rows win, the metric fills steps without them
            target[idx[fill]] = values[fill]
    f_p, local = _owners(blocks * T)
    step = local % T[f_p]
    robot_all = np.array([r for robots in found for r in robots], dtype=np.int64)
    robot = robot_all[block0[f_p] + local // T[f_p]]
    out: list[Columns] = []
    for i in range(len(files)):
        if not found[i]:
            out.append({})
            continue
        a, b = int(row0[i]), int(row0[i] + blocks[i] * T[i])
        table: Columns = {n.STEP: step[a:b], n.ROBOT: robot[a:b]}
        table.update({c: cols[c][a:b] for c in value_cols})
        out.append({c: table[c] for c in PLANNER_COLUMNS[1:]})
    return out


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


# ---- many files ----------------------------------------------------------------------------------------
def find_recordings(paths: Iterable[str | os.PathLike[str]]) -> tuple[list[Path], list[Path]]:
    """Expand arguments into .rrd files: (files named explicitly, files found in directories, sorted)."""
    explicit: list[Path] = []
    found: list[Path] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            found.extend(sorted(q for q in p.rglob("*.rrd") if q.is_file() and not q.name.startswith(".")))
        else:
            explicit.append(p)
    return explicit, found


def run_keys(files: Sequence[Path]) -> list[str]:
    """Run keys: file stems, or the full paths for stems that occur more than once."""
    stems = [f.stem for f in files]
    dup = {s for s in stems if stems.count(s) > 1} if len(set(stems)) < len(stems) else set()
    return [str(f) if f.stem in dup else f.stem for f in files]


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


def _tables(raws: Sequence[RawRun]) -> dict[str, pd.DataFrame]:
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
            for c in _PLANNER_INTS:
                data[c] = pd.array(np.round(data[c]), dtype="Int64")
        if name == "conflicts":  # NA where the recording did not say (files before new_cells)
            data[n.N_CELLS] = pd.array(data[n.N_CELLS], dtype="Int64")
            data[n.N_CELLS][data[n.N_CELLS] == MISSING_INT] = pd.NA
        for c in _STR_COLUMNS & set(cols):
            data[c] = pd.array(data[c], dtype="string")
        out[name] = pd.DataFrame(data, columns=cols)
    return out


def _load_batch(batch: list[tuple[str, str]]) -> list[RawRun | RecordingError]:
    """Read (file, run key) pairs and decode them together; errors are returned in place of their run."""
    out: list[RawRun | RecordingError | None] = [None] * len(batch)
    read: list[_File] = []
    where: list[int] = []
    for k, (file, key) in enumerate(batch):
        try:
            read.append(_gather(Path(file), key))
            where.append(k)
        except RecordingError as exc:
            out[k] = exc
    for k, item in zip(where, _decode_files(read), strict=True):
        out[k] = item
    return [x for x in out if x is not None]


def combine(items: Iterable[RawRun | RecordingError]) -> Loaded:
    """Concatenate decoded runs into tables (errors go to ``skipped``)."""
    raws: list[RawRun] = []
    skipped: list[RecordingError] = []
    for item in items:
        if isinstance(item, RecordingError):
            skipped.append(item)
        else:
            raws.append(item)
    t = _tables(raws)
    return Loaded(
        runs=t["runs"], robots=t["robots"], steps=t["steps"], conflicts=t["conflicts"], escapes=t["escapes"],
        planner=t["planner"], maps={r.run: r.truth for r in raws}, sensed={r.run: r.sensed for r in raws},
        skipped=skipped,
    )  # fmt: skip


POOL_MIN_SECONDS = 4.0
"""Worker processes are started only for loads estimated to take longer than this in one process: each
worker costs about half a second of CPU to start (imports) plus the pickling of what it read. Measured on
2 idle CPUs (1,000 small recordings and subsets of them): two workers save 4% of the wall time on a 1.5 s
load (at +50% CPU), 11% on 2.7 s (+46%) and 28% on 4.8 s (+24%)."""
BATCH_SIZE = 32
"""Files read and decoded together (one Arrow/numpy pass per kind of column; bounded so that progress
moves and memory stays small)."""


def usable_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def auto_workers(files_left: int, seconds_per_file: float) -> int:
    """Worker processes worth starting for ``files_left`` files that take ``seconds_per_file`` of CPU each
    here: 1 (none) unless the work is long and at least two CPUs are idle enough to take it."""
    if files_left * seconds_per_file < POOL_MIN_SECONDS:
        return 1
    try:
        others = max(os.getloadavg()[0] - 1.0, 0.0)  # the load average counts this process too
    except OSError:  # pragma: no cover
        others = 0.0
    free = int(usable_cpus() - others)
    return min(free, 8) if free >= 2 else 1


def iter_load(
    files: Sequence[str | os.PathLike[str]],
    workers: int | None = None,
    batch_size: int = BATCH_SIZE,
    progress: Callable[[int], None] | None = None,
) -> list[RawRun | RecordingError]:
    """Load files, keeping input order; errors are returned, not raised.

    ``workers=None`` decides from measurement: the first batch is loaded here and timed, and the rest
    goes to worker processes only if ``auto_workers`` says they pay. ``workers=1`` never starts any."""
    paths = [Path(f) for f in files]
    jobs = list(zip(map(str, paths), run_keys(paths), strict=True))
    batches = [jobs[i : i + batch_size] for i in range(0, len(jobs), batch_size)]
    out: list[RawRun | RecordingError] = []
    done = 0
    if workers is None:
        workers = 1
        if len(batches) > 1 and usable_cpus() > 1:
            t0 = time.process_time()
            out.extend(_load_batch(batches[0]))
            if progress:
                progress(len(batches[0]))
            done = 1
            per_file = (time.process_time() - t0) / len(batches[0])
            workers = auto_workers(len(jobs) - len(batches[0]), per_file)
    rest = batches[done:]
    if workers <= 1 or len(rest) <= 1:
        for b in rest:
            out.extend(_load_batch(b))
            if progress:
                progress(len(b))
        return out
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        for b, res in zip(rest, pool.map(_load_batch, rest), strict=True):
            out.extend(res)
            if progress:
                progress(len(b))
    return out


def load_many(
    paths: Iterable[str | os.PathLike[str]],
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> Loaded:
    """Load files and directories (every ``*.rrd`` below them); unreadable files are skipped and reported."""
    explicit, found = find_recordings(paths)
    return combine(iter_load([*explicit, *found], workers=workers, progress=progress))
