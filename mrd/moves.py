"""Move model: connectivity, edge costs, corner cutting, heuristics and tie-breaks.

Directions are numbered clockwise from north, with y growing downwards (row 0 = north)::

    7 0 1        NW N NE
    6 . 2        W  .  E
    5 4 3        SW S SE

A heading is one of these numbers. Turning right (clockwise) adds 1 modulo 8.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, TypeAlias

import numpy as np
import numpy.typing as npt

CostModel: TypeAlias = Literal["unit", "octile"]
Heading: TypeAlias = int
IntArray: TypeAlias = npt.NDArray[np.int64]
BoolArray: TypeAlias = npt.NDArray[np.bool_]

DIRECTIONS: tuple[tuple[int, int], ...] = (
    (0, -1),  # 0 N
    (1, -1),  # 1 NE
    (1, 0),  # 2 E
    (1, 1),  # 3 SE
    (0, 1),  # 4 S
    (-1, 1),  # 5 SW
    (-1, 0),  # 6 W
    (-1, -1),  # 7 NW
)
DIRECTION_NAMES: tuple[str, ...] = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
SQRT2 = math.sqrt(2.0)
OCTILE_SCALE = 10**12
"""Octile costs are integers for D* Lite: straight = OCTILE_SCALE, diagonal = round(sqrt(2) * OCTILE_SCALE).
With floats, equal path costs summed in different orders differ in the last bits; the search then stops
with some equally short successors not yet expanded (their keys compare 1 ulp too large) and the
tie-break never sees them. Integer sums are exact and order-free, so ties are real ties. The rounding
error is below 1e-12 per diagonal move. Unit costs are plain integers (scale 1)."""


def direction_of(dx: int, dy: int) -> Heading:
    """The direction number of a unit step ``(dx, dy)`` (each in -1, 0, 1, not both 0)."""
    return DIRECTIONS.index((dx, dy))


def snap_heading(dx: float, dy: float) -> Heading:
    """The direction of the vector ``(dx, dy)`` snapped to the nearest of the 8 directions.

    Used for a robot's initial heading (start -> goal). Exact half-way angles (22.5 deg off an axis
    cannot occur on integer vectors, but 45-degree bisectors of e.g. (2, 1) can round either way) are
    resolved by Python's round-half-even on the octant index, which is deterministic.
    """
    if dx == 0 and dy == 0:
        return 0
    # angle measured clockwise from north with y down: north = (0, -1)
    angle = math.atan2(dx, -dy)
    return round(angle / (math.pi / 4)) % 8


class TieBreak(Protocol):
    """Orders the directions to try first when successors are equally good."""

    def order(self, heading: Heading | None) -> Sequence[Heading]: ...


@dataclass(frozen=True)
class FixedOrder:
    """Ties go to the first direction in N, NE, E, SE, S, SW, W, NW order, whatever the heading."""

    def order(self, heading: Heading | None) -> Sequence[Heading]:
        return (0, 1, 2, 3, 4, 5, 6, 7)


_HEADING_ORDERS: tuple[tuple[Heading, ...], ...] = tuple(
    tuple((h + t) % 8 for t in (0, 1, -1, 2, -2, 3, -3, 4)) for h in range(8)
)


@dataclass(frozen=True)
class SmallestTurn:
    """Ties go to the smallest turn from the current heading, then to the right-hand (clockwise) turn.

    This is the tie-break the MR-D* Lite planner uses (docs/decisions.md): a robot keeps going straight
    among equally short continuations, which is what the paper's worked example shows.
    """

    def order(self, heading: Heading | None) -> Sequence[Heading]:
        if heading is None:
            return _HEADING_ORDERS[0]
        return _HEADING_ORDERS[heading % 8]


@dataclass(frozen=True)
class MoveTable:
    """The move model on a flat grid whose rows are ``stride`` ids apart, one entry per move in direction
    order: a cell id ``s`` may move to ``s + offsets[k]`` at cost ``costs[k]`` (exact integers, see
    ``MoveModel.integer_costs``) or ``lengths[k]`` (1 or the diagonal cost, floats), and when
    ``corner_a[k] != 0`` only if ``s + corner_a[k]`` and ``s + corner_b[k]`` (the two cells beside a
    diagonal) are free too. The grid is assumed padded with a blocked border, so no bounds checks."""

    dirs: IntArray
    offsets: IntArray
    costs: IntArray
    lengths: npt.NDArray[np.float64]
    corner_a: IntArray
    corner_b: IntArray

    def rows(self) -> tuple[tuple[int, int, int, int, int], ...]:
        """``(direction, offset, cost, corner_a, corner_b)`` per move, as Python ints (for loops)."""
        cols = (self.dirs, self.offsets, self.costs, self.corner_a, self.corner_b)
        return tuple(zip(*(c.tolist() for c in cols), strict=True))


@dataclass(frozen=True)
class MoveModel:
    """How robots move: 8- or 4-connected, unit or octile costs, corner cutting or not.

    * ``unit``: every move costs 1; heuristic Chebyshev (eq. 4 of the paper).
    * ``octile``: straight 1, diagonal sqrt(2); heuristic octile distance (MovingAI's model).
    * ``corner_cutting=False``: a diagonal move needs both orthogonally adjacent cells free (MovingAI).
    * ``connectivity=4``: only N, E, S, W (heuristic Manhattan); ``cost`` then makes no difference.
    """

    cost: CostModel = "unit"
    corner_cutting: bool = False
    connectivity: Literal[4, 8] = 8

    def __post_init__(self) -> None:
        if self.cost not in ("unit", "octile"):
            raise ValueError(f"cost must be 'unit' or 'octile', not {self.cost!r}")
        if self.connectivity not in (4, 8):
            raise ValueError(f"connectivity must be 4 or 8, not {self.connectivity!r}")

    @property
    def directions(self) -> tuple[Heading, ...]:
        return (0, 1, 2, 3, 4, 5, 6, 7) if self.connectivity == 8 else (0, 2, 4, 6)

    @property
    def diagonal_cost(self) -> float:
        return SQRT2 if self.cost == "octile" else 1.0

    def step_cost(self, direction: Heading) -> float:
        return self.diagonal_cost if direction % 2 == 1 else 1.0

    @property
    def integer_costs(self) -> tuple[int, int]:
        """(straight, diagonal) step costs as exact integers: the table D* Lite and its kernel search
        with (divide by the straight cost for path lengths)."""
        if self.cost == "octile" and self.connectivity == 8:
            return OCTILE_SCALE, round(SQRT2 * OCTILE_SCALE)
        return 1, 1

    @property
    def heuristic_kind(self) -> Literal["manhattan", "chebyshev", "octile"]:
        """Which distance :meth:`heuristic` is (D* Lite's integer heuristic follows the same rule)."""
        if self.connectivity == 4:
            return "manhattan"
        return "chebyshev" if self.cost == "unit" else "octile"

    def distances(self, dx: npt.ArrayLike, dy: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """:meth:`heuristic` for arrays of displacements (free-space distances, e.g. for analysis)."""
        ax, ay = np.abs(np.asarray(dx, dtype=np.int64)), np.abs(np.asarray(dy, dtype=np.int64))
        kind = self.heuristic_kind
        if kind == "manhattan":
            return (ax + ay).astype(np.float64)
        if kind == "chebyshev":
            return np.maximum(ax, ay).astype(np.float64)
        return np.maximum(ax, ay) + (SQRT2 - 1.0) * np.minimum(ax, ay)

    def heuristic(self, dx: int, dy: int) -> float:
        """Admissible and consistent distance estimate for a displacement ``(dx, dy)``."""
        ax, ay = abs(dx), abs(dy)
        if self.connectivity == 4:
            return float(ax + ay)
        if self.cost == "unit":
            return float(max(ax, ay))
        lo, hi = (ax, ay) if ax < ay else (ay, ax)
        return hi + (SQRT2 - 1.0) * lo

    @property
    def checks_corners(self) -> bool:
        """Must both cells beside a diagonal move be free (8-connected, no corner cutting)?"""
        return self.connectivity == 8 and not self.corner_cutting

    def table(self, stride: int) -> MoveTable:
        """The moves on a padded flat grid with row stride ``stride`` (see ``MoveTable``)."""
        straight, diagonal = self.integer_costs
        dirs = self.directions
        steps = [DIRECTIONS[d] for d in dirs]
        corners = [(dx, dy * stride) if dx and dy and not self.corner_cutting else (0, 0) for dx, dy in steps]
        return MoveTable(
            dirs=np.asarray(dirs, dtype=np.int64),
            offsets=np.asarray([dy * stride + dx for dx, dy in steps], dtype=np.int64),
            costs=np.asarray([diagonal if d % 2 else straight for d in dirs], dtype=np.int64),
            lengths=np.asarray([self.step_cost(d) for d in dirs], dtype=np.float64),
            corner_a=np.asarray([a for a, _b in corners], dtype=np.int64),
            corner_b=np.asarray([b for _a, b in corners], dtype=np.int64),
        )

    def is_step(self, dx: npt.ArrayLike, dy: npt.ArrayLike) -> BoolArray:
        """Which displacements are a stay or one move of this model (elementwise): Chebyshev length at
        most 1, and not diagonal under 4-connectivity. Anything else is a jump."""
        ax, ay = np.abs(np.asarray(dx, dtype=np.int64)), np.abs(np.asarray(dy, dtype=np.int64))
        ok = np.maximum(ax, ay) <= 1
        if self.connectivity == 4:
            ok &= (ax + ay) <= 1
        return np.asarray(ok, dtype=bool)

    def cuts_corner(
        self, walls: BoolArray, src: IntArray, dst: IntArray
    ) -> BoolArray:  # fmt: skip
        """Which moves ``src[k] -> dst[k]`` (``(x, y)`` rows, inside ``walls``' ``[y, x]`` bounds) are unit
        diagonals past a wall corner that this model forbids (always False when it allows them)."""
        src = np.asarray(src, dtype=np.int64).reshape(-1, 2)
        dst = np.asarray(dst, dtype=np.int64).reshape(-1, 2)
        if not self.checks_corners or len(src) == 0:
            return np.zeros(len(src), dtype=bool)
        sx, sy, tx, ty = src[:, 0], src[:, 1], dst[:, 0], dst[:, 1]
        diagonal = (np.abs(tx - sx) == 1) & (np.abs(ty - sy) == 1)
        return np.asarray(diagonal & (walls[sy, tx] | walls[ty, sx]), dtype=bool)

    def neighbours(self, closed: BoolArray, walls: BoolArray | None = None) -> tuple[tuple[int, ...], ...]:
        """Per cell id ``y * W + x`` of the ``[y, x]`` grid: the ids it may move to, in direction order
        (empty for a ``closed`` cell). A move needs its target open and, where the model forbids corner
        cutting, both cells beside a diagonal free of ``walls`` (default: ``closed``)."""
        h, w = closed.shape
        corner_walls = closed if walls is None else walls
        table = self.table(w + 2)
        pad_open = np.zeros((h + 2, w + 2), dtype=bool)
        pad_open[1:-1, 1:-1] = ~closed
        pad_free = np.zeros((h + 2, w + 2), dtype=bool)
        pad_free[1:-1, 1:-1] = ~corner_walls
        flat_open, flat_free = pad_open.ravel(), pad_free.ravel()
        ys, xs = np.divmod(np.arange(h * w, dtype=np.int64), w)
        ids = (ys + 1) * (w + 2) + xs + 1
        legal = []
        for off, ca, cb in zip(table.offsets, table.corner_a, table.corner_b, strict=True):
            ok = flat_open[ids] & flat_open[ids + off]
            if ca:
                ok &= flat_free[ids + ca] & flat_free[ids + cb]
            legal.append(ok)
        ok = np.stack(legal, axis=1) if legal else np.zeros((h * w, 0), dtype=bool)
        steps = [(DIRECTIONS[d][1] * w + DIRECTIONS[d][0]) for d in table.dirs.tolist()]
        targets = np.arange(h * w, dtype=np.int64)[:, None] + np.asarray(steps, dtype=np.int64)[None, :]
        flat = targets[ok].tolist()  # cell by cell, in direction order
        ends = np.cumsum(ok.sum(axis=1)).tolist()
        return tuple(tuple(flat[a:b]) for a, b in zip([0, *ends[:-1]], ends, strict=True))
