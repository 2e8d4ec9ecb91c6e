"""Record a run into a Rerun ``.rrd`` file (schema: docs/recording-schema.md, as data in ``mrd.schema``).

Why it is built this way:

* Per-step ``rec.log`` costs 50-70 µs a call (Rerun 0.41 cookbook), and even ``send_columns`` spends most of
  its time converting Python values, one entity at a time (~0.5-2 ms per entity per call, measured). A
  20-robot run has ~150 entities. So steps are appended to plain Python lists by one channel per entity
  family (``recorders/channels.py``), and every ``flush_every`` steps (and at the end) the rows are turned
  into Arrow arrays with numpy and sent as a few record batches (``send_record_batch``), each holding many
  entities that share the same steps; Rerun splits them into one chunk per entity natively. The component
  names, types and Arrow datatypes are Rerun's own (``tests/test_recording.py`` checks them against what
  ``rr.Points2D`` & co. write), and what is written equals what a plain per-step ``rr.log`` writer writes
  (``tests/test_recorder_oracle.py``).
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
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

from mrd import __version__, schema, tempfiles
from mrd.errors import WriteError
from mrd.events import PATH_CAP, RunEnd, RunStart, StepRecord
from mrd.schema_types import Property
from mrd.settings import RecordingDetail

from .arrow_columns import Columns, ints, strs
from .blueprint import make_blueprint
from .blueprint_send import send_default_blueprint as _send_default_blueprint
from .channels import Channel, RunInfo
from .channels_events import Conflicts, Escapes, Log
from .channels_robot import FIELD_FLUSH_BYTES, Auvs, Beliefs, DStarKeys, Fields, Moves, Paths, Series
from .channels_world import Markers, Positions, Sensed
from .static_entities import log_static
from .style import heading_arrows

__all__ = ["DETAILS", "FIELD_CELL_LIMIT", "FIELD_FLUSH_BYTES", "RerunRecorder", "entity_names",
           "heading_arrows", "records_plans"]  # fmt: skip

DETAILS: tuple[str, ...] = schema.DETAILS


def records_plans(detail: str) -> bool:
    """Whether a recording at ``detail`` stores planned paths (``iter_run(plans=...)``)."""
    return detail in schema.PATH_ENTITY.levels


Detail = RecordingDetail
DEFAULT_PATH_CAP = PATH_CAP
"""Points kept per planned path: enough to see where a robot heads, bounded on 1000-cell paths."""
FLUSH_ROBOT_STEPS = 2**18
"""Rows buffered before they are sent, in robot-steps (steps x robots), unless ``flush_every`` says: a run
of up to this many (50 robots x 5,242 steps; ~300 bytes each at standard detail, ~80 MiB) is sent once, at
its end, as one chunk per entity, the fewest Rerun can hold (docs/decisions.md); a longer one in blocks of
this many, which bounds the memory."""
FIELD_CELL_LIMIT = 128 * 128
"""``full`` detail logs g/rhs tensors only for maps with at most this many cells (64 KiB per field)."""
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


def _property_value(p: Property, value: Any) -> Any:
    """A property's value as ``rr.AnyValues`` takes it, by the property's kind."""
    if p.kind == "int":
        return np.int64(value)
    if p.kind == "bool":
        return bool(value)
    if p.kind == "str[]":
        return strs(list(value))
    if p.kind == "bool[]":
        return pa.array(list(value), type=pa.bool_())
    if p.kind == "cells":
        return ints([v for c in value for v in c])
    return value


def property_values(when: str, run: RunStart | RunEnd, computed: dict[str, Any]) -> dict[str, Any]:
    """The properties written at ``when`` (``mrd.schema.PROPERTIES_TABLE``), in the table's order: a
    ``run`` property is the event's attribute of that name, a ``recorder`` one comes from ``computed``."""
    out = {}
    for p in schema.properties(when):
        value: Any = run
        if p.source == "run":
            for part in (p.attr or p.name).split("."):
                value = getattr(value, part)
        else:
            value = computed[p.name]
        out[p.name] = _property_value(p, value)
    return out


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


class RerunRecorder:
    """Writes one run to ``path`` (a ``.rrd`` file) at the given detail level.

    ``detail``: ``summary`` (map, positions, moves, properties), ``standard`` (everything in the schema but
    the g/rhs fields) or ``full`` (adds g/rhs tensors for maps of at most ``FIELD_CELL_LIMIT`` cells, when
    the planner captured them). ``path_cap`` bounds the points per planned path. Rows are sent every
    ``flush_every`` steps (default: ``FLUSH_ROBOT_STEPS`` robot-steps, so that most runs are sent once, at
    their end), which bounds memory on long runs.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        detail: Detail | str = "standard",
        path_cap: int = DEFAULT_PATH_CAP,
        flush_every: int | None = None,
        recording_id: str | None = None,
    ) -> None:
        if detail not in DETAILS:
            raise ValueError(f"detail must be one of {', '.join(DETAILS)}, not {detail!r}")
        if path_cap < 2:
            raise ValueError(f"path_cap must be at least 2, not {path_cap}")
        if flush_every is not None and flush_every < 1:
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
        names = entity_names(start.robot_ids)
        info = RunInfo.of(start, names, self.detail, self.path_cap)
        self._info = info
        self._order = list(range(info.n))
        self._last_step = -1
        self._pending = 0
        self._flush_rows = self.flush_every or max(1, FLUSH_ROBOT_STEPS // max(info.n, 1))
        self._channels = self._make_channels(info, start)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tempfiles.remove_stale(self.path.parent, self.path)  # left by a killed earlier recording of it
        rec = rr.RecordingStream(
            schema.APPLICATION_ID,
            recording_id=self.recording_id or default_recording_id(start.scenario, start.planner),
        )
        self._rec = rec
        rec.set_log_time_enabled(False)
        self._stream = rr.binary_stream(recording=rec)
        rec.send_recording_name(f"{start.scenario} · {start.planner} · seed {start.seed}")
        computed = {
            "mrd_version": __version__, "schema_version": schema.SCHEMA_VERSION, "width": info.width,
            "height": info.height, "robot_paths": names, "detail": self.detail, "path_cap": self.path_cap,
            "extra": json.dumps(dict(start.extra), sort_keys=True),
        }  # fmt: skip
        rec.send_property(schema.PROPERTY_GROUP, rr.AnyValues(**property_values("start", start, computed)))
        log_static(rec, info, start)

    def _make_channels(self, info: RunInfo, start: RunStart) -> list[Channel]:
        """The channels of the entities the detail level writes (``Entity.levels``), in sending order."""
        d = self.detail
        channels: list[Channel] = [Positions(info)]  # every detail; its viewer entities from standard on
        if d in schema.AUV_ENTITY.levels:
            channels += [Paths(info), Auvs(info)]
        channels.append(Moves(info))
        self._series = Series(info)
        if d in schema.EXPANSIONS_ENTITY.levels:
            channels.append(self._series)
        channels += [Conflicts(info), Escapes(info), Markers(info)]
        if d in schema.DSTAR_ENTITY.levels:
            channels += [DStarKeys(info), Beliefs(info), Sensed(info), Log(info, start)]
        self._fields: Fields | None = None
        if d in schema.G_ENTITY.levels and info.width * info.height <= FIELD_CELL_LIMIT:
            self._fields = Fields(info)
        return channels

    def step(self, record: StepRecord) -> None:
        if self._rec is None:
            raise RuntimeError("step() before begin()")
        t = record.step
        if t != self._last_step + 1:
            raise ValueError(f"steps must be consecutive from 0: got {t} after {self._last_step}")
        if [rs.robot for rs in record.robots] != self._order:
            record = replace(record, robots=tuple(sorted(record.robots, key=lambda r: r.robot)))
        if [rs.robot for rs in record.robots] != self._order:
            raise ValueError(f"step {t} must have one RobotStep per robot 0..{self._info.n - 1}")
        self._last_step = t
        for channel in self._channels:
            channel.add(t, record)
        if self._fields is not None:
            self._fields.add(t, record)
            if self._fields.full():
                self._send([self._fields])
        self._pending += 1
        if self._pending >= self._flush_rows:
            self._send(self._channels)
            self._pending = 0

    def end(self, end: RunEnd) -> None:
        rec, stream = self._rec, self._stream
        if rec is None or stream is None:
            raise RuntimeError("end() before begin()")
        if end.steps != self._last_step + 1:
            raise ValueError(f"RunEnd says {end.steps} steps, {self._last_step + 1} were recorded")
        for channel in self._channels:
            channel.end(end)
        self._send(self._channels)
        if self._fields is not None:
            self._send([self._fields])
        info = self._info
        # the layout is sent at the end, when the plots' y ranges are known (the file is written then)
        layout = "standard" if self.detail == "full" and self._fields is None else self.detail  # no fields
        _send_default_blueprint(rec, make_blueprint(info.width, info.height, layout, info.names,
                                                    self._series.tops))  # fmt: skip
        computed = {"no_path": [info.ids[i] for i in end.no_path]}
        rec.send_property(schema.PROPERTY_GROUP, rr.AnyValues(**property_values("end", end, computed)))
        _write_whole(self.path, self._close())
        self._done = True

    def abort(self) -> None:
        """Drop the run: nothing is written."""
        self._close()
        self._done = True

    def _send(self, channels: Sequence[Channel]) -> None:
        rec = self._rec
        if rec is None:
            raise RuntimeError("the recording is closed")
        # batches on the same steps go as one (one conversion in Rerun for many entities)
        merged: dict[bytes, Columns] = {}
        for channel in channels:
            for cols in channel.columns():
                key = cols.steps.tobytes()
                if key in merged:
                    merged[key].extend(cols)
                else:
                    merged[key] = cols
        for cols in merged.values():
            cols.send(rec)

    def _close(self) -> bytes:
        """End the stream and free it (streams leak unless cleaned up: tests/test_recording_memory.py); the
        encoded recording.

        ``disconnect`` flushes everything and ends the encoded stream with its footer; the bytes are
        read after it, so a recording is one whole RRD stream (two reads would give two streams)."""
        rec, stream, self._rec, self._stream = self._rec, self._stream, None, None
        if rec is None:
            return b""
        rec.disconnect()
        data = (stream.read(flush=False) if stream is not None else None) or b""
        del rec, stream
        # `rr.init` is documented to flush every recording and destruct the orphaned ones (``init_logging=
        # False``: no global recording is made): the public way to free this one now, not at exit
        rr.init(schema.APPLICATION_ID, init_logging=False)
        return data
