"""How an mrd recording looks in the viewer: colours, sizes, the legend text (docs/recording-schema.md).
None of it is read by analysis; the recorder's channels and static entities take it from here."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

HEADING_LENGTH = 0.75
"""Length of a heading arrow in cells: it sticks out of the robot's disc (radius 0.35)."""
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
AUV_ALPHA = 220
"""An AUV's outline alpha (as before issue 21): the 0.47 viewer does not blend lines (box outlines)."""
AUV_FILL_OPACITY = 0.55
"""An AUV's fill (``/world/auv_fill``): the robot's colour over the map, translucent enough to show the
cell beneath (free or hidden obstacle). The image's opacity, not the classes' alpha: the 0.47 viewer
applies a class colour's alpha twice (a darkened, muddy fill)."""
AUV_SEVERAL_COLOR = (90, 90, 100)
"""The fill of a cell that is an AUV of two or more robots (each robot's outline still shows on it)."""
SENSING_ALPHA = 70
SENSING_LINE_RADIUS = 0.02
"""A sensing window's line: thinner than a planned path's (radius 0.05)."""
AGGREGATE_COLORS = ((235, 235, 235), (250, 170, 0), (230, 40, 40))
"""The lines of ``/aggregates/<metric>``: sum white, mean amber, max red."""
LEGEND_TEXT = """\
**Map**: light cells free, dark cells obstacles, lavender cells obstacles that are hidden until sensed;
black outlines are the cells sensed so far.

**Robots**: a disc in the robot's colour (R1 red, R2 green, R3 blue, R4 orange, then 60 more), its
heading arrow, its goal as a small dot, its planned path as a line.

**AUVs**: translucent squares filled and outlined in a robot's colour are cells blocked *for that robot*
this step (artificial untraversable vertices, docs/auv-templates.md); a grey fill is a cell blocked for
several robots (hover it; each one's outline is drawn).

**Trails and windows**: a darker line behind a robot is where it was over its last steps; a hairline
square in its colour is its sensing window (drawn up to 16 robots).

**Markers**: a red outline is a robot that got AUVs from a conflict this step (the white label names the
rule, `+2` when two more apply; up to 16 robots, beyond hover the outline), an amber one a robot that an
escape event names; an amber frame marks each robot that follows an escape plan, until the plan ends.
At the last step a grey outline is a robot that did not reach its goal, labelled with why it stood still.

**Plots**: up to 16 robots a line per robot; beyond, the sum, mean and max over all robots at each step
(a robot's own series: `/metrics/<id>/`).

Select a robot in the blueprint panel (`/robots/<id>`) to see its path, AUVs, moves and D* Lite keys.
"""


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
