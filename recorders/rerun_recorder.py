"""Record a run into a Rerun ``.rrd`` file (schema: docs/recording-schema.md).

Why it is built this way:

* Per-step ``rec.log`` costs 50-70 µs a call (Rerun 0.41 cookbook), and even ``send_columns`` spends most of
  its time converting Python values, one entity at a time (~0.5-2 ms per entity per call, measured). A
  20-robot run has ~150 entities. So steps are appended to plain Python lists, and every ``flush_every``
  steps (and at the end) the rows are turned into Arrow arrays with numpy and sent as a few record batches
  (``send_record_batch``), each holding many entities that share the same steps; Rerun splits them into
  one chunk per entity natively. The component names, types and Arrow datatypes are Rerun's own
  (``tests/test_recording.py`` checks them against what ``rr.Points2D`` & co. write).
* An explicit ``RecordingStream`` (never the global one), closed and freed after each run: the footer is
  only written when the sink closes, and many streams in one process leak unless cleaned up.
* The file is written under a temporary name in the destination folder and renamed only when complete, so a
  file under the final name is always a finished recording.
"""

from __future__ import annotations

import json
import os
import re
import uuid
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import rerun as rr
import rerun_bindings

from mrd import __version__, schema, tempfiles
from mrd.errors import WriteError
from mrd.events import PATH_CAP, RobotStep, RunEnd, RunStart, StepRecord
from mrd.grid import Cell
from mrd.moves import DIRECTIONS
from mrd.palette import robot_rgb
from mrd.settings import RECORDING_DETAILS, RecordingDetail

from .arrow_columns import (
    ARROWS_CLASS_IDS,
    ARROWS_DRAW_ORDER,
    ARROWS_ORIGINS,
    ARROWS_SHOW_LABELS,
    ARROWS_VECTORS,
    BOXES_CENTERS,
    BOXES_COLORS,
    BOXES_HALF,
    BOXES_LABELS,
    BOXES_RADII,
    LOG_LEVEL,
    LOG_TEXT,
    POINTS_CLASS_IDS,
    POINTS_DRAW_ORDER,
    POINTS_LABELS,
    POINTS_POS,
    POINTS_RADII,
    POINTS_SHOW_LABELS,
    SCALARS,
    SERIES_COLORS,
    SERIES_NAMES,
    STRIP2,
    STRIPS,
    STRIPS_COLORS,
    TENSOR_DATA,
    Columns,
    Comp,
    cat_ints,
    centres,
    floats,
    ints,
    rgba,
    slices,
    strs,
    tensors,
    vec2,
)
from .blueprint import LEGEND_ROBOTS, make_blueprint

DETAILS = RECORDING_DETAILS


def records_plans(detail: str) -> bool:
    """Whether a recording at ``detail`` stores planned paths (``iter_run(plans=...)``)."""
    return detail != "summary"
Detail = RecordingDetail
DEFAULT_PATH_CAP = PATH_CAP
"""Points kept per planned path: enough to see where a robot heads, bounded on 1000-cell paths."""
FIELD_CELL_LIMIT = 128 * 128
"""``full`` detail logs g/rhs tensors only for maps with at most this many cells (64 KiB per field)."""
FIELD_FLUSH_BYTES = 32 * 2**20
"""g/rhs fields are sent whenever this much is buffered, which bounds the memory ``full`` detail takes."""
HEADING_LENGTH = 0.75
"""Length of a heading arrow in cells: it sticks out of the robot's disc (radius 0.35)."""


def heading_arrows(
    centres: npt.NDArray[np.float32], steps: npt.NDArray[np.float32], width: int, height: int
) -> npt.NDArray[np.float32]:
    """``HEADING_LENGTH`` x each unit step ``(dx, dy)`` from each cell centre, shortened where it would
    leave the map: a robot on an edge cell heading outward (typically at its goal, at the last step) gets
    an arrow that ends on the map's border."""
    room = np.full(len(centres), HEADING_LENGTH, dtype=np.float64)
    for axis, size in ((0, width), (1, height)):
        d, c = steps[:, axis].astype(np.float64), centres[:, axis].astype(np.float64)
        safe = np.where(d == 0, 1.0, d)
        limit = np.where(d > 0, (size - c) / safe, np.where(d < 0, c / -safe, np.inf))
        room = np.minimum(room, limit)
    return (steps * room[:, None]).astype(np.float32)


MAP_CLASSES: tuple[tuple[int, str, tuple[int, int, int]], ...] = (
    (0, "free", (235, 235, 235)),
    (1, "obstacle", (40, 40, 40)),
    (2, "hidden obstacle", (170, 150, 215)),
)
SENSED_COLOR = (0, 0, 0)
CONFLICT_COLOR = (230, 40, 40)
"""Outline of a robot that got AUVs this step (a conflict marker)."""
ESCAPE_COLOR = (250, 170, 0)
"""Outline of a robot that the escape layer moves this step."""
UNREACHED_COLOR = (120, 120, 130)
"""Outline, at the last step, of a robot that is not at its goal."""
TRAIL_STEPS = 6
"""Cells per trail: where a robot was over its last few steps (longer trails tangle at 50 robots)."""
LABEL_ROBOTS = 16
"""Robot labels are drawn on the map up to this many robots; beyond, they show on hover only (50 labels
on 2-pixel discs hide the map)."""
LEGEND_TEXT = """\
**Map**: light cells free, dark cells obstacles, lavender cells obstacles that are hidden until sensed;
black outlines are the cells sensed so far.

**Robots**: a disc in the robot's colour (R1 red, R2 green, R3 blue, R4 orange, then 60 more), its
heading arrow, its goal as a small dot, its planned path as a line.

**AUVs**: translucent squares in a robot's colour are cells blocked *for that robot* this step
(artificial untraversable vertices, docs/auv-templates.md).

**Trails and windows**: a darker line behind a robot is where it was over its last steps; a thin square
in its colour is its sensing window (up to 16 robots).

**Markers**: a red outline is a robot that got AUVs from a conflict this step (the label names the rule),
an amber one a robot that the escape layer moves; at the last step a grey one is a robot that did not reach
its goal, labelled with why it stood still.

Select a robot in the blueprint panel (`/robots/<id>`) to see its path, AUVs, moves and D* Lite keys.
"""
_UNSAFE = re.compile(r"[^A-Za-z0-9_-]")


def entity_names(robot_ids: Sequence[str]) -> list[str]:
    """The ``<id>`` path segment of each robot: unsafe characters -> ``_``, made unique with ``_<i>``."""
    names: list[str] = []
    for i, rid in enumerate(robot_ids):
        base = _UNSAFE.sub("_", rid) or f"robot{i}"
        name, k = base, i
        while name in names:  # "x?" and "x!" both give "x_"; a suffix may itself be taken
            name = f"{base}_{k}"
            k += 1
        names.append(name)
    return names


def default_recording_id(scenario: str, planner: str) -> str:
    slug = _UNSAFE.sub("-", scenario.replace("/", "-"))
    return f"{slug}-{planner}-{uuid.uuid4().hex[:12]}"


# ---------------------------------------------------------------------- buffers


@dataclass
class _RobotRows:
    """One robot's rows since the last flush."""

    mv_fx: list[int] = field(default_factory=list)
    mv_fy: list[int] = field(default_factory=list)
    mv_tx: list[int] = field(default_factory=list)
    mv_ty: list[int] = field(default_factory=list)
    mv_action: list[str] = field(default_factory=list)
    mv_reason: list[str] = field(default_factory=list)
    mv_heading: list[int] = field(default_factory=list)
    expansions: list[float] = field(default_factory=list)
    replan_us: list[float] = field(default_factory=list)
    auv_n: list[int] = field(default_factory=list)
    auv_x: list[int] = field(default_factory=list)
    auv_y: list[int] = field(default_factory=list)
    auv_template: list[str] = field(default_factory=list)
    auv_source: list[str] = field(default_factory=list)
    path_n: list[int] = field(default_factory=list)  # strips per row: 0 or 1
    path_len: list[int] = field(default_factory=list)
    path_pts: list[int] = field(default_factory=list)  # points per strip
    paths: list[Sequence[Cell]] = field(default_factory=list)  # the kept cells of each strip
    dstar_steps: list[int] = field(default_factory=list)
    dstar: list[tuple[float, float, float, float, float, float, float, int, int]] = field(
        default_factory=list
    )
    belief_steps: list[int] = field(default_factory=list)
    belief_n: list[int] = field(default_factory=list)
    belief_x: list[int] = field(default_factory=list)
    belief_y: list[int] = field(default_factory=list)

    def clear(self) -> None:
        for name in self.__dataclass_fields__:
            getattr(self, name).clear()


@dataclass
class _RunRows:
    """Rows of the whole run since the last flush."""

    steps: list[int] = field(default_factory=list)
    pos_x: list[int] = field(default_factory=list)  # N per step, priority order
    pos_y: list[int] = field(default_factory=list)
    heading: list[int] = field(default_factory=list)
    sensed_steps: list[int] = field(default_factory=list)
    sensed_n: list[int] = field(default_factory=list)
    sensed_x: list[int] = field(default_factory=list)
    sensed_y: list[int] = field(default_factory=list)
    conf_steps: list[int] = field(default_factory=list)
    conf_n: list[int] = field(default_factory=list)
    conf: list[tuple[str, str, str, str, str, int, int]] = field(default_factory=list)
    esc_steps: list[int] = field(default_factory=list)
    esc_n: list[int] = field(default_factory=list)
    esc: list[tuple[str, str, str, str, str, int, int, str]] = field(default_factory=list)
    log_steps: list[int] = field(default_factory=list)
    log_text: list[str] = field(default_factory=list)
    log_level: list[str] = field(default_factory=list)
    mark_steps: list[int] = field(default_factory=list)
    mark_n: list[int] = field(default_factory=list)
    mark_x: list[int] = field(default_factory=list)
    mark_y: list[int] = field(default_factory=list)
    mark_label: list[str] = field(default_factory=list)
    mark_rgba: list[int] = field(default_factory=list)

    def clear(self) -> None:
        for name in self.__dataclass_fields__:
            getattr(self, name).clear()


def _cell_boxes(
    cols: Columns, entity: str, xs: Sequence[int], ys: Sequence[int], half: float, per_row: Sequence[int]
) -> pa.Array:
    """Boxes of half-size ``half`` centred on cells (``per_row[k]`` of them at row ``k``); the offsets."""
    counts = cols.offsets(per_row)
    cols.add(entity, BOXES_CENTERS, vec2(centres(xs, ys)), counts)
    cols.add(entity, BOXES_HALF, vec2(np.full((len(xs), 2), half, dtype=np.float32)), counts)
    return counts


def _heading_after(rs: RobotStep) -> int:
    """The heading at the next step: the direction of this step's move, unchanged if it stayed."""
    d = (rs.next_position[0] - rs.position[0], rs.next_position[1] - rs.position[1])
    return DIRECTIONS.index(d) if d in DIRECTIONS else rs.heading


# ---------------------------------------------------------------------- the recorder


def _write_whole(path: Path, data: bytes) -> None:
    """The encoded recording to ``path``, whole or not at all (``WriteError`` naming why).

    The recording is encoded in memory (a ``BinaryStream``) and written here by Python: Rerun's own file
    sink writes in a thread that only logs a failed write, leaves a truncated file and, once that thread
    died, makes the next blocking flush hang forever (seen with a full disk and with a file-size limit).
    """
    if data[-12:-4] != schema.RRD_FOOTER_MAGIC:  # the manifest is the last thing encoded
        raise WriteError(f"{path.name}: Rerun returned an incomplete recording ({len(data)} bytes)")
    try:
        with tempfiles.atomic_file(path) as fh:
            fh.write(data)
    except OSError as exc:
        raise WriteError(f"the recording could not be written whole ({exc.strerror or exc})") from None


def _send_default_blueprint(rec: rr.RecordingStream, blueprint: rr.blueprint.Blueprint) -> None:
    """``rec.send_blueprint(blueprint, make_active=False, make_default=True)``, without its leak.

    In Rerun 0.41, and still in 0.47, every blueprint sent to a recording (``save(default_blueprint=)``,
    ``set_sinks``, ``send_blueprint``) is first logged into a throw-away blueprint ``RecordingStream`` with a
    memory sink (``rerun.blueprint.api.create_in_memory_blueprint``). That sink's storage holds a strong
    reference to its own stream, so the stream, its 2 batcher threads and its buffers are never freed, not
    even by ``flush_and_cleanup_orphaned_recordings``: 1.2-1.6 MiB per recording in a long-lived batch
    worker (measured on 0.41: 1,628 KiB/recording with the public call, 7 KiB with this; on 0.47: 1,240 KiB
    and 12 KiB; ``benchmarks/bench_memory.py``). The same steps
    are done here while keeping the stream, and its ``disconnect()`` swaps the memory sink out, which
    breaks the cycle; ``_close``'s cleanup then frees it. This needs four non-public names
    (``rerun_bindings.new_blueprint`` and ``send_blueprint``, ``RecordingStream._from_native``,
    ``Blueprint._log_to_stream``); without them (another SDK) the public call is used, and the leak test
    (tests/test_recording_memory.py) says whether that SDK still leaks. Revisit at each Rerun upgrade.
    """
    new_blueprint = getattr(rerun_bindings, "new_blueprint", None)
    send = getattr(rerun_bindings, "send_blueprint", None)
    if new_blueprint is None or send is None or not hasattr(blueprint, "_log_to_stream"):
        rec.send_blueprint(blueprint, make_active=False, make_default=True)
        return
    stream = rr.RecordingStream._from_native(
        new_blueprint(
            application_id=schema.APPLICATION_ID,
            make_default=False,
            make_thread_default=False,
            default_enabled=True,
        )
    )
    try:
        stream.set_time("blueprint", sequence=0)
        blueprint._log_to_stream(stream)
        storage = stream.memory_recording().storage
        send(storage, make_active=False, make_default=True, recording=rec.to_native())
    finally:
        stream.disconnect()


class RerunRecorder:
    """Writes one run to ``path`` (a ``.rrd`` file) at the given detail level.

    ``detail``: ``summary`` (map, positions, moves, properties), ``standard`` (everything in the schema but
    the g/rhs fields) or ``full`` (adds g/rhs tensors for maps of at most ``FIELD_CELL_LIMIT`` cells, when
    the planner captured them). ``path_cap`` bounds the points per planned path. Rows are sent every
    ``flush_every`` steps, which bounds memory on long runs.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        detail: Detail | str = "standard",
        path_cap: int = DEFAULT_PATH_CAP,
        flush_every: int = 1024,
        recording_id: str | None = None,
    ) -> None:
        if detail not in DETAILS:
            raise ValueError(f"detail must be one of {', '.join(DETAILS)}, not {detail!r}")
        if path_cap < 2:
            raise ValueError(f"path_cap must be at least 2, not {path_cap}")
        if flush_every < 1:
            raise ValueError(f"flush_every must be at least 1, not {flush_every}")
        self.path = Path(path)
        self.detail: str = detail
        self.path_cap = path_cap
        self.flush_every = flush_every
        self.recording_id = recording_id
        self._rec: rr.RecordingStream | None = None
        self._stream: rr.BinaryStream | None = None
        self._done = False

    # ------------------------------------------------------------------ protocol

    def begin(self, start: RunStart) -> None:
        if self._rec is not None or self._done:
            raise RuntimeError("a RerunRecorder records exactly one run")
        n = len(start.robot_ids)
        self._n = n
        self._ids = list(start.robot_ids)
        self._names = entity_names(self._ids)
        self._standard = self.detail != "summary"
        height, width = (int(v) for v in start.truth.shape)
        self._map_size = (width, height)
        self._fields = self.detail == "full" and width * height <= FIELD_CELL_LIMIT
        self._order = list(range(n))
        self._rgba = [rgba(robot_rgb(i)) for i in range(n)]
        self._auv_rgba = [rgba((*robot_rgb(i), 220)) for i in range(n)]
        self._sense_rgba = [rgba((*robot_rgb(i), 70)) for i in range(n)]
        self._trail_rgba = [rgba((*robot_rgb(i), 110)) for i in range(n)]
        self._last_step = -1
        self._last_headings: list[int] = [0] * n
        self._sensed: set[Cell] = set()
        self._stopped: set[int] = set()
        self._marked = False
        self._radius = int(start.sensing_radius)
        self._trail: list[deque[tuple[float, float]]] = [deque(maxlen=TRAIL_STEPS) for _ in range(n)]
        self._why_still = [""] * n
        """Per robot: why it did not move at its latest step without a move ("" once it moves again)."""
        self._run = _RunRows()
        self._robots = [_RobotRows() for _ in range(n)]
        self._field_rows: dict[tuple[int, str], tuple[list[int], list[npt.NDArray[np.float32]]]] = {}
        self._field_bytes = 0

        self.path.parent.mkdir(parents=True, exist_ok=True)
        tempfiles.remove_stale(self.path.parent, self.path)  # left by a killed earlier recording of it
        rec = rr.RecordingStream(
            schema.APPLICATION_ID,
            recording_id=self.recording_id or default_recording_id(start.scenario, start.planner),
        )
        self._rec = rec
        rec.set_log_time_enabled(False)
        self._stream = rr.binary_stream(recording=rec)
        # the layout is sent at the end, when the plots' y ranges are known (the file is written then)
        self._layout = "standard" if self.detail == "full" and not self._fields else self.detail  # no fields
        self._series_tops = {"expansions": 0.0, "replan_us": 0.0}
        rec.send_recording_name(f"{start.scenario} · {start.planner} · seed {start.seed}")
        rec.send_property(
            schema.PROPERTY_GROUP,
            rr.AnyValues(
                scenario=start.scenario,
                description=start.description,
                planner=start.planner,
                seed=np.int64(start.seed),
                cost=start.cost,
                corner_cutting=bool(start.corner_cutting),
                connectivity=np.int64(start.connectivity),
                sensing_radius=np.int64(start.sensing_radius),
                max_steps=np.int64(start.max_steps),
                mrd_version=__version__,
                schema_version=np.int64(schema.SCHEMA_VERSION),
                width=np.int64(width),
                height=np.int64(height),
                robot_ids=strs(self._ids),
                robot_paths=strs(self._names),
                starts=ints([v for c in start.starts for v in c]),
                goals=ints([v for c in start.goals for v in c]),
                detail=self.detail,
                path_cap=np.int64(self.path_cap),
                extra=json.dumps(dict(start.extra), sort_keys=True),
            ),
        )
        self._log_static(start)
        if self._standard:
            self._log(0, f"run start: {start.scenario}, {n} robots, planner {start.planner}", "INFO")

    def step(self, record: StepRecord) -> None:
        if self._rec is None:
            raise RuntimeError("step() before begin()")
        t = record.step
        if t != self._last_step + 1:
            raise ValueError(f"steps must be consecutive from 0: got {t} after {self._last_step}")
        robots = record.robots
        if [rs.robot for rs in robots] != self._order:
            robots = tuple(sorted(robots, key=lambda r: r.robot))
        if [rs.robot for rs in robots] != self._order:
            raise ValueError(f"step {t} must have one RobotStep per robot 0..{self._n - 1}")
        self._last_step = t
        run = self._run
        run.steps.append(t)
        standard = self._standard
        for rs in robots:
            (x, y), (nx, ny) = rs.position, rs.next_position
            run.pos_x.append(x)
            run.pos_y.append(y)
            run.heading.append(rs.heading)
            b = self._robots[rs.robot]
            b.mv_fx.append(x)
            b.mv_fy.append(y)
            b.mv_tx.append(nx)
            b.mv_ty.append(ny)
            b.mv_action.append(rs.action)
            b.mv_reason.append(rs.wait_reason)
            if rs.action == "move":
                self._why_still[rs.robot] = ""
            elif rs.action in ("wait", "stopped"):
                self._why_still[rs.robot] = rs.wait_reason or rs.action
            b.mv_heading.append(rs.heading)
            if standard:
                self._buffer_standard(t, rs, b)
        self._last_headings = [_heading_after(rs) for rs in robots]
        if standard:
            self._buffer_events(t, record)
            self._buffer_markers(t, record)
        if record.conflicts:
            self._buffer_conflicts(t, record)
        if record.escapes:
            self._buffer_escapes(t, record)
        if self._fields:
            self._buffer_fields(t, record)
        if len(run.steps) >= self.flush_every:
            self._flush()

    def end(self, end: RunEnd) -> None:
        rec, stream = self._rec, self._stream
        if rec is None or stream is None:
            raise RuntimeError("end() before begin()")
        if end.steps != self._last_step + 1:
            raise ValueError(f"RunEnd says {end.steps} steps, {self._last_step + 1} were recorded")
        if self._standard:
            self._log(end.steps, f"run end: {end.status} after {end.steps} steps, "
                      f"{sum(end.reached)}/{self._n} robots at their goals", "INFO")  # fmt: skip
        self._mark_unreached(end)
        self._flush(final=(end.steps, list(end.final_positions)))
        self._flush_fields()
        width, height = self._map_size
        layout = make_blueprint(width, height, self._layout, self._names, self._series_tops)
        _send_default_blueprint(rec, layout)
        rec.send_property(
            schema.PROPERTY_GROUP,
            rr.AnyValues(
                status=end.status,
                steps=np.int64(end.steps),
                reached=pa.array(list(end.reached), type=pa.bool_()),
                final_positions=ints([v for c in end.final_positions for v in c]),
                no_path=strs([self._ids[i] for i in end.no_path]),
            ),
        )
        _write_whole(self.path, self._close())
        self._done = True

    def abort(self) -> None:
        """Drop the run: nothing is written."""
        self._close()
        self._done = True

    # ------------------------------------------------------------------ static data

    def _log_static(self, start: RunStart) -> None:
        rec = self._rec
        assert rec is not None
        n = self._n
        robot_classes = rr.AnnotationContext(
            [rr.AnnotationInfo(id=i, label=self._ids[i], color=robot_rgb(i)) for i in range(n)]
        )
        rec.log(schema.WORLD, robot_classes, static=True)
        rec.log(
            schema.MAP,
            rr.AnnotationContext(
                [rr.AnnotationInfo(id=c, label=lab, color=rgb) for c, lab, rgb in MAP_CLASSES]
            ),
            static=True,
        )
        rec.log(
            schema.MAP,
            rr.SegmentationImage(np.ascontiguousarray(start.truth, dtype=np.uint8), draw_order=-10.0),
            static=True,
        )
        class_ids = np.arange(n, dtype=np.uint16)
        rec.log(
            schema.GOALS,
            rr.Points2D(
                centres([g[0] for g in start.goals], [g[1] for g in start.goals]),
                class_ids=class_ids,
                radii=0.15,
                show_labels=False,
                draw_order=20.0,
            ),
            static=True,
        )
        rec.log(schema.LEGEND, rr.TextDocument(LEGEND_TEXT, media_type="text/markdown"), static=True)
        rec.log(
            schema.MARKERS,
            # labelled on the map only for a few robots: at 50 the labels cover the robots (hover shows them);
            # the final step's "not at its goal" markers are labelled always
            rr.Boxes2D.from_fields(radii=0.08, show_labels=n <= LABEL_ROBOTS, draw_order=35.0),
            static=True,
        )
        show = n <= LABEL_ROBOTS
        if show:  # the ids in white (a disc's own label takes the disc's colour: unreadable on dark ones)
            rec.log(
                schema.LABELS,
                rr.Points2D.from_fields(
                    labels=self._ids, colors=[255, 255, 255], radii=0.0, show_labels=True, draw_order=40.0
                ),
                static=True,
            )
        if not self._standard:
            # summary detail (batches): the positions batch is drawn as is, no per-robot copies (they
            # double the file); the layout shows /positions
            rec.log(schema.POSITIONS, robot_classes, static=True)
            rec.log(
                schema.POSITIONS,
                rr.Points2D.from_fields(
                    class_ids=class_ids, labels=self._ids, radii=0.35, draw_order=30.0, show_labels=False
                ),
                static=True,
            )
            return
        # one entity per robot (schema 2): its disc and heading arrow, so a robot can be selected
        static = Columns(None)
        for i, name in enumerate(self._names):
            disc = schema.robot_disc(name)
            static.add(disc, POINTS_CLASS_IDS, pa.array([i], pa.uint16()))
            static.add(disc, POINTS_LABELS, strs([self._ids[i]]))
            static.add(disc, POINTS_RADII, pa.array([0.35], pa.float32()))
            static.add(disc, POINTS_DRAW_ORDER, pa.array([30.0], pa.float32()))
            static.add(disc, POINTS_SHOW_LABELS, pa.array([False], pa.bool_()))  # hover shows it
            static.add(disc, ARROWS_CLASS_IDS, pa.array([i], pa.uint16()))
            static.add(disc, ARROWS_DRAW_ORDER, pa.array([31.0], pa.float32()))
            static.add(disc, ARROWS_SHOW_LABELS, pa.array([False], pa.bool_()))
            if n <= LEGEND_ROBOTS:
                # the plots' line colour and legend name, once (per row, the legend showed neither); a
                # static row is a chunk of its own (~1.7 KB in the file), so only where legends are shown
                for metric in ("expansions", "replan_us"):
                    series = schema.metric_entity(name, metric)
                    static.add(series, SERIES_COLORS, pa.array([self._rgba[i]], pa.uint32()))
                    static.add(series, SERIES_NAMES, strs([self._ids[i]]))
        static.send(rec)

    # ------------------------------------------------------------------ buffering

    def _buffer_standard(self, t: int, rs: RobotStep, b: _RobotRows) -> None:
        ids = self._ids
        b.auv_n.append(len(rs.auvs))
        for a in rs.auvs:
            b.auv_x.append(a.cell[0])
            b.auv_y.append(a.cell[1])
            b.auv_template.append(a.template)
            b.auv_source.append(ids[a.source])
        path = rs.planned_path
        b.path_len.append(len(path))
        if path:
            kept = path[: self.path_cap]
            b.path_n.append(1)
            b.path_pts.append(len(kept))
            b.paths.append(kept)
        else:
            b.path_n.append(0)
        keys = rs.keys
        if keys is not None:
            b.dstar_steps.append(t)
            b.dstar.append(
                (keys.km, keys.start_key[0], keys.start_key[1], keys.top_key[0], keys.top_key[1],
                 keys.g_start, keys.rhs_start, keys.queue_size, keys.expansions)
            )  # fmt: skip
            b.expansions.append(float(keys.expansions))
        else:
            b.expansions.append(0.0)
        b.replan_us.append(float(rs.replan_us))
        if t >= 1:  # the plots' y axes: per-step replans, not the initial plan of step 0
            tops = self._series_tops
            tops["expansions"] = max(tops["expansions"], b.expansions[-1])
            tops["replan_us"] = max(tops["replan_us"], b.replan_us[-1])
        if rs.discovered:
            b.belief_steps.append(t)
            b.belief_n.append(len(rs.discovered))
            for c in rs.discovered:
                b.belief_x.append(c[0])
                b.belief_y.append(c[1])

    def _buffer_events(self, t: int, record: StepRecord) -> None:
        run, ids = self._run, self._ids
        grew = False
        for rs in record.robots:
            for c in rs.discovered:
                if c not in self._sensed:
                    self._sensed.add(c)
                    grew = True
            if rs.action == "stopped" and rs.robot not in self._stopped:
                self._stopped.add(rs.robot)
                self._log(t, f"step {t}: {ids[rs.robot]} stopped: no path", "WARN")
        if grew:
            known = sorted(self._sensed, key=lambda cell: (cell[1], cell[0]))
            run.sensed_steps.append(t)
            run.sensed_n.append(len(known))
            run.sensed_x.extend(cell[0] for cell in known)
            run.sensed_y.extend(cell[1] for cell in known)

    def _mark_unreached(self, end: RunEnd) -> None:
        """At step T, at every detail level: a grey outline on each robot not at its goal, labelled with
        why it stood still last (a failed run should not show robots sitting there with nothing said).
        The row also clears the markers of step T-1."""
        run, ids = self._run, self._ids
        left = [i for i, ok in enumerate(end.reached) if not ok]
        if not left and not self._marked:
            return
        run.mark_steps.append(end.steps)
        run.mark_n.append(len(left))
        for i in left:
            x, y = end.final_positions[i]
            why = self._why_still[i]
            run.mark_x.append(x)
            run.mark_y.append(y)
            run.mark_label.append(f"{ids[i]} not at its goal" + (f" ({why})" if why else ""))
            run.mark_rgba.append(rgba(UNREACHED_COLOR))
        self._marked = False

    def _buffer_markers(self, t: int, record: StepRecord) -> None:
        """Outlines on the map: robots that got AUVs from a conflict (red) or that the escape layer moves
        (amber) this step. A step without any after one with some gets an empty row, which clears them."""
        run, ids, pos = self._run, self._ids, [rs.position for rs in record.robots]
        marks: dict[int, tuple[str, int]] = {}
        for ev in record.escapes:
            if ev.action in ("start", "replan", "guard"):
                for r in ev.group:
                    marks[r] = (f"escape ({ev.action})", rgba(ESCAPE_COLOR))
        for c in record.conflicts:
            text = f"{c.kind}: {ids[c.higher]} > {ids[c.lower]}"
            old = marks.get(c.target)
            marks[c.target] = (f"{old[0]}; {text}" if old else text, rgba(CONFLICT_COLOR))
        if not marks and not self._marked:
            return
        run.mark_steps.append(t)
        run.mark_n.append(len(marks))
        for r, (label, color) in sorted(marks.items()):
            run.mark_x.append(pos[r][0])
            run.mark_y.append(pos[r][1])
            run.mark_label.append(label)
            run.mark_rgba.append(color)
        self._marked = bool(marks)

    def _buffer_conflicts(self, t: int, record: StepRecord) -> None:
        """Conflict events are kept at every detail level (they are small, and half of what analysis
        reports); their log lines only from standard on."""
        run, ids = self._run, self._ids
        run.conf_steps.append(t)
        run.conf_n.append(len(record.conflicts))
        for ev in record.conflicts:
            hi, lo, tg = ids[ev.higher], ids[ev.lower], ids[ev.target]
            run.conf.append((ev.kind, hi, lo, tg, ev.template, len(ev.cells), ev.new_cells))
            if self._standard:
                n = len(ev.cells)
                text = f"step {t}: {ev.kind} {hi} > {lo}: {ev.template} for {tg}, {n} cell{'s' * (n != 1)}"
                if ev.new_cells != n:
                    text += f" ({ev.new_cells} new)"
                self._log(t, text, "WARN")

    def _buffer_escapes(self, t: int, record: StepRecord) -> None:
        """Escape events are kept at every detail level: they are few and say why robots moved."""
        run, ids = self._run, self._ids
        run.esc_steps.append(t)
        run.esc_n.append(len(record.escapes))
        for ev in record.escapes:
            trigger = ids[ev.trigger] if ev.trigger >= 0 else ""
            waits = ">".join(ids[i] for i in ev.chain)
            group = ",".join(ids[i] for i in ev.group)
            run.esc.append(
                (ev.action, trigger, ev.cause, waits, group, ev.plan_steps, ev.lower_bound, ev.method)
            )
            if self._standard:
                what = f"escape {ev.action}" + (f" ({trigger})" if trigger else "") + f": {ev.cause}"
                if waits:
                    what += f" [{waits}]"
                if ev.action in ("start", "replan"):
                    what += f"; {len(ev.group)} robots follow a joint plan of {ev.plan_steps} steps"
                    what += f" ({ev.method}, at least {ev.lower_bound})"
                self._log(t, f"step {t}: {what}", "WARN" if ev.action in ("failed", "guard") else "INFO")

    def _log(self, t: int, text: str, level: str) -> None:
        run = self._run
        run.log_steps.append(t)
        run.log_text.append(text)
        run.log_level.append(level)

    def _buffer_fields(self, t: int, record: StepRecord) -> None:
        """g/rhs fields are big: kept as float32 (inf -> NaN) and sent once ``FIELD_FLUSH_BYTES`` pile up."""
        for rs in record.robots:
            for label, arr in (("g", rs.g_field), ("rhs", rs.rhs_field)):
                if arr is None:
                    continue
                data = np.asarray(arr, dtype=np.float32)
                data = np.where(np.isfinite(data), data, np.float32(np.nan))
                steps, values = self._field_rows.setdefault((rs.robot, label), ([], []))
                steps.append(t)
                values.append(data)
                self._field_bytes += data.nbytes
        if self._field_bytes >= FIELD_FLUSH_BYTES:
            self._flush_fields()

    def _flush_fields(self) -> None:
        rec = self._rec
        assert rec is not None
        for (i, label), (steps, values) in self._field_rows.items():
            if steps:
                cols = Columns(steps)
                cols.add(schema.robot_entity(self._names[i], label), TENSOR_DATA, tensors(values, ("y", "x")))
                cols.send(rec)
        self._field_rows.clear()
        self._field_bytes = 0

    # ------------------------------------------------------------------ sending

    def _flush(self, final: tuple[int, list[Cell]] | None = None) -> None:
        """Send the buffered rows; ``final`` = (T, p_T) adds the last positions and clears paths and AUVs."""
        rec = self._rec
        assert rec is not None
        run, n, standard = self._run, self._n, self._standard
        move_steps = list(run.steps)
        pos_steps = list(move_steps)
        pos_x, pos_y, heading = run.pos_x, run.pos_y, run.heading
        if final is not None:
            pos_steps.append(final[0])
            pos_x.extend(c[0] for c in final[1])
            pos_y.extend(c[1] for c in final[1])
            heading.extend(self._last_headings)

        # steps 0..T (with the final step): positions, headings, paths and AUVs
        at_pos = Columns(pos_steps)
        per_row = at_pos.offsets([n] * len(pos_steps))
        xy = centres(pos_x, pos_y)
        at_pos.add(schema.POSITIONS, POINTS_POS, vec2(xy), per_row)
        if n <= LABEL_ROBOTS:
            at_pos.add(schema.LABELS, POINTS_POS, vec2(xy), per_row)
        # per robot (what the viewer draws): its own arrays, not slices of one (Rerun reads a plain column
        # that is a slice with an offset wrongly: nothing was drawn)
        if standard:
            rows = len(pos_steps)
            robot_xy = xy.reshape(rows, n, 2)
            vectors = np.asarray(DIRECTIONS, dtype=np.float32)[np.asarray(heading, dtype=np.int64) % 8]
            arrows = heading_arrows(xy, vectors, *self._map_size).reshape(rows, n, 2)
            for i, name in enumerate(self._names):
                disc = schema.robot_disc(name)
                own = vec2(robot_xy[:, i])
                at_pos.add(disc, POINTS_POS, own)
                at_pos.add(disc, ARROWS_ORIGINS, own)
                at_pos.add(disc, ARROWS_VECTORS, vec2(arrows[:, i]))
            if n <= LABEL_ROBOTS:  # sensing windows: a square per robot (at 50 robots they cover the map)
                half = np.full((len(xy), 2), self._radius + 0.5, dtype=np.float32)
                sense_rgba = pa.array(np.tile(np.asarray(self._sense_rgba, np.uint32), rows))
                at_pos.add(schema.SENSING, BOXES_CENTERS, vec2(xy), per_row)
                at_pos.add(schema.SENSING, BOXES_HALF, vec2(half), per_row)
                at_pos.add(schema.SENSING, BOXES_COLORS, sense_rgba, per_row)
            # trails: each robot's last TRAIL_STEPS cells (the history carries over flushes)
            pts: list[tuple[float, float]] = []
            sizes: list[int] = []
            for t in range(rows):
                for i in range(n):
                    trail = self._trail[i]
                    trail.append((float(robot_xy[t, i, 0]), float(robot_xy[t, i, 1])))
                    pts.extend(trail)
                    sizes.append(len(trail))
            offsets = np.zeros(len(sizes) + 1, dtype=np.int32)
            np.cumsum(np.asarray(sizes, dtype=np.int32), out=offsets[1:])
            strips = pa.ListArray.from_arrays(
                pa.array(offsets, type=pa.int32()), vec2(np.asarray(pts, dtype=np.float32)), type=STRIP2
            )
            at_pos.add(schema.TRAILS, STRIPS, strips, per_row)
            at_pos.add(schema.TRAILS, STRIPS_COLORS,
                       pa.array(np.tile(np.asarray(self._trail_rgba, np.uint32), rows)), per_row)  # fmt: skip
        robots = self._robots
        if standard:
            extra = [0] if final is not None else []  # the empty row at step T
            # one Arrow array per field for all robots, cut into zero-copy slices: ~10x fewer conversions
            n_auv = [len(b.auv_x) for b in robots]
            auv_x, auv_y = cat_ints([b.auv_x for b in robots]), cat_ints([b.auv_y for b in robots])
            k = len(auv_x)
            auv_xy = slices(vec2(centres(auv_x, auv_y)), n_auv)
            auv_half = slices(vec2(np.full((k, 2), 0.5, dtype=np.float32)), n_auv)
            auv_rgba = slices(pa.array(np.repeat(np.asarray(self._auv_rgba, np.uint32), n_auv)), n_auv)
            auv_xi, auv_yi = slices(pa.array(auv_x), n_auv), slices(pa.array(auv_y), n_auv)
            auv_tpl = slices(strs(list(chain.from_iterable(b.auv_template for b in robots))), n_auv)
            auv_src = slices(strs(list(chain.from_iterable(b.auv_source for b in robots))), n_auv)
            n_pts = [sum(b.path_pts) for b in robots]
            n_strips = [len(b.path_pts) for b in robots]
            # cells -> flat x0, y0, x1, y1, ... in C (a per-cell Python loop costs more than planning)
            cells = chain.from_iterable(chain.from_iterable(chain.from_iterable(b.paths for b in robots)))
            flat = np.fromiter(cells, np.float32, 2 * sum(n_pts)).reshape(-1, 2) + np.float32(0.5)
            points = slices(vec2(flat), n_pts)
            strip_rgba = slices(pa.array(np.repeat(np.asarray(self._rgba, np.uint32), n_strips)), n_strips)
            for i, (name, b) in enumerate(zip(self._names, robots, strict=True)):
                auv = schema.robot_entity(name, "auv")
                counts = at_pos.offsets(b.auv_n + extra)
                at_pos.add(auv, BOXES_CENTERS, auv_xy[i], counts)
                at_pos.add(auv, BOXES_HALF, auv_half[i], counts)
                at_pos.add(auv, BOXES_COLORS, auv_rgba[i], counts)
                at_pos.add(auv, Comp("x"), auv_xi[i], counts)
                at_pos.add(auv, Comp("y"), auv_yi[i], counts)
                at_pos.add(auv, Comp("template"), auv_tpl[i], counts)
                at_pos.add(auv, Comp("source"), auv_src[i], counts)
                offsets = np.zeros(len(b.path_pts) + 1, dtype=np.int32)
                np.cumsum(np.asarray(b.path_pts, dtype=np.int32), out=offsets[1:])
                strips = pa.ListArray.from_arrays(pa.array(offsets, type=pa.int32()), points[i], type=STRIP2)
                path = schema.robot_entity(name, "path")
                per_strip = at_pos.offsets(b.path_n + extra)
                at_pos.add(path, STRIPS, strips, per_strip)
                at_pos.add(path, STRIPS_COLORS, strip_rgba[i], per_strip)
                at_pos.add(path, Comp("length"), ints(b.path_len + extra))
        at_pos.send(rec)

        # steps 0..T-1: moves and metrics
        m = len(move_steps)
        if m:
            at_move = Columns(move_steps)
            every = [m] * n

            def per_robot(values: list[list[int]] | list[list[float]], dtype: type) -> list[pa.Array]:
                return slices(pa.array(np.fromiter(chain.from_iterable(values), dtype, n * m)), every)

            fx, fy = (
                per_robot([b.mv_fx for b in robots], np.int64),
                per_robot([b.mv_fy for b in robots], np.int64),
            )
            tx, ty = (
                per_robot([b.mv_tx for b in robots], np.int64),
                per_robot([b.mv_ty for b in robots], np.int64),
            )
            head = per_robot([b.mv_heading for b in robots], np.int64)
            action = slices(strs(list(chain.from_iterable(b.mv_action for b in robots))), every)
            reason = slices(strs(list(chain.from_iterable(b.mv_reason for b in robots))), every)
            for i, name in enumerate(self._names):
                mv = schema.robot_entity(name, "move")
                at_move.add(mv, Comp("from_x"), fx[i])
                at_move.add(mv, Comp("from_y"), fy[i])
                at_move.add(mv, Comp("to_x"), tx[i])
                at_move.add(mv, Comp("to_y"), ty[i])
                at_move.add(mv, Comp("action"), action[i])
                at_move.add(mv, Comp("wait_reason"), reason[i])
                at_move.add(mv, Comp("heading"), head[i])
            if standard:
                expansions = per_robot([b.expansions for b in robots], np.float64)
                replan = per_robot([b.replan_us for b in robots], np.float64)
                per_row_colors = n > LEGEND_ROBOTS  # else static (above)
                if per_row_colors:
                    colors = slices(pa.array(np.repeat(np.asarray(self._rgba, np.uint32), m)), every)
                for i, name in enumerate(self._names):
                    for metric, values in (("expansions", expansions[i]), ("replan_us", replan[i])):
                        at_move.add(schema.metric_entity(name, metric), SCALARS, values)
                        if per_row_colors:
                            at_move.add(schema.metric_entity(name, metric), SERIES_COLORS, colors[i])
            at_move.send(rec)

        if run.conf_steps:
            cols = Columns(run.conf_steps)
            counts = cols.offsets(run.conf_n)
            kind, higher, lower, target, template, n_cells, new_cells = zip(*run.conf, strict=True)
            conflicts = schema.CONFLICTS
            for key, vals in (("type", kind), ("higher", higher), ("lower", lower), ("target", target),
                              ("template", template)):  # fmt: skip
                cols.add(conflicts, Comp(key), strs(vals), counts)
            cols.add(conflicts, Comp("n_cells"), ints(n_cells), counts)
            cols.add(conflicts, Comp("new_cells"), ints(new_cells), counts)
            cols.send(rec)
        if run.esc_steps:
            cols = Columns(run.esc_steps)
            counts = cols.offsets(run.esc_n)
            e_action, e_trigger, e_cause, e_waits, e_group, e_plan, e_bound, e_method = zip(
                *run.esc, strict=True
            )
            for key, vals in (("action", e_action), ("trigger", e_trigger), ("cause", e_cause),
                              ("chain", e_waits), ("group", e_group), ("method", e_method)):  # fmt: skip
                cols.add(schema.ESCAPES, Comp(key), strs(vals), counts)
            cols.add(schema.ESCAPES, Comp("plan_steps"), ints(e_plan), counts)
            cols.add(schema.ESCAPES, Comp("lower_bound"), ints(e_bound), counts)
            cols.send(rec)
        if run.mark_steps:  # every detail level (standard adds conflict/escape markers)
            cols = Columns(run.mark_steps)
            counts = _cell_boxes(cols, schema.MARKERS, run.mark_x, run.mark_y, 0.5, run.mark_n)
            cols.add(schema.MARKERS, BOXES_COLORS, pa.array(run.mark_rgba, pa.uint32()), counts)
            cols.add(schema.MARKERS, BOXES_LABELS, strs(run.mark_label), counts)
            cols.send(rec)
        if standard:
            self._flush_sparse(rec)
        run.clear()
        for b in self._robots:
            b.clear()

    def _flush_sparse(self, rec: rr.RecordingStream) -> None:
        """Entities with rows only at some steps: one batch each (a shared batch would need null rows)."""
        run = self._run
        for name, b in zip(self._names, self._robots, strict=True):
            if b.dstar_steps:
                cols = Columns(b.dstar_steps)
                dstar = schema.robot_entity(name, "dstar")
                values = list(zip(*b.dstar, strict=True))
                for k, key in enumerate(("km", "k1", "k2", "top_k1", "top_k2", "g", "rhs")):
                    cols.add(dstar, Comp(key), floats(values[k]))
                cols.add(dstar, Comp("queue_size"), ints(values[7]))
                cols.add(dstar, Comp("expansions"), ints(values[8]))
                cols.send(rec)
            if b.belief_steps:
                cols = Columns(b.belief_steps)
                belief = schema.robot_entity(name, "belief")
                counts = cols.offsets(b.belief_n)
                cols.add(belief, POINTS_POS, vec2(centres(b.belief_x, b.belief_y)), counts)
                cols.add(belief, Comp("x"), ints(b.belief_x), counts)
                cols.add(belief, Comp("y"), ints(b.belief_y), counts)
                cols.send(rec)
        if run.sensed_steps:
            cols = Columns(run.sensed_steps)
            k = len(run.sensed_x)
            counts = _cell_boxes(cols, schema.SENSED, run.sensed_x, run.sensed_y, 0.4, run.sensed_n)
            cols.add(schema.SENSED, BOXES_RADII, pa.array(np.full(k, 0.06, dtype=np.float32)), counts)
            cols.add(schema.SENSED, BOXES_COLORS, pa.array([rgba(SENSED_COLOR)] * k, pa.uint32()), counts)
            cols.send(rec)
        if run.log_steps:
            cols = Columns(run.log_steps)
            cols.add(schema.LOG, LOG_TEXT, strs(run.log_text))
            cols.add(schema.LOG, LOG_LEVEL, strs(run.log_level))
            cols.send(rec)

    def _close(self) -> bytes:
        """End the stream and free it (streams leak unless cleaned up); the encoded recording.

        ``disconnect`` flushes everything and ends the encoded stream with its footer; the bytes are
        read after it, so a recording is one whole RRD stream (two reads would give two streams)."""
        rec, stream, self._rec, self._stream = self._rec, self._stream, None, None
        if rec is None:
            return b""
        rec.disconnect()
        data = (stream.read(flush=False) if stream is not None else None) or b""
        del rec, stream
        rerun_bindings.flush_and_cleanup_orphaned_recordings()
        return data
