"""Rows of ``mrd.schema.ENTITIES`` for reading runs of many robots in the viewer (issue 21): the markers'
labels, the robots under an escape plan, and per-step aggregates of the per-robot series. Viewer only:
analysis reads none of them. Kept apart from ``mrd.schema`` (which lists them in ``ENTITIES``) for size."""

from __future__ import annotations

from mrd.schema_types import BOOL, COLOR, F32, FLOAT, RERUN, STR, VEC2, Entity, comp

_EVERY = ("summary", "standard", "full")
_STANDARD = ("standard", "full")

MARKER_LABELS = "/world/marker_labels"
"""The markers' labels in white, one per marked cell (optional entity, viewer only)."""
ESCAPING = "/world/escaping"
"""Robots that follow an escape plan, at every step until it ends (optional entity, viewer only)."""
AUV_FILL = "/world/auv_fill"
"""Every robot's AUVs as translucent filled squares, one image at map resolution (optional entity, viewer
only; the cells themselves are ``/robots/<id>/auv``)."""
AGGREGATES = "/aggregates"
"""Per-step aggregates over all robots of the per-robot series (``/aggregates/<metric>``), for runs of
more than 16 robots, where one line per robot is unreadable (optional entity, viewer only)."""
AGGREGATE_STATS = ("sum", "mean", "max")
"""The instances of an ``/aggregates/<metric>`` row, in order."""

MARKER_LABELS_ENTITY = Entity(
    MARKER_LABELS,
    _EVERY,
    (
        comp("Points2D:colors", "Color", COLOR, "white", static=True),
        comp("Points2D:radii", "Radius", F32, "0", static=True),
        comp("Points2D:show_labels", "ShowLabels", BOOL, "true", static=True),
        comp("Points2D:draw_order", "DrawOrder", F32, static=True),
        comp("Points2D:positions", "Position2D", VEC2, "where a label is drawn: the bottom edge of the "
             "marked cell, moved inside the map (at the map's edges a label fell off it)"),
        comp("Points2D:labels", "Text", STR, "one per marked cell: its first marker's rule, `+k` when the "
             "cell has `k` more (e.g. `crowding +2`, `escape start`); at `T` `R2 not at its goal (<why>)`"),
    ),
    "a row at each step of `/world/markers` (standard and full), with conflict and escape labels only for "
    "runs of up to 16 robots (beyond, hover a marker for its label); every detail: the row at `T` for "
    "robots not at their goals (labelled up to 16 robots, or when at most 16 are left); viewer only",
)
ESCAPING_ENTITY = Entity(
    ESCAPING,
    _STANDARD,
    (
        comp("Boxes2D:radii", "Radius", F32, "0.1", static=True),
        comp("Boxes2D:colors", "Color", COLOR, "amber", static=True),
        comp("Boxes2D:draw_order", "DrawOrder", F32, static=True),
        comp("Boxes2D:centers", "Position2D", VEC2, "the cells of the robots that follow an escape plan"),
        comp("Boxes2D:half_sizes", "HalfSize2D", VEC2, "0.4"),
    ),
    "a row at every step with robots under an escape plan (from the plan's `start` to the step before "
    "its `done` or `failed`; a `replan` adds its group), and an empty row at the step after (recomputable "
    "from `/events/escapes`; viewer only)",
)
AUV_FILL_ENTITY = Entity(
    AUV_FILL,
    _STANDARD,
    (
        comp("AnnotationContext:context", "AnnotationContext", RERUN, "class 0: none (transparent); `i + 1`: "
             "an AUV of robot `i` only, labelled `AUV of <id>`, its colour; `N + 1`: `AUV of "
             "several robots`, grey", static=True),
        comp("SegmentationImage:format", "ImageFormat", RERUN, "the map's width x height; uint8 class ids, "
             "uint16 beyond 254 robots", static=True),
        comp("SegmentationImage:opacity", "Opacity", F32, "0.55", static=True),
        comp("SegmentationImage:draw_order", "DrawOrder", F32, "-5: above the map, below everything else",
             static=True),
        comp("SegmentationImage:buffer", "ImageBuffer", RERUN, "`[y, x]` class ids of the step's AUVs (all "
             "robots' `/robots/<id>/auv` instances)"),
    ),
    "a row at each step `0..T` where the image differs from the previous row (none before the first AUV; "
    "row `T` has no AUVs), so a step without a row keeps the last image; viewer only (recomputable from "
    "`/robots/<id>/auv`)",
)


def _aggregate(metric: str) -> Entity:
    return Entity(
        f"{AGGREGATES}/{metric}",
        _STANDARD,
        (
            comp("SeriesLines:colors", "Color", COLOR, "white, amber, red", static=True),
            comp("SeriesLines:names", "Name", STR, "`sum`, `mean`, `max`", static=True),
            comp("Scalars:scalars", "Scalar", FLOAT, f"3 instances: sum, mean and max over all robots of "
                 f"`/metrics/<id>/{metric}` at the step"),
        ),
        "every step `0..T-1`; only for runs of more than 16 robots (the layout's plots show these instead of "
        "a line per robot; each robot's own series stays in `/metrics/<id>/`); viewer only",
    )


EXPANSIONS_AGGREGATE_ENTITY = _aggregate("expansions")
REPLAN_AGGREGATE_ENTITY = _aggregate("replan_us")
