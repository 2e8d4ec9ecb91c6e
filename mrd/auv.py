"""AUV templates: which cells become artificial untraversable vertices (AUVs) for a robot Ro that
conflicts with a robot R, given R's cell, next cell and heading (section 3.2, Figs. 30-32).

The paper's drawings of the templates (Figs. 30-32) did not survive extraction. ``PAPER_READING`` is our
reconstruction, checked against every textual cue that did (docs/auv-templates.md):

* AUVT1(R) = R's current cell + the three cells in front of it (ahead, ahead rotated -45 and +45 deg).
* AUVT2(R) = R's next cell + the three cells in front of that next cell.
* AUVT3(R) = the same cells as AUVT2; a separate template because the paper has three (kept separate in
  the data so that variants can differ).

"In front" is relative to R's heading: the direction of R's next move when it moves, otherwise the
direction of its last move. Templates are data (offsets per heading), so a variant is a new
``TemplateSet`` passed to the planner; nothing else changes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from mrd.grid import Cell
from mrd.moves import DIRECTIONS, Heading

Offsets = tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class AuvTemplate:
    """Cell offsets, one tuple per heading 0..7 (N, NE, ..., NW), relative to an anchor cell."""

    name: str
    anchor: Literal["current", "next"]
    """``current``: offsets are from R's current cell; ``next``: from R's next cell (its current cell
    when it does not move)."""
    offsets: tuple[Offsets, ...]

    def __post_init__(self) -> None:
        if len(self.offsets) != 8:
            raise ValueError(f"template {self.name} needs offsets for 8 headings, got {len(self.offsets)}")
        for per_heading in self.offsets:
            if len(per_heading) > 11:
                raise ValueError(f"template {self.name}: the paper's AUVs have at most 11 cells")

    def cells(self, current: Cell, next_cell: Cell, heading: Heading) -> tuple[Cell, ...]:
        ax, ay = current if self.anchor == "current" else next_cell
        return tuple((ax + dx, ay + dy) for dx, dy in self.offsets[heading % 8])


def _front(heading: Heading) -> Offsets:
    """The anchor cell plus the three cells in front of it: ahead, then ahead -45 deg, ahead +45 deg."""
    return ((0, 0), *(DIRECTIONS[(heading + k) % 8] for k in (0, -1, 1)))


def _table(fn: Callable[[Heading], Offsets]) -> tuple[Offsets, ...]:
    return tuple(fn(h) for h in range(8))


@dataclass(frozen=True)
class TemplateSet:
    """The three AUV templates a planner uses."""

    name: str
    auvt1: AuvTemplate
    auvt2: AuvTemplate
    auvt3: AuvTemplate


PAPER_READING = TemplateSet(
    name="paper-reading",
    auvt1=AuvTemplate("AUVT1", "current", _table(_front)),
    auvt2=AuvTemplate("AUVT2", "next", _table(_front)),
    auvt3=AuvTemplate("AUVT3", "next", _table(_front)),
)

def ascii_drawing(template: AuvTemplate, heading: Heading) -> str:
    """A 5x5 drawing centred on R's current cell (R; X when it is itself an AUV), '#' = AUV, '+' = R's
    next cell when it is not an AUV, '.' = other cells.

    Used by docs/auv-templates.md and its test, so the drawings in the docs are the data.
    """
    dx, dy = DIRECTIONS[heading % 8]
    cells = set(template.cells((0, 0), (dx, dy), heading))
    rows = []
    for y in range(-2, 3):
        row = []
        for x in range(-2, 3):
            if (x, y) == (0, 0):
                row.append("X" if (x, y) in cells else "R")
            elif (x, y) in cells:
                row.append("#")
            elif (x, y) == (dx, dy):
                row.append("+")
            else:
                row.append(".")
        rows.append("".join(row))
    return "\n".join(rows)
