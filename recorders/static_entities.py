"""The static entities of a recording (docs/recording-schema.md, "Static entities"): the robot and map
classes, the map image, the goals, the legend, and the static parts of the markers, labels, discs and
plot series. Archetype values go through Rerun's own archetypes (``rr.log``: a handful of calls per run);
the per-robot ones, hundreds at 50 robots, as one ``Columns`` batch."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr

from mrd import schema
from mrd import schema_viewer as viewer_schema
from mrd.events import RunStart
from mrd.palette import robot_rgb

from .arrow_columns import Columns, centres, strs
from .blueprint import LEGEND_ROBOTS
from .channels import RunInfo, comp
from .channels_fill import log_static as log_auv_fill
from .style import AGGREGATE_COLORS, ESCAPE_COLOR, LABEL_ROBOTS, LEGEND_TEXT, MAP_CLASSES


def log_static(rec: rr.RecordingStream, info: RunInfo, start: RunStart) -> None:
    """Every static entity of the run's detail level."""
    robot_classes = rr.AnnotationContext(
        [rr.AnnotationInfo(id=i, label=info.ids[i], color=robot_rgb(i)) for i in range(info.n)]
    )
    rec.log(schema.WORLD_ENTITY.path, robot_classes, static=True)
    _log_map(rec, start)
    class_ids = np.arange(info.n, dtype=np.uint16)
    goals = rr.Points2D(
        centres([g[0] for g in start.goals], [g[1] for g in start.goals]),
        class_ids=class_ids, radii=0.15, show_labels=False, draw_order=20.0,
    )  # fmt: skip
    rec.log(schema.GOALS_ENTITY.path, goals, static=True)
    rec.log(schema.LEGEND_ENTITY.path, rr.TextDocument(LEGEND_TEXT, media_type="text/markdown"), static=True)
    show = info.n <= LABEL_ROBOTS
    # a box's own label takes the box's colour (red on grey): the map shows /world/marker_labels in white,
    # one per cell, instead; hover shows a box's full label
    markers = rr.Boxes2D.from_fields(radii=0.08, show_labels=False, draw_order=35.0)
    rec.log(schema.MARKERS_ENTITY.path, markers, static=True)
    _log_scale(rec, info)
    if show:  # the ids in white (a disc's own label takes the disc's colour: unreadable on dark ones)
        labels = rr.Points2D.from_fields(
            labels=info.ids, colors=[255, 255, 255], radii=0.0, show_labels=True, draw_order=40.0
        )
        rec.log(schema.LABELS_ENTITY.path, labels, static=True)
    if not info.standard:
        # summary detail (batches): the positions batch is drawn as is, no per-robot copies (they double
        # the file); the layout shows /positions
        rec.log(schema.POSITIONS_ENTITY.path, robot_classes, static=True)
        batch = rr.Points2D.from_fields(
            class_ids=class_ids, labels=info.ids, radii=0.35, draw_order=30.0, show_labels=False
        )
        rec.log(schema.POSITIONS_ENTITY.path, batch, static=True)
        return
    log_auv_fill(rec, info)
    _per_robot(info).send(rec)


def _log_scale(rec: rr.RecordingStream, info: RunInfo) -> None:
    """The static parts of the entities of ``channels_scale``: marker labels (every detail), the escaping
    robots' frames, and beyond ``LEGEND_ROBOTS`` robots the aggregate plot lines."""
    labels = rr.Points2D.from_fields(colors=[255, 255, 255], radii=0.0, show_labels=True, draw_order=45.0)
    rec.log(viewer_schema.MARKER_LABELS_ENTITY.path, labels, static=True)
    if not info.standard:
        return
    frames = rr.Boxes2D.from_fields(radii=0.1, colors=[ESCAPE_COLOR], draw_order=33.0)
    rec.log(viewer_schema.ESCAPING_ENTITY.path, frames, static=True)
    if info.n > LEGEND_ROBOTS:
        for e in (viewer_schema.EXPANSIONS_AGGREGATE_ENTITY, viewer_schema.REPLAN_AGGREGATE_ENTITY):
            lines = rr.SeriesLines(colors=list(AGGREGATE_COLORS), names=list(viewer_schema.AGGREGATE_STATS))
            rec.log(e.path, lines, static=True)


def _log_map(rec: rr.RecordingStream, start: RunStart) -> None:
    classes = [rr.AnnotationInfo(id=c, label=lab, color=rgb) for c, lab, rgb in MAP_CLASSES]
    path = schema.MAP_ENTITY.path
    rec.log(path, rr.AnnotationContext(classes), static=True)
    # opaque: Rerun's default opacity is 0.5 beside another image (the AUV fill)
    truth = np.ascontiguousarray(start.truth, dtype=np.uint8)
    image = rr.SegmentationImage(truth, opacity=1.0, draw_order=-10.0)
    rec.log(path, image, static=True)


def _per_robot(info: RunInfo) -> Columns:
    """One entity per robot (schema 2): the static part of its disc and heading arrow, so a robot can be
    selected; up to ``LEGEND_ROBOTS`` robots also its plots' line colour and legend name, once (per row,
    the legend showed neither; a static row is a chunk of its own, ~1.7 KB in the file, so only where
    legends are shown)."""
    static = Columns(None)
    disc = schema.DISC_ENTITY
    for i, name in enumerate(info.names):
        values = {
            "Points2D:class_ids": pa.array([i], pa.uint16()),
            "Points2D:labels": strs([info.ids[i]]),
            "Points2D:radii": pa.array([0.35], pa.float32()),
            "Points2D:draw_order": pa.array([30.0], pa.float32()),
            "Points2D:show_labels": pa.array([False], pa.bool_()),  # hover shows it
            "Arrows2D:class_ids": pa.array([i], pa.uint16()),
            "Arrows2D:draw_order": pa.array([31.0], pa.float32()),
            "Arrows2D:show_labels": pa.array([False], pa.bool_()),
        }
        for c in disc.static():
            static.add(disc.at(name), comp(c), values[c.name])
        if info.n <= LEGEND_ROBOTS:
            for series in (schema.EXPANSIONS_ENTITY, schema.REPLAN_ENTITY):
                colors, names = series.static()
                static.add(series.at(name), comp(colors), pa.array([info.rgba[i]], pa.uint32()))
                static.add(series.at(name), comp(names), strs([info.ids[i]]))
    return static
