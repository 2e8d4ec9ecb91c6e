"""The reference recorder of tests/test_recorder_oracle.py: a plain per-step ``rr.log`` writer of what
analysis reads, the obvious way (Rerun's archetypes and ``AnyValues``, one call per entity and step, names
written out from docs/recording-schema.md), independent of ``mrd.recorders`` and of ``mrd.schema``'s table.
Slow (it is what the fast recorder avoids) but plainly right: the fast recorder must read back the same."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import rerun as rr
import rerun_bindings

from mrd import __version__
from mrd.events import RobotStep, RunEnd, RunStart, StepRecord


def _names(ids: tuple[str, ...]) -> list[str]:
    names: list[str] = []
    for i, rid in enumerate(ids):
        base = re.sub(r"[^A-Za-z0-9_-]", "_", rid) or f"robot{i}"
        name, k = base, i
        while name in names:
            name, k = f"{base}_{k}", k + 1
        names.append(name)
    return names


def _centres(cells: list[tuple[int, int]]) -> np.ndarray:
    return np.asarray(cells, dtype=np.float32).reshape(-1, 2) + np.float32(0.5)


class LogRecorder:
    """``begin``/``step``/``end`` like ``RerunRecorder``; ``detail`` says which entities are written."""

    def __init__(self, path: Path, detail: str) -> None:
        self.path, self.detail = path, detail

    def begin(self, start: RunStart) -> None:
        self.start = start
        self.ids, self.names = list(start.robot_ids), _names(start.robot_ids)
        self.rec = rr.RecordingStream("mrd", recording_id="oracle")
        self.rec.set_log_time_enabled(False)
        self.stream = rr.binary_stream(recording=self.rec)
        height, width = start.truth.shape
        self.rec.send_property("mrd", rr.AnyValues(
            scenario=start.scenario, description=start.description, planner=start.planner,
            seed=np.int64(start.seed), cost=start.cost, corner_cutting=bool(start.corner_cutting),
            connectivity=np.int64(start.connectivity), sensing_radius=np.int64(start.sensing_radius),
            max_steps=np.int64(start.max_steps), mrd_version=__version__, schema_version=np.int64(3),
            width=np.int64(width), height=np.int64(height), robot_ids=self.ids, robot_paths=self.names,
            starts=[v for c in start.starts for v in c], goals=[v for c in start.goals for v in c],
            detail=self.detail, path_cap=np.int64(64), extra=json.dumps(dict(start.extra), sort_keys=True),
        ))  # fmt: skip
        self.rec.log("/world/map", rr.SegmentationImage(start.truth.astype(np.uint8)), static=True)
        self.sensed: set[tuple[int, int]] = set()
        self.width, self.height = int(width), int(height)
        self.escaping: set[int] = set()
        self.escape_marked = self.marked = False
        self.fill = np.zeros((height, width), np.uint8)  # the AUV fill image in force (none before a row)
        if self.detail != "summary":
            fmt = rr.components.ImageFormat(width=int(width), height=int(height), channel_datatype="U8")
            self.rec.log("/world/auv_fill", rr.SegmentationImage.from_fields(format=fmt), static=True)
        self.why_still = [""] * len(self.ids)

    def step(self, record: StepRecord) -> None:
        rec, ids, t = self.rec, self.ids, record.step
        rec.set_time("step", sequence=t)
        robots = sorted(record.robots, key=lambda r: r.robot)
        rec.log("/positions", rr.Points2D(_centres([rs.position for rs in robots])))
        for rs in robots:
            name = self.names[rs.robot]
            rec.log(f"/robots/{name}/move", rr.AnyValues(
                from_x=np.int64(rs.position[0]), from_y=np.int64(rs.position[1]),
                to_x=np.int64(rs.next_position[0]), to_y=np.int64(rs.next_position[1]), action=rs.action,
            ))  # fmt: skip
            if self.detail == "summary":
                continue
            k = rs.keys
            rec.log(f"/metrics/{name}/expansions", rr.Scalars(float(k.expansions) if k else 0.0))
            rec.log(f"/metrics/{name}/replan_us", rr.Scalars(float(rs.replan_us)))
            if k is not None:
                rec.log(f"/robots/{name}/dstar", rr.AnyValues(
                    km=float(k.km), k1=float(k.start_key[0]), k2=float(k.start_key[1]),
                    top_k1=float(k.top_key[0]), top_k2=float(k.top_key[1]), g=float(k.g_start),
                    rhs=float(k.rhs_start), queue_size=np.int64(k.queue_size),
                    expansions=np.int64(k.expansions),
                ))  # fmt: skip
        if record.conflicts:
            cs = record.conflicts
            rec.log("/events/conflicts", rr.AnyValues(
                type=[c.kind for c in cs], higher=[ids[c.higher] for c in cs],
                lower=[ids[c.lower] for c in cs],
                target=[ids[c.target] for c in cs], template=[c.template for c in cs],
                n_cells=np.asarray([len(c.cells) for c in cs], np.int64),
                new_cells=np.asarray([c.new_cells for c in cs], np.int64),
            ))  # fmt: skip
        if record.escapes:
            es = record.escapes
            rec.log("/events/escapes", rr.AnyValues(
                action=[e.action for e in es],
                trigger=[ids[e.trigger] if e.trigger >= 0 else "" for e in es],
                cause=[e.cause for e in es], chain=[">".join(ids[i] for i in e.chain) for e in es],
                group=[",".join(ids[i] for i in e.group) for e in es], method=[e.method for e in es],
                plan_steps=np.asarray([e.plan_steps for e in es], np.int64),
                lower_bound=np.asarray([e.lower_bound for e in es], np.int64),
            ))  # fmt: skip
        if self.detail != "summary":
            self._viewer_rows(record, robots)
        for rs in robots:
            if rs.action == "move":
                self.why_still[rs.robot] = ""
            elif rs.action in ("wait", "stopped"):
                self.why_still[rs.robot] = rs.wait_reason or rs.action
        new = {c for rs in robots for c in rs.discovered} - self.sensed
        if new and self.detail != "summary":
            self.sensed |= new
            cells = sorted(self.sensed, key=lambda c: (c[1], c[0]))
            rec.log("/world/sensed", rr.Boxes2D(centers=_centres(cells), half_sizes=[0.4, 0.4]))

    def _viewer_rows(self, record: StepRecord, robots: list[RobotStep]) -> None:
        """What the viewer draws at scale (docs/recording-schema.md): the aggregates of the plots beyond 16
        robots, the robots under an escape plan, the markers' labels (one per cell, up to 16 robots)."""
        rec, n = self.rec, len(robots)
        if n > 16:
            expansions = [float(rs.keys.expansions) if rs.keys else 0.0 for rs in robots]
            replan = [float(rs.replan_us) for rs in robots]
            for path, values in (("/aggregates/expansions", expansions), ("/aggregates/replan_us", replan)):
                rec.log(path, rr.Scalars([sum(values), sum(values) / n, max(values)]))
        for e in record.escapes:
            if e.action in ("start", "replan"):
                self.escaping |= set(e.group)
            if e.action in ("done", "failed"):
                self.escaping -= set(e.group)
        if self.escaping or self.escape_marked:
            cells = [rs.position for rs in robots if rs.robot in self.escaping]
            half = [[0.4, 0.4]] * len(cells)
            rec.log("/world/escaping", rr.Boxes2D(centers=_centres(cells), half_sizes=half))
        self.escape_marked = bool(self.escaping)
        self._auv_fill({a.cell: set() for rs in robots for a in rs.auvs}, robots)
        texts: dict[int, list[str]] = {}
        for e in record.escapes:
            if e.action in ("start", "replan", "guard"):
                for r in e.group:
                    texts[r] = [f"escape {e.action}"]
        for c in record.conflicts:
            texts.setdefault(c.target, []).append(c.kind)
        if texts or self.marked:
            shown = sorted(texts.items()) if n <= 16 else []
            self._labels([(robots[r].position, t) for r, t in shown])
        self.marked = bool(texts)

    def _auv_fill(self, cells: dict[tuple[int, int], set[int]], robots: list[RobotStep]) -> None:
        """``/world/auv_fill``: class 0 no AUV, ``i + 1`` an AUV of robot i alone, ``N + 1`` of several
        robots; a row (the image's buffer) only when the image changes."""
        for rs in robots:
            for a in rs.auvs:
                cells[a.cell].add(rs.robot)
        image = np.zeros_like(self.fill)
        for (x, y), owners in cells.items():
            image[y, x] = min(owners) + 1 if len(owners) == 1 else len(robots) + 1
        if not np.array_equal(image, self.fill):
            self.rec.log("/world/auv_fill", rr.SegmentationImage.from_fields(buffer=image.tobytes()))
            self.fill = image

    def _labels(self, marks: list[tuple[tuple[int, int], list[str]]]) -> None:
        w, h = self.width, self.height
        margin = min(w / 2, max(1.5, w / 8))
        anchors = [(min(max(x + 0.5, margin), w - margin), y + 1.0 if y < h - 1 else max(y - 1.0, 0.0))
                   for (x, y), _ in marks]  # fmt: skip
        labels = [t[0] + (f" +{len(t) - 1}" if len(t) > 1 else "") for _, t in marks]
        self.rec.log("/world/marker_labels", rr.Points2D(np.asarray(anchors, np.float32).reshape(-1, 2),
                                                         labels=labels))  # fmt: skip

    def end(self, end: RunEnd) -> None:
        self.rec.set_time("step", sequence=end.steps)
        self.rec.log("/positions", rr.Points2D(_centres(list(end.final_positions))))
        if self.detail != "summary":
            self._auv_fill({}, [])
        if self.escape_marked:
            self.rec.log("/world/escaping", rr.Boxes2D(centers=np.zeros((0, 2), np.float32), half_sizes=[]))
        left = [i for i, ok in enumerate(end.reached) if not ok]
        if left or (self.marked and self.detail != "summary"):
            why = [f" ({self.why_still[i]})" if self.why_still[i] else "" for i in left]
            marks = [(end.final_positions[i], [f"{self.ids[i]} not at its goal{w}"])
                     for i, w in zip(left, why, strict=True)]  # fmt: skip
            self._labels(marks if len(self.ids) <= 16 or len(left) <= 16 else [])
        self.rec.send_property("mrd", rr.AnyValues(
            status=end.status, steps=np.int64(end.steps), reached=list(end.reached),
            final_positions=[v for c in end.final_positions for v in c],
            no_path=[self.ids[i] for i in end.no_path],
        ))  # fmt: skip
        self.rec.disconnect()
        data = self.stream.read(flush=False) or b""
        del self.rec, self.stream
        rerun_bindings.flush_and_cleanup_orphaned_recordings()
        self.path.write_bytes(data)

    def abort(self) -> None:
        self.rec.disconnect()
