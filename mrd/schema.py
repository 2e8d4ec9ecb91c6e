"""The one definition of an mrd recording (docs/recording-schema.md): entity paths, the application id,
the property group and the schema version. The writer (``mrd.recorders.rerun_recorder``), the viewer
layout (``mrd.recorders.blueprint``) and the reader (``mrd.analysis.load``) all import them from here, so
they cannot drift apart."""

from __future__ import annotations

SCHEMA_VERSION = 1
"""What the writer writes."""
READABLE_SCHEMA_VERSIONS = (1,)
"""What the reader accepts."""
APPLICATION_ID = "mrd"
RRD_FOOTER_MAGIC = b"RRF2FOOT"
"""How an encoded ``.rrd`` ends (then a 4-byte format version): after its footer, the chunk manifest.
The writer checks it on what Rerun encoded, the reader on what it reads (truncation)."""
PROPERTY_GROUP = "mrd"
PROPERTIES = f"/__properties/{PROPERTY_GROUP}"
"""Where Rerun keeps the recording properties of group ``PROPERTY_GROUP``."""

WORLD = "/world"
MAP = "/world/map"
ROBOTS = "/world/robots"
GOALS = "/world/goals"
HEADINGS = "/world/headings"
SENSED = "/world/sensed"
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


def metric_entity(name: str, metric: str) -> str:
    """``/metrics/<name>/<metric>`` (a time series per robot)."""
    return f"{METRICS}/{name}/{metric}"
