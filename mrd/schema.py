"""The one definition of an mrd recording (docs/recording-schema.md): entity paths, the application id,
the property group and the schema version. The writer (``mrd.recorders.rerun_recorder``), the viewer
layout (``mrd.recorders.blueprint``) and the reader (``mrd.analysis.load``) all import them from here, so
they cannot drift apart."""

from __future__ import annotations

SCHEMA_VERSION = 2
"""What the writer writes. 2: each robot's disc and heading arrow is its own entity ``/world/robots/<id>``
(the viewer can select, hide and follow one robot); ``/world/headings`` is gone. What analysis reads is
unchanged from 1, so the reader takes both."""
READABLE_SCHEMA_VERSIONS = (1, 2)
"""What the reader accepts."""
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

EVENTS = "/events"
CONFLICTS = "/events/conflicts"
ESCAPES = "/events/escapes"
"""mrdstar's escape events; an optional entity of schema 1."""
LOG = "/events/log"

METRICS = "/metrics"
ROBOTS_ROOT = "/robots"
ROBOT_PARTS = ("move", "path", "auv", "belief", "dstar", "g", "rhs")
"""The per-robot entities below ``/robots/<id>/``."""


def robot_entity(name: str, part: str) -> str:
    """``/robots/<name>/<part>``; ``name`` is the robot's entity-safe id."""
    return f"{ROBOTS_ROOT}/{name}/{part}"


def robot_disc(name: str) -> str:
    """``/world/robots/<name>``: one robot's disc (and, from standard detail, its heading arrow)."""
    return f"{ROBOTS}/{name}"


def metric_entity(name: str, metric: str) -> str:
    """``/metrics/<name>/<metric>`` (a time series per robot)."""
    return f"{METRICS}/{name}/{metric}"
