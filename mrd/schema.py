"""The one definition of an mrd recording (docs/recording-schema.md): entity paths, the application id,
the property group, the schema version, and the schema itself as data: ``ENTITIES`` (every entity, the
detail levels that write it, its components with their Arrow type and the analysis column they feed) and
``PROPERTIES`` (every recording property). The writer (``mrd.recorders``), the viewer layout
(``mrd.recorders.blueprint``) and the reader (``mrd.analysis.load``) take names from here, and the tables of
docs/recording-schema.md are rendered from it (``schema_markdown``, checked by tests/test_schema.py), so
they cannot drift apart."""

from __future__ import annotations

from mrd import schema_viewer as viewer
from mrd.schema_types import (
    BOOL,
    CLASS_ID,
    COLOR,
    F32,
    FLOAT,
    INT,
    RERUN,
    STR,
    STRIP,
    VEC2,
    Entity,
    Property,
    comp,
    plain,
)
from mrd.settings import RECORDING_DETAILS

SCHEMA_VERSION = 3
"""What the writer writes. 2: each robot's disc and heading arrow is its own entity ``/world/robots/<id>``
(the viewer can select, hide and follow one robot); ``/world/headings`` is gone. 3: the g/rhs fields
(full detail) are ``uint16`` where their values are whole numbers (``FIELD_UNREACHED`` for ``inf``) and
have a row only where they changed (docs/decisions.md). What analysis reads is unchanged from 1, so the
reader takes all three."""
READABLE_SCHEMA_VERSIONS = (1, 2, 3)
"""What the reader accepts."""
FIELD_UNREACHED = 65535
"""The ``uint16`` code of ``inf`` (a cell the search has not reached) in a g/rhs field of schema 3."""
APPLICATION_ID = "mrd"
RRD_HEADER_MAGIC = b"RRF2"
"""How an encoded ``.rrd`` starts: ``mrd view`` checks it before it starts a viewer on a file."""
RRD_FOOTER_MAGIC = b"RRF2FOOT"
"""How an encoded ``.rrd`` ends (then a 4-byte format version): after its footer, the chunk manifest.
The writer checks it on what Rerun encoded, the reader on what it reads (truncation)."""
PROPERTY_GROUP = "mrd"
PROPERTIES = f"/__properties/{PROPERTY_GROUP}"
"""Where Rerun keeps the recording properties of group ``PROPERTY_GROUP``."""

WORLD = "/world"
MAP = "/world/map"
ROBOTS = "/world/robots"
"""Schema 1: every robot's position, N per step. Schema 2: the parent of the per-robot discs."""
POSITIONS = "/positions"
"""Schema 2: every robot's position, N per step, in one batch: what analysis reads. Outside ``/world`` so
the grid view, which draws ``robot_disc`` per robot, does not draw every robot twice (a view that
excluded an entity from its contents stopped loading data in the 0.41 viewer)."""
GOALS = "/world/goals"
SENSED = "/world/sensed"
SENSING = "/world/sensing"
"""Each robot's sensing window, a square of ``2r + 1`` cells around it (standard detail; optional entity)."""
TRAILS = "/world/trails"
"""Each robot's last few cells as a line (standard detail; optional entity)."""
LABELS = "/world/labels"
"""The robots' ids on the map in white, for runs of few robots (every detail; optional, viewer only): a
label takes its point's colour, and on the discs of dark robot colours it could not be read."""
MARKERS = "/world/markers"
"""Conflict and escape markers on the map at their step (standard detail; optional entity of schema 1)."""
LEGEND = "/legend"
"""A static markdown text: what the colours and shapes on the map mean (optional entity of schema 1)."""

CONFLICTS = "/events/conflicts"
ESCAPES = "/events/escapes"
"""mrdstar's escape events; an optional entity of schema 1."""
LOG = "/events/log"

METRICS = "/metrics"
ROBOTS_ROOT = "/robots"


def robot_entity(name: str, part: str) -> str:
    """``/robots/<name>/<part>``; ``name`` is the robot's entity-safe id."""
    return f"{ROBOTS_ROOT}/{name}/{part}"


def robot_disc(name: str) -> str:
    """``/world/robots/<name>``: one robot's disc (and, from standard detail, its heading arrow)."""
    return f"{ROBOTS}/{name}"


def metric_entity(name: str, metric: str) -> str:
    """``/metrics/<name>/<metric>`` (a time series per robot)."""
    return f"{METRICS}/{name}/{metric}"


# ---------------------------------------------------------------------- the schema as data

DETAILS: tuple[str, ...] = RECORDING_DETAILS
"""The detail levels of a recording, least first (``RerunRecorder(detail=...)``, ``mrd record --detail``;
defined in ``mrd.settings``)."""
EVERY = DETAILS
"""Written at every detail level."""
STANDARD = ("standard", "full")
"""Written from standard detail on."""
FULL = ("full",)
"""Written at full detail only."""
SUMMARY_ONLY = ("summary",)
"""Written at summary detail only."""
_DETAIL_CODES = {EVERY: "S", STANDARD: "D", FULL: "F", SUMMARY_ONLY: "summary only"}


def _series(metric: str, note: str) -> Entity:
    return Entity(
        f"{METRICS}/<id>/{metric}",
        STANDARD,
        (
            comp("Scalars:scalars", "Scalar", FLOAT, column=f"planner.{metric}"),
            comp("SeriesLines:colors", "Color", COLOR, static=True),
            comp("SeriesLines:names", "Name", STR, static=True),
            comp("SeriesLines:colors", "Color", COLOR),
        ),
        "every step `0..T-1`" + (" (0 when the robot did not plan)" if metric == "expansions" else ""),
        note,
    )


def _field(part: str) -> Entity:
    return Entity(
        f"{ROBOTS_ROOT}/<id>/{part}",
        FULL,
        (comp("Tensor:data", "TensorData", RERUN, "shape `[height, width]`, dimension names `y`, `x`; a "
              "`U16` buffer when every finite value is a whole number below 65535 (unit cost: exact), `inf` "
              "stored as 65535; else (octile costs) `F32`, `inf` stored as NaN. Schema 2: always `F32`"),),
        "steps `0..T-1` where the planner captured the fields **and the robot's field differs from its "
        "previous row** (the latest row is the field in force; schema 2: every captured step); **only for "
        "maps with width x height <= 16 384 cells** (e.g. 128 x 128); larger maps get none",
    )


_BOXES = (comp("Boxes2D:centers", "Position2D", VEC2), comp("Boxes2D:half_sizes", "HalfSize2D", VEC2))
WORLD_ENTITY = Entity(
    WORLD, EVERY, (comp("AnnotationContext:context", "AnnotationContext", RERUN, static=True),),
    static_note="class id `i` -> label robot id `i`, colour of robot `i` (used by `/world/robots/<id>` and "
    "`/world/goals`)",
)  # fmt: skip
MAP_ENTITY = Entity(
    MAP,
    EVERY,
    (
        comp("AnnotationContext:context", "AnnotationContext", RERUN, static=True),
        comp("SegmentationImage:buffer", "ImageBuffer", RERUN, static=True, column="maps"),
        comp("SegmentationImage:format", "ImageFormat", RERUN, static=True, column="maps"),
        comp("SegmentationImage:draw_order", "DrawOrder", F32, "-10", static=True),
        comp("SegmentationImage:opacity", "Opacity", F32, "1 (Rerun's default beside another image: 0.5)",
             static=True),
    ),
    static_note="ground truth `[y, x]`, uint8 class ids: **0 free, 1 obstacle known in advance, 2 obstacle "
    "hidden until sensed** (`RunStart.truth`). Width = map width, height = map height; pixel `(x, y)` covers "
    "`[x, x+1) x [y, y+1)`. Its classes: 0 `free` (235,235,235), 1 `obstacle` (40,40,40), 2 `hidden "
    "obstacle` (170,150,215)",
)
GOALS_ENTITY = Entity(
    GOALS,
    EVERY,
    (
        comp("Points2D:positions", "Position2D", VEC2, "goal cell centres", static=True),
        comp("Points2D:class_ids", "ClassId", CLASS_ID, "`i`", static=True),
        comp("Points2D:radii", "Radius", F32, static=True),
        comp("Points2D:show_labels", "ShowLabels", BOOL, static=True),
        comp("Points2D:draw_order", "DrawOrder", F32, static=True),
    ),
    static_note="every detail level, no labels",
)
LEGEND_ENTITY = Entity(
    LEGEND, EVERY,
    (comp("TextDocument:text", "Text", STR, static=True),
     comp("TextDocument:media_type", "MediaType", STR, "markdown", static=True)),
    static_note="what the map's colours and shapes mean; the blueprint shows it beside the grid (optional "
    "entity)",
)  # fmt: skip
POSITIONS_ENTITY = Entity(
    POSITIONS,
    EVERY,
    (
        comp("Points2D:positions", "Position2D", VEC2, "N instances, cell centres, in priority order",
             column="steps.x, steps.y"),
        comp("AnnotationContext:context", "AnnotationContext", RERUN, static=True, levels=SUMMARY_ONLY),
        comp("Points2D:class_ids", "ClassId", CLASS_ID, static=True, levels=SUMMARY_ONLY),
        comp("Points2D:labels", "Text", STR, static=True, levels=SUMMARY_ONLY),
        comp("Points2D:radii", "Radius", F32, static=True, levels=SUMMARY_ONLY),
        comp("Points2D:draw_order", "DrawOrder", F32, static=True, levels=SUMMARY_ONLY),
        comp("Points2D:show_labels", "ShowLabels", BOOL, static=True, levels=SUMMARY_ONLY),
    ),
    "every step `0..T`: what analysis reads (schema 1: at `/world/robots`)",
    static_note="summary detail only: the robot classes and `Points2D` class ids, labels, radii: a summary "
    "recording draws the positions batch itself (per-robot copies would double a batch's files)",
)
DISC_ENTITY = Entity(
    f"{ROBOTS}/<id>",
    STANDARD,
    (
        comp("Points2D:class_ids", "ClassId", CLASS_ID, "`i`", static=True),
        comp("Points2D:labels", "Text", STR, "the id", static=True),
        comp("Points2D:radii", "Radius", F32, "0.35", static=True),
        comp("Points2D:draw_order", "DrawOrder", F32, static=True),
        comp("Points2D:show_labels", "ShowLabels", BOOL, static=True),
        comp("Arrows2D:class_ids", "ClassId", CLASS_ID, static=True),
        comp("Arrows2D:draw_order", "DrawOrder", F32, static=True),
        comp("Arrows2D:show_labels", "ShowLabels", BOOL, static=True),
        comp("Points2D:positions", "Position2D", VEC2, "1 instance: the cell centre"),
        comp("Arrows2D:origins", "Position2D", VEC2, "the same"),
        comp("Arrows2D:vectors", "Vector2D", VEC2, "0.75 x the unit step `(dx, dy)` of the heading, "
             "diagonals longer; shortened to end on the border where it would leave the map"),
    ),
    "every step `0..T`, the same cells as `/positions`; the heading at `T` is the direction of the last move "
    "(unchanged if the robot did not move). What the viewer draws",
    static_note="static part of robot `i`'s disc and heading arrow, standard and full detail (schema 2; "
    "schema 1 had one `/world/robots` batch and `/world/headings`)",
)
MOVE_ENTITY = Entity(
    f"{ROBOTS_ROOT}/<id>/move",
    EVERY,
    (
        plain("from_x", INT, "steps.x"),
        plain("from_y", INT, "steps.y"),
        plain("to_x", INT, "steps.x"),
        plain("to_y", INT, "steps.y"),
        plain("action", STR, "steps.action", "`move`, `wait`, `at_goal`, `stopped`"),
        plain("wait_reason", STR, None, '`""` unless `action == "wait"`'),
        plain("heading", INT, None, "0..7, heading at the start of the step, 0 = N clockwise"),
    ),
    "every step `0..T-1`",
)
MARKERS_ENTITY = Entity(
    MARKERS,
    EVERY,
    (
        comp("Boxes2D:radii", "Radius", F32, "0.08", static=True),
        comp("Boxes2D:show_labels", "ShowLabels", BOOL, "false: hover shows a box's label; the map shows "
             "`/world/marker_labels`", static=True),
        comp("Boxes2D:draw_order", "DrawOrder", F32, static=True),
        comp("Boxes2D:centers", "Position2D", VEC2, "cell centres"),
        comp("Boxes2D:half_sizes", "HalfSize2D", VEC2, "0.5"),
        comp("Boxes2D:colors", "Color", COLOR, "red: the robot got AUVs from a conflict; amber: the escape "
             "layer moves it; grey, at step `T`: the robot is not at its goal"),
        comp("Boxes2D:labels", "Text", STR, "the rules and robots, e.g. `CST3: R1 > R2`; at `T` `R2 not at "
             "its goal (<why it stood still>)`"),
    ),
    "standard and full: a row at every step with markers, and an empty row at the step after (clears them), "
    "recomputable from `/events/conflicts` and `/events/escapes`; every detail: the row at `T` for "
    "robots not at their goals (optional entity, viewer only)",
    static_note="static part of the markers (every detail)",
)
SENSING_ENTITY = Entity(
    SENSING, STANDARD,
    (comp("Boxes2D:centers", "Position2D", VEC2, "the robots' cells"),
     comp("Boxes2D:half_sizes", "HalfSize2D", VEC2, "`r + 0.5`: the `2r + 1` window"),
     comp("Boxes2D:radii", "Radius", F32, "0.02: thinner than a planned path"),
     comp("Boxes2D:colors", "Color", COLOR, "robot colour, faint")),
    "every step `0..T`, N instances; only for runs of up to 16 robots (more would cover the map); "
    "viewer only",
)  # fmt: skip
LABELS_ENTITY = Entity(
    LABELS,
    EVERY,
    (
        comp("Points2D:labels", "Text", STR, "the robot ids", static=True),
        comp("Points2D:colors", "Color", COLOR, "white", static=True),
        comp("Points2D:radii", "Radius", F32, "0", static=True),
        comp("Points2D:show_labels", "ShowLabels", BOOL, "true", static=True),
        comp("Points2D:draw_order", "DrawOrder", F32, static=True),
        comp("Points2D:positions", "Position2D", VEC2, "the robots' cell centres, N instances, in priority "
             "order"),
    ),
    "every step `0..T`; only for runs of up to 16 robots: the ids drawn in white on the map (a disc's own "
    "label takes the disc's colour, unreadable on dark ones; the discs keep theirs for hover); viewer only",
)
TRAILS_ENTITY = Entity(
    TRAILS, STANDARD,
    (comp("LineStrips2D:strips", "LineStrip2D", STRIP, "one per robot: its last 6 cells, cell centres"),
     comp("LineStrips2D:colors", "Color", COLOR, "robot colour, translucent")),
    "every step `0..T`, N strips; viewer only",
)  # fmt: skip
PATH_ENTITY = Entity(
    f"{ROBOTS_ROOT}/<id>/path",
    STANDARD,
    (
        comp("LineStrips2D:strips", "LineStrip2D", STRIP, "0 or 1 strip per row; points are cell centres, "
             "first point = `p_t`, at most `path_cap` points"),
        comp("LineStrips2D:colors", "Color", COLOR, "one per strip: the robot colour; the line width, 0.05 "
             "cells, is a default of the blueprint's grid view"),
        plain("length", INT, None, "cells in the planner's path before the cap"),
    ),
    "every step `0..T`; row `T` empty; a row with no strip when the planner gave no path",
)
AUV_ENTITY = Entity(
    f"{ROBOTS_ROOT}/<id>/auv",
    STANDARD,
    (
        *_BOXES[:1],
        comp("Boxes2D:half_sizes", "HalfSize2D", VEC2, "0.5, 0.5"),
        comp("Boxes2D:colors", "Color", COLOR, "robot colour (outlines; the fill: `/world/auv_fill`)"),
        plain("x", INT, None, "per instance: the cell"),
        plain("y", INT),
        plain("template", STR, None, "`AUVT1`, `AUVT2`, `AUVT3`, `cell`; `robot` for the naive planner's "
              "blocked robot cells"),
        plain("source", STR, None, "id of the robot whose position and heading produced it"),
    ),
    "every step `0..T` (0 instances when the robot has no AUVs; row `T` empty). Instance `j` = "
    "`RobotStep.auvs[j]`",
)
BELIEF_ENTITY = Entity(
    f"{ROBOTS_ROOT}/<id>/belief", STANDARD,
    (comp("Points2D:positions", "Position2D", VEC2, "cell centres"), plain("x", INT), plain("y", INT)),
    "only at steps where this robot's sensors turned unknown cells into known obstacles "
    "(`RobotStep.discovered`)",
)  # fmt: skip
SENSED_ENTITY = Entity(
    SENSED,
    STANDARD,
    (
        comp("Boxes2D:centers", "Position2D", VEC2, column="sensed"),
        comp("Boxes2D:half_sizes", "HalfSize2D", VEC2, "0.4"),
        comp("Boxes2D:radii", "Radius", F32),
        comp("Boxes2D:colors", "Color", COLOR, "black outlines"),
    ),
    "the union of all robots' discovered cells up to and including step `t`; a row only at steps where it "
    "grows",
)
DSTAR_ENTITY = Entity(
    f"{ROBOTS_ROOT}/<id>/dstar",
    STANDARD,
    (
        plain("km", FLOAT, "planner.km"),
        plain("k1", FLOAT, "planner.k1", "key of the start"),
        plain("k2", FLOAT, "planner.k2"),
        plain("top_k1", FLOAT, "planner.top_k1", "top key of the queue"),
        plain("top_k2", FLOAT, "planner.top_k2"),
        plain("g", FLOAT, "planner.g", "g of the start, `inf` kept as `inf`"),
        plain("rhs", FLOAT, "planner.rhs", "rhs of the start"),
        plain("queue_size", INT, "planner.queue_size"),
        plain("expansions", INT, "planner.expansions"),
    ),
    "steps `0..T-1` at which the robot ran UpdatePath (`RobotStep.keys` present); robots at their goal have "
    "no row",
)
EXPANSIONS_ENTITY = _series(
    "expansions",
    "the series' line: static, for runs of up to 16 robots (where the plot legends are shown), "
    "`SeriesLines:colors` (the robot colour, so that plots match the map) and `SeriesLines:names` (the robot "
    "id, the legend's name); beyond 16, `SeriesLines:colors` in every row instead (a static row is a chunk "
    "of its own, about 1.7 KB of file per entity)",
)
REPLAN_ENTITY = _series(
    "replan_us",
    "same components; the scalar is microseconds of wall time (not deterministic; the compiled kernel is "
    "loaded once per process before any search is timed, so a robot's first search is not charged for it)",
)
CONFLICTS_ENTITY = Entity(
    CONFLICTS,
    EVERY,
    (
        plain("type", STR, "conflicts.type", "`ConflictEvent.kind`: `CST1`..`CST5`, `crowding`, `adjacent`, "
              "`crossing`"),
        plain("higher", STR, "conflicts.higher", "robot id"),
        plain("lower", STR, "conflicts.lower", "robot id"),
        plain("target", STR, "conflicts.target", "robot id"),
        plain("template", STR, "conflicts.template"),
        plain("n_cells", INT, "conflicts.n_cells_total", "the cells the rule made AUVs for `target`, "
              "counting ones that already were AUVs this step"),
        plain("new_cells", INT, "conflicts.n_cells", "how many of them were new; optional: files written "
              "before it have none, and analysis shows NA"),
    ),
    "**one row per step that has conflicts**, instance `j` = `StepRecord.conflicts[j]` (so a dataframe "
    "query, which keeps one row per step, loses nothing); kept at summary detail too (files written "
    "before have none at summary)",
)
ESCAPES_ENTITY = Entity(
    ESCAPES,
    EVERY,
    (
        plain("action", STR, "escapes.action", "`start`, `replan`, `done`, `failed`, `guard`: "
              "`EscapeEvent.action`"),
        plain("trigger", STR, "escapes.trigger", 'robot id, `""` for none'),
        plain("cause", STR, "escapes.cause"),
        plain("chain", STR, "escapes.chain", "the wait-for chain, robot ids joined by `>`; a cycle repeats "
              "its first id"),
        plain("group", STR, "escapes.group_size", "robot ids joined by `,`"),
        plain("method", STR, "escapes.method", '`lacam`, `sequential`, `""` for `failed`/`guard`'),
        plain("plan_steps", INT, "escapes.plan_steps"),
        plain("lower_bound", INT, "escapes.lower_bound", "`EscapeEvent.lower_bound`, the plan's lower bound; "
              "0 for `failed`/`guard`"),
    ),
    "one row per step that has escape events of `mrdstar`'s escape layer (docs/decisions.md), instance "
    "`j` = `StepRecord.escapes[j]`. Optional in schema 1: files written before it, and runs of planners "
    "without the layer, have none (= no escapes); `lower_bound` and `method` are optional within it (files "
    'written before them load as NA / `""`)',
)
LOG_ENTITY = Entity(
    LOG, STANDARD,
    (comp("TextLog:text", "Text", STR), comp("TextLog:level", "TextLogLevel", STR)),
    "one row per conflict (WARN) at its step, one per escape event (INFO; `failed` and `guard` WARN), "
    "one per robot the first time it is `stopped` (WARN), a `run start` line at step 0 and a `run end` "
    "line at step `T` (INFO). For humans: read `/events/conflicts` for analysis",
)  # fmt: skip
G_ENTITY = _field("g")
RHS_ENTITY = _field("rhs")

ENTITIES: tuple[Entity, ...] = (
    WORLD_ENTITY, MAP_ENTITY, GOALS_ENTITY, LEGEND_ENTITY, POSITIONS_ENTITY, DISC_ENTITY, MOVE_ENTITY,
    MARKERS_ENTITY, viewer.MARKER_LABELS_ENTITY, viewer.ESCAPING_ENTITY, SENSING_ENTITY, LABELS_ENTITY,
    TRAILS_ENTITY, SENSED_ENTITY, PATH_ENTITY, AUV_ENTITY, viewer.AUV_FILL_ENTITY, BELIEF_ENTITY,
    DSTAR_ENTITY, EXPANSIONS_ENTITY, REPLAN_ENTITY, viewer.EXPANSIONS_AGGREGATE_ENTITY,
    viewer.REPLAN_AGGREGATE_ENTITY, CONFLICTS_ENTITY, ESCAPES_ENTITY, LOG_ENTITY, G_ENTITY, RHS_ENTITY,
)  # fmt: skip
"""Every entity of a schema-3 recording but the properties, in the docs' order (at scale: schema_viewer)."""

PROPERTIES_TABLE: tuple[Property, ...] = (
    Property("scenario", "str", "start", "scenario name (`paper/demo`, `random-32-32-10-random-1-20` for "
             "MovingAI input, …)", "runs.scenario"),
    Property("description", "str", "start", "scenario description (may be empty)", "runs.description"),
    Property("planner", "str", "start", "planner name (`mrdstar`, …)", "runs.planner"),
    Property("seed", "int", "start", "random seed", "runs.seed"),
    Property("cost", "str", "start", "cost model, `unit` or `octile`", "runs.cost"),
    Property("corner_cutting", "bool", "start", "diagonal moves may cut corners", "runs.corner_cutting"),
    Property("connectivity", "int", "start", "`4` (N, E, S, W) or `8` (also diagonals): "
             "`RunStart.connectivity`", "runs.connectivity"),
    Property("sensing_radius", "int", "start", "sensor range in cells", "runs.sensing_radius"),
    Property("max_steps", "int", "start", "step limit", "runs.max_steps"),
    Property("mrd_version", "str", "start", "`mrd.__version__` of the writer", "runs.version", "recorder"),
    Property("schema_version", "int", "start", "`3` (this document; `2` before the compact g/rhs fields, "
             "`1` before the per-robot entities)",
             "runs.schema_version", "recorder"),
    Property("width", "int", "start", "map width in cells", "runs.width", "recorder"),
    Property("height", "int", "start", "map height in cells", "runs.height", "recorder"),
    Property("robot_ids", "str[]", "start", "robot ids in priority order", "robots.robot_id"),
    Property("robot_paths", "str[]", "start", "the `<id>` used in entity paths, same order", "robots",
             "recorder"),
    Property("starts", "cells", "start", "flattened start cells `[x0, y0, x1, y1, …]` in priority order",
             "robots.start_x, robots.start_y"),
    Property("goals", "cells", "start", "flattened goal cells, the same way", "robots.goal_x, robots.goal_y"),
    Property("detail", "str", "start", "`summary`, `standard` or `full`", None, "recorder"),
    Property("path_cap", "int", "start", "maximum number of points per planned path (see "
             "`/robots/<id>/path`)", None, "recorder"),
    Property("extra", "str", "start", "`RunStart.extra` as a JSON object: `templates` (MR-D* Lite), a peer "
             "solver's status, a replayed plan's source; files written before the `connectivity` property "
             "kept `connectivity` here (as a string), and readers fall back to it, then to 8", "runs",
             "recorder"),
    Property("status", "str", "end", "`solved`, `max_steps` or `stuck`", "runs.status"),
    Property("steps", "int", "end", "`T`", "runs.steps"),
    Property("reached", "bool[]", "end", "robot i ended on its goal"),
    Property("final_positions", "cells", "end", "flattened `[x0, y0, …]` = `p_T`"),
    Property("no_path", "str[]", "end", "ids of robots that stopped because obstacles leave them no path "
             "(0..N instances)", None, "recorder"),
)
"""Every recording property, in the order they are written (``when`` says at which end of the run)."""


def properties(when: str) -> tuple[Property, ...]:
    """The properties written at ``when`` (``start`` or ``end``), in order."""
    return tuple(p for p in PROPERTIES_TABLE if p.when == when)


def read_properties() -> tuple[str, ...]:
    """The properties analysis reads (those that feed a table column)."""
    return tuple(p.name for p in PROPERTIES_TABLE if p.column is not None)


def _entity_rows(temporal: bool) -> list[str]:
    if not temporal:
        lines = ["| entity | components | notes |", "|---|---|---|"]
        for e in ENTITIES:
            if e.static():
                listed = ", ".join(c.markdown() for c in e.static())
                lines.append(f"| `{e.path}` | {listed} | {e.static_note} |")
        return lines
    lines = ["| entity | components (type) | rows | detail |", "|---|---|---|---|"]
    for e in ENTITIES:
        comps = e.temporal()
        if comps:
            text = ", ".join(c.markdown() for c in comps) + (f"; {e.note}" if e.note else "")
            lines.append(f"| `{e.path}` | {text} | {e.rows} | {_DETAIL_CODES[e.levels]} |")
    return lines


def schema_markdown(table: str) -> str:
    """A table of docs/recording-schema.md (between its ``schema-table:<table>`` markers): ``start`` and
    ``end`` (the properties), ``static`` and ``temporal`` (the entities)."""
    if table in ("start", "end"):
        lines = ["| field | type | meaning |", "|---|---|---|", *(p.markdown() for p in properties(table))]
    else:
        lines = _entity_rows(table == "temporal")
    return "\n".join(lines)


SCHEMA_TABLES = ("start", "end", "static", "temporal")
"""The tables of docs/recording-schema.md rendered from ``ENTITIES`` and ``PROPERTIES_TABLE``."""
