"""Read mrd ``.rrd`` recordings (docs/recording-schema.md, schema version 1) into tidy pandas tables.

One pass over the file's chunks with ``rerun.chunk.RrdReader`` (no viewer, no server): entities may be
split over several chunks in any order, so rows are always gathered per entity and sorted by ``step``.
Anything that is not a complete mrd recording of a schema version we know is refused with a
``RecordingError`` naming the file, because metrics computed from half a run look just like real ones.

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
import rerun as rr
from mrd.analysis import names as n

from mrd import schema
from mrd.errors import MrdError

_CONTENT = [
    schema.PROPERTIES,
    schema.MAP,
    schema.ROBOTS,
    schema.SENSED,
    f"{schema.ROBOTS_ROOT}/**",
    f"{schema.METRICS}/**",
    schema.CONFLICTS,
    schema.ESCAPES,
]
_PLANNER_FLOATS = (n.KM, n.K1, n.K2, n.TOP_K1, n.TOP_K2, n.G, n.RHS)
_PLANNER_INTS = (n.QUEUE_SIZE, n.EXPANSIONS)
_UNUSED = ("/path", "/auv", "/belief", "/g", "/rhs")
_ROW_ID = "rerun.controls.RowId"  # increases in log order: breaks ties within a step


class RecordingError(MrdError):
    """A file is not a complete, readable mrd recording of a supported schema version."""

    def __init__(self, file: str | os.PathLike[str], reason: str) -> None:
        self.file = str(file)
        self.reason = reason
        super().__init__(f"{file}: {reason}")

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
class _Raw:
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
class _Entity:
    """Rows of one entity gathered from all its temporal chunks, sorted by (step, row id)."""

    def __init__(self, batches: list[pa.RecordBatch]) -> None:
        if len(batches) == 1:
            table = pa.Table.from_batches(batches)
        else:
            table = pa.concat_tables([pa.Table.from_batches([b]) for b in batches], promote_options="default")
        steps = table.column(n.STEP).to_numpy().astype(np.int64)
        if len(steps) > 1 and not bool(np.all(steps[1:] > steps[:-1])):
            table = table.sort_by([(n.STEP, "ascending"), (_ROW_ID, "ascending")])
            steps = table.column(n.STEP).to_numpy().astype(np.int64)
        self.table = table
        self.steps = steps

    def has(self, name: str) -> bool:
        return name in self.table.schema.names

    def lists(self, name: str) -> tuple[npt.NDArray[Any], npt.NDArray[np.int64]]:
        """Flattened instances of a list component and the number of instances per row."""
        col = self.table.column(name)
        arr = col.chunk(0) if col.num_chunks == 1 else col.combine_chunks()
        if arr.null_count:
            arr = pc.fill_null(arr, pa.scalar([], arr.type))
        offsets = arr.offsets.to_numpy()
        values = arr.values.slice(int(offsets[0]), int(offsets[-1] - offsets[0]))
        return values.to_numpy(zero_copy_only=False), np.diff(offsets).astype(np.int64)

    def scalars(self, name: str) -> npt.NDArray[Any]:
        """One value per row (a list component logged with exactly one instance per row)."""
        values, lengths = self.lists(name)
        if not np.all(lengths == 1):
            raise ValueError(f"{name} must have exactly one instance per row")
        return values


def _read_chunks(path: Path) -> tuple[dict[str, dict[str, Any]], dict[str, list[pa.RecordBatch]]]:
    """Static components per entity and temporal record batches per entity, in one sequential scan."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            reader = rr.chunk.RrdReader(str(path))
        except Exception as exc:  # the SDK raises various types for garbage input
            raise RecordingError(path, f"not a readable .rrd file ({_short(exc, path)})") from None
    # Opening reads the footer (manifest); the SDK only warns when there is none. A finished mrd file always
    # has one (the recorder renames it into place after closing), so no footer = truncated or unfinished.
    if any("no footer" in str(w.message) for w in caught):
        raise RecordingError(path, "truncated or unfinished recording: the file has no footer")
    try:
        chunks = reader.stream().filter(content=_CONTENT).to_chunks()
        static: dict[str, dict[str, Any]] = {}
        temporal: dict[str, list[pa.RecordBatch]] = {}
        for chunk in chunks:
            if chunk.entity_path.endswith(_UNUSED):
                continue  # planned paths, AUV boxes, beliefs, fields: drawn by the viewer, not analysed
            rb = chunk.to_record_batch()
            if chunk.is_static:
                comps = static.setdefault(chunk.entity_path, {})
                for f in rb.schema:
                    if (f.metadata or {}).get(b"rerun:kind") == b"data":
                        comps[f.name] = rb.column(f.name)[rb.num_rows - 1].as_py()
            elif n.STEP in rb.schema.names:
                temporal.setdefault(chunk.entity_path, []).append(rb)
    except Exception as exc:
        raise RecordingError(path, f"not a readable .rrd file ({_short(exc, path)})") from None
    return static, temporal


def _application_id(path: Path) -> str | None:
    """Application id of the first recording (only for error messages)."""
    try:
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


def _read(path: str | os.PathLike[str], run: str | None = None) -> _Raw:
    p = Path(path)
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
    try:
        return _decode(p, run or p.stem, props, static, temporal)
    except RecordingError:
        raise
    except (ValueError, KeyError, TypeError, IndexError, pa.ArrowException) as exc:
        raise RecordingError(p, f"corrupt recording ({_short(exc, p)})") from None


def _decode(
    p: Path,
    run: str,
    props: dict[str, Any],
    static: dict[str, dict[str, Any]],
    temporal: dict[str, list[pa.RecordBatch]],
) -> _Raw:
    ids = [str(v) for v in _prop(props, "robot_ids", p, many=True)]
    paths = [str(v) for v in _prop(props, "robot_paths", p, many=True)]
    starts = np.asarray(_prop(props, "starts", p, many=True), dtype=np.int64).reshape(-1, 2)
    goals = np.asarray(_prop(props, "goals", p, many=True), dtype=np.int64).reshape(-1, 2)
    n_robots = len(ids)
    if not (len(paths) == len(starts) == len(goals) == n_robots) or n_robots == 0:
        raise RecordingError(p, "robot_ids, robot_paths, starts and goals disagree on the number of robots")
    width, height = int(_prop(props, "width", p)), int(_prop(props, "height", p))
    n_steps = int(_prop(props, "steps", p))
    try:
        extra = json.loads(props.get("extra", ["{}"])[0] or "{}")
    except (json.JSONDecodeError, TypeError):
        extra = {}
    connectivity = int(extra.get("connectivity", 8)) if isinstance(extra, dict) else 8

    # map
    img = static.get(schema.MAP, {})
    if "SegmentationImage:buffer" not in img:
        raise RecordingError(p, "no /world/map segmentation image")
    buf = np.asarray(img["SegmentationImage:buffer"][0], dtype=np.uint8)
    fmt = img["SegmentationImage:format"][0]
    if (int(fmt["width"]), int(fmt["height"])) != (width, height) or buf.size != width * height:
        raise RecordingError(p, f"{schema.MAP} is not a {width}x{height} uint8 image")
    truth = buf.reshape(height, width).copy()

    # positions 0..T
    if schema.ROBOTS not in temporal:
        raise RecordingError(p, "no robot positions (/world/robots)")
    pos_e = _Entity(temporal[schema.ROBOTS])
    flat, lengths = pos_e.lists("Points2D:positions")
    if not np.array_equal(pos_e.steps, np.arange(n_steps + 1)) or not np.all(lengths == n_robots):
        raise RecordingError(
            p, f"positions do not cover steps 0..{n_steps} with {n_robots} robots each (truncated or corrupt)"
        )
    cells = (
        np.floor(np.stack(list(flat)).astype(np.float64)).astype(np.int64).reshape(n_steps + 1, n_robots, 2)
    )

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
    robots: Columns = {
        n.ROBOT: np.arange(n_robots, dtype=np.int64),
        n.ROBOT_ID: np.array(ids, dtype=object),
        n.START_X: starts[:, 0],
        n.START_Y: starts[:, 1],
        n.GOAL_X: goals[:, 0],
        n.GOAL_Y: goals[:, 1],
    }

    planner = _planner_table(paths, temporal, n_steps)
    conflicts = _conflict_table(p, ids, temporal)
    escapes = _escape_table(p, ids, temporal)

    sensed = np.zeros((height, width), dtype=bool)
    if schema.SENSED in temporal:
        se = _Entity(temporal[schema.SENSED])
        centres, counts = se.lists("Boxes2D:centers")
        if len(counts):
            last = centres[len(centres) - counts[-1] :]
            for c in last:
                x, y = int(np.floor(c[0])), int(np.floor(c[1]))
                if 0 <= x < width and 0 <= y < height:
                    sensed[y, x] = True

    info: dict[str, Any] = {
        n.RUN: run,
        n.FILE: str(p),
        n.SCENARIO: _prop(props, "scenario", p),
        n.PLANNER: _prop(props, "planner", p),
        n.SEED: int(_prop(props, "seed", p)),
        n.WIDTH: width,
        n.HEIGHT: height,
        n.ROBOTS: n_robots,
        n.VERSION: props.get("mrd_version", [None])[0],
        n.SCHEMA_VERSION: int(_prop(props, "schema_version", p)),
        n.COST: _prop(props, "cost", p),
        n.CORNER_CUTTING: bool(_prop(props, "corner_cutting", p)),
        n.CONNECTIVITY: connectivity,
        n.SENSING_RADIUS: props.get("sensing_radius", [None])[0],
        n.MAX_STEPS: props.get("max_steps", [None])[0],
        n.STATUS: _prop(props, "status", p),
        n.STEPS_TAKEN: n_steps,
        n.DESCRIPTION: props.get("description", [""])[0],
    }
    tables = {
        "robots": robots, "steps": steps, "conflicts": conflicts, "escapes": escapes, "planner": planner,
    }  # fmt: skip
    return _Raw(run, str(p), info, tables, truth, sensed)


PLANNER_COLUMNS = [n.RUN, n.STEP, n.ROBOT, n.KM, n.K1, n.K2, n.TOP_K1, n.TOP_K2, n.QUEUE_SIZE, n.EXPANSIONS,
                   n.G, n.RHS, n.REPLAN_US]  # fmt: skip


def _planner_table(paths: list[str], temporal: dict[str, list[pa.RecordBatch]], n_steps: int) -> Columns:
    """Planner bookkeeping for steps 0..T-1 of every robot that has any (filled by step index, no joins)."""
    value_cols = PLANNER_COLUMNS[3:]
    blocks: list[Columns] = []
    for i, name in enumerate(paths):
        cols = {c: np.full(n_steps, np.nan) for c in value_cols}
        found = False
        sources: list[tuple[str, str | None]] = [(schema.robot_entity(name, "dstar"), None)]
        sources += [(schema.metric_entity(name, m), m) for m in (n.REPLAN_US, n.EXPANSIONS)]
        for entity, metric in sources:
            if entity not in temporal:
                continue
            e = _Entity(temporal[entity])
            ok = (e.steps >= 0) & (e.steps < n_steps)
            idx = e.steps[ok]
            found = True
            if metric is None:
                for c in (*_PLANNER_FLOATS, *_PLANNER_INTS):
                    if e.has(c):
                        cols[c][idx] = e.scalars(c)[ok].astype(np.float64)
            else:
                values = e.scalars("Scalars:scalars")[ok].astype(np.float64)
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
    data, lengths = _event_columns(p, schema.ESCAPES, e, cols)
    data[n.TRIGGER] = _robot_indices(p, "escape", data[n.TRIGGER], index)
    groups = data.pop("group")
    data[n.GROUP_SIZE] = np.array([len(str(g).split(",")) if g else 0 for g in groups], dtype=np.int64)
    data[n.PLAN_STEPS] = np.asarray(data[n.PLAN_STEPS], dtype=np.int64)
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
    "escapes": [n.RUN, n.STEP, n.ACTION, n.TRIGGER, n.CAUSE, n.CHAIN, n.GROUP_SIZE, n.PLAN_STEPS],
    "planner": PLANNER_COLUMNS,
}  # fmt: skip
_INT_COLUMNS = {n.STEP, n.ROBOT, n.X, n.Y, n.START_X, n.START_Y, n.GOAL_X, n.GOAL_Y, n.HIGHER, n.LOWER,
                n.TARGET, n.N_CELLS_TOTAL, n.TRIGGER, n.GROUP_SIZE, n.PLAN_STEPS}  # fmt: skip
MISSING_INT = -1
"""Stands for "not recorded" in an integer event column until the table makes it a nullable NA."""
_STR_COLUMNS = {n.ACTION}


def _tables(raws: Sequence[_Raw]) -> dict[str, pd.DataFrame]:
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


def _load_batch(batch: list[tuple[str, str]]) -> list[_Raw | RecordingError]:
    out: list[_Raw | RecordingError] = []
    for file, key in batch:
        try:
            out.append(_read(file, key))
        except RecordingError as exc:
            out.append(exc)
    return out


def combine(items: Iterable[_Raw | RecordingError]) -> Loaded:
    """Concatenate decoded runs into tables (errors go to ``skipped``)."""
    raws: list[_Raw] = []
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


def iter_load(
    files: Sequence[str | os.PathLike[str]],
    workers: int | None = None,
    batch_size: int = 25,
    progress: Callable[[int], None] | None = None,
) -> list[_Raw | RecordingError]:
    """Load files (in parallel when ``workers`` > 1), keeping input order; errors are returned, not raised."""
    paths = [Path(f) for f in files]
    jobs = list(zip(map(str, paths), run_keys(paths), strict=True))
    if workers is None:
        workers = min(os.cpu_count() or 1, 8) if len(jobs) >= 4 * batch_size else 1
    batches = [jobs[i : i + batch_size] for i in range(0, len(jobs), batch_size)]
    out: list[_Raw | RecordingError] = []
    if workers <= 1 or len(batches) <= 1:
        for b in batches:
            out.extend(_load_batch(b))
            if progress:
                progress(len(b))
        return out
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        for b, res in zip(batches, pool.map(_load_batch, batches), strict=True):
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
