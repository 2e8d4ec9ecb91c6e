"""The default layout embedded in every recording.

A researcher who double-clicks a ``.rrd`` should land on the grid with the robots, their planned paths and
AUVs, already framed on the whole map (fixed visual bounds, so nothing depends on the camera guessing), with
the per-robot metrics and the conflict log beside it, and the ``step`` timeline looping once played.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.archetypes import TextLogColumns
from rerun.blueprint.encodings import TextLogColumn

from mrd import schema
from mrd import schema_viewer as viewer_schema
from mrd.schema_types import Entity

PATH_RADIUS = 0.05
"""Half the width of a planned-path line, in cells."""
PLAYBACK_FPS = 4.0
"""Steps per second when the viewer opens: slow enough to follow each robot's move."""
LEGEND_ROBOTS = 16
"""Time series show a line per robot, with a legend, up to this many robots; beyond, per-step aggregates."""
FIELD_VIEWS = 8
"""At full detail, g and rhs views (one tab each) for the first this many robots."""


_LOG_COLUMNS = TextLogColumns(
    text_log_columns=[
        TextLogColumn("LogLevel"),
        TextLogColumn("Body"),
        TextLogColumn("EntityPath", visible=False),
    ]
)


def _y_axis(tops: Mapping[str, float] | None, series: str) -> rrb.ScalarAxis | None:
    """From 0 to a tenth above the series' largest value after step 0 (at least 1); None: automatic."""
    if tops is None or series not in tops:
        return None
    return rrb.ScalarAxis(range=(0.0, max(1.0, 1.1 * float(tops[series]))))


_SERIES = (("Expansions per step", schema.EXPANSIONS_ENTITY), ("Replan time (µs)", schema.REPLAN_ENTITY))
_AGGREGATES = {schema.EXPANSIONS_ENTITY: viewer_schema.EXPANSIONS_AGGREGATE_ENTITY,
               schema.REPLAN_ENTITY: viewer_schema.REPLAN_AGGREGATE_ENTITY}  # fmt: skip


def _series_view(title: str, e: Entity, robot_paths: Sequence[str], axis: rrb.ScalarAxis | None,
                 time_range: rrb.VisibleTimeRange) -> rrb.TimeSeriesView:  # fmt: skip
    """A plot of one per-robot series: a line per robot up to ``LEGEND_ROBOTS`` robots; beyond, the sum,
    mean and max over the robots (``/aggregates/<metric>``; a robot's own lines stay in its entity)."""
    if len(robot_paths) <= LEGEND_ROBOTS:
        origin, contents = schema.METRICS, [f"+ {e.at(rid)}" for rid in robot_paths]
    else:
        origin, contents = viewer_schema.AGGREGATES, [f"+ {_AGGREGATES[e].path}"]
        title += f" (all {len(robot_paths)} robots)"
    return rrb.TimeSeriesView(name=title, origin=origin, contents=contents, time_ranges=[time_range],
                              plot_legend=rrb.PlotLegend(visible=True), axis_y=axis)  # fmt: skip


def make_blueprint(
    width: int,
    height: int,
    detail: str,
    robot_paths: Sequence[str],
    series_tops: Mapping[str, float] | None = None,
) -> rrb.Blueprint:
    """The default blueprint of a recording of a ``width`` x ``height`` map.

    ``robot_paths`` are the ``<id>`` segments used under ``/robots/`` (schema: docs/recording-schema.md).
    Summary recordings have no metrics or events, so they get the grid view alone. ``series_tops``: the
    largest ``expansions`` and ``replan_us`` from step 1 on, the tops of the plots' y axes (the plots
    start at step 1, but the viewer scales them to include step 0's initial plan, which flattened the rest).
    """
    # one entry per robot: view contents only match a whole path or a "/**" suffix, not "/robots/*/path"
    # the robots as drawn: one entity each (/world/robots/<id>); /positions (all of them in one batch, for
    # analysis) is outside /world, or every robot would be drawn twice
    grid_contents = [f"+ {schema.WORLD}/**"] + ([f"+ {schema.POSITIONS}"] if detail == "summary" else [])
    for rid in robot_paths:
        grid_contents += [f"+ {schema.PATH_ENTITY.at(rid)}", f"+ {schema.AUV_ENTITY.at(rid)}"]
    grid = rrb.Spatial2DView(
        name="Grid",
        origin="/",
        contents=grid_contents,
        visual_bounds=rrb.VisualBounds2D(x_range=[0.0, float(width)], y_range=[0.0, float(height)]),
        background=[25, 25, 30],
        # view defaults instead of a radius per strip in the data: one value instead of a column per robot
        defaults=[rr.LineStrips2D.from_fields(radii=PATH_RADIUS)],
    )
    # step 0 holds every robot's initial plan (thousands of expansions on a big map): the per-step plots
    # start at step 1, so that later replans are not flattened by it
    after_initial = rrb.VisibleTimeRange(
        "step", start=rrb.TimeRangeBoundary.absolute(seq=1), end=rrb.TimeRangeBoundary.infinite()
    )
    legend = rrb.TextDocumentView(name="Legend", origin=schema.LEGEND)
    if detail == "summary":
        root: rrb.Container | rrb.View = rrb.Horizontal(grid, legend, column_shares=[4, 1])
    else:
        side = rrb.Vertical(
            *(
                _series_view(
                    title, e, robot_paths, _y_axis(series_tops, e.path.rsplit("/", 1)[-1]), after_initial
                )
                for title, e in _SERIES
            ),
            # one log entity: its cut-off path column would take the room the messages need
            rrb.TextLogView(name="Conflicts", origin=schema.LOG, columns=_LOG_COLUMNS),
            legend,
            row_shares=[1, 1, 1, 1],
        )
        if detail == "full":  # the g/rhs fields: a tab per robot and field
            tabs = [
                rrb.TensorView(name=f"{part} {rid}", origin=schema.robot_entity(rid, part))
                for rid in robot_paths[:FIELD_VIEWS]
                for part in ("g", "rhs")
            ]
            side = rrb.Vertical(side, rrb.Tabs(*tabs, name="D* Lite fields"), row_shares=[3, 1])
        root = rrb.Horizontal(grid, side, column_shares=[3, 2])
    return rrb.Blueprint(
        root,
        # Loop over all steps at PLAYBACK_FPS once played. Rerun 0.47's TimePanel has no play state any more
        # (0.41 opened the viewer playing); a paused viewer sits on the last step, where the paths and AUVs
        # have been cleared.
        rrb.TimePanel(timeline="step", state="expanded", loop_mode="all", fps=PLAYBACK_FPS),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        auto_layout=False,
        auto_views=False,
    )
