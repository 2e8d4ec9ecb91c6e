"""The layout every D* Lite backend shares (``mrd.dstar_lite``): the padded flat grid, the move table,
the integer heuristic, and the backend protocol.

Cells are integer ids on a grid padded with a permanently blocked one-cell border,
``id = (y+1)*(W+2) + (x+1)``, so neighbour lookups need no bounds checks. Costs are exact integers
(``mrd.moves.OCTILE_SCALE``), so "equally good" is exact equality.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from mrd.grid import Cell
from mrd.moves import Heading, MoveModel

INF = math.inf
HEAP_SLACK = 1024
"""Stale queue entries tolerated before the heap is compacted (the reference compacts above 4 entries per
live one plus this; the kernel's fixed-size heap when it is full, 2 per cell plus this). Compaction is
where the two differ (the kernel also drops identical duplicates), so the cross-check
(tests/test_dstar_kernel.py) shrinks it to force compaction often; it changes no pop order."""

Key = tuple[float, float]
Which = Literal["g", "rhs"]
Flags = bytearray | npt.NDArray[np.int64]
"""Blocked flags per id (1 = blocked): a bytearray in the reference, a row of the kernel's cell array."""
Move = tuple[int, int, int, int, int]
"""(direction, id offset, integer cost, corner offset a, corner offset b); corners 0 = none."""


@dataclass(frozen=True)
class Layout:
    """The geometry one search runs on: the padded grid, the move table and the integer heuristic."""

    width: int
    height: int
    model: MoveModel
    wp: int = field(init=False)
    """Row stride of the padded grid."""
    size: int = field(init=False)
    scale: int = field(init=False)
    """The straight move's integer cost (``MoveModel.integer_costs``): divide by it for cost units."""
    diag: int = field(init=False)
    hmode: int = field(init=False)
    """0 Manhattan, 1 Chebyshev, 2 octile (the kernel's code for ``MoveModel.heuristic_kind``)."""

    def __post_init__(self) -> None:
        scale, diag = self.model.integer_costs
        hmode = {"manhattan": 0, "chebyshev": 1, "octile": 2}[self.model.heuristic_kind]
        for name, value in (("wp", self.width + 2), ("size", (self.height + 2) * (self.width + 2)),
                            ("scale", scale), ("diag", diag), ("hmode", hmode)):  # fmt: skip
            object.__setattr__(self, name, value)  # derived fields of a frozen dataclass

    def moves(self) -> tuple[Move, ...]:
        return _rows(self.model, self.wp)

    def move_array(self) -> npt.NDArray[np.int64]:
        """The move table as the kernel's ``moves`` array (rows: offsets, costs, corner a, corner b,
        directions), shared by every search on this geometry: the kernel only reads it."""
        return _move_array(self.model, self.wp)

    def padded(self, mask: npt.NDArray[np.bool_]) -> bytes:
        """The blocked flags per id: ``mask`` inside a border of blocked cells."""
        padded = np.ones((self.height + 2, self.wp), dtype=np.uint8)
        padded[1:-1, 1:-1] = mask
        return padded.tobytes()

    def inside(self, cell: Cell) -> bool:
        return 0 <= cell[0] < self.width and 0 <= cell[1] < self.height

    def id(self, cell: Cell) -> int:
        return (cell[1] + 1) * self.wp + cell[0] + 1

    def cell(self, s: int) -> Cell:
        y, x = divmod(s, self.wp)
        return (x - 1, y - 1)

    def border(self, s: int) -> bool:
        y, x = divmod(s, self.wp)
        return y in (0, self.height + 1) or x in (0, self.wp - 1)

    def h(self, a: int, b: int) -> int:
        """Chebyshev (unit), Manhattan (4-connected) or octile distance, in internal integer units."""
        wp = self.wp
        dx = abs(a % wp - b % wp)
        dy = abs(a // wp - b // wp)
        mode = self.hmode
        if mode == 1:
            return dx if dx > dy else dy
        if mode == 0:
            return dx + dy
        lo, hi = (dx, dy) if dx < dy else (dy, dx)
        return (hi - lo) * self.scale + lo * self.diag

    def crop(self, flat: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """A per-id array (internal units, inf allowed) as a ``[y, x]`` field in cost units."""
        arr = np.asarray(flat, dtype=np.float64).reshape(self.height + 2, self.wp)
        return np.ascontiguousarray(arr[1:-1, 1:-1]) / self.scale


@functools.lru_cache(maxsize=64)
def _rows(model: MoveModel, stride: int) -> tuple[Move, ...]:
    """``MoveModel.table(stride).rows()``, once per geometry (every robot of a run shares it)."""
    return model.table(stride).rows()


@functools.lru_cache(maxsize=64)
def _move_array(model: MoveModel, stride: int) -> npt.NDArray[np.int64]:
    table = model.table(stride)
    return np.stack([table.offsets, table.costs, table.corner_a, table.corner_b, table.dirs])


def legal_moves(moves: tuple[Move, ...], blocked: Flags, s: int) -> list[tuple[int, int, int]]:
    """The moves a robot on ``s`` may take: ``(direction, target id, cost)`` in table order (target free,
    and the corners free where the move model requires it). The reference's one legality rule."""
    return [
        (d, s + off, cost)
        for d, off, cost, ca, cb in moves
        if not blocked[s + off] and not (ca and (blocked[s + ca] or blocked[s + cb]))
    ]


class DStarBackend(Protocol):
    """The search of one ``DStarLite``, over its ``Layout`` (ids, internal integer costs).

    A backend owns the blocked flags, g, rhs and the priority queue; the façade owns the start, ``km`` and
    the pending cell changes and passes them in. Two implementations must agree exactly (the same values,
    expansions, pops and ties): ``PythonBackend`` and ``mrd.dstar_fast.KernelBackend``.
    """

    def compute(self, start: int, km: int) -> int:
        """ComputeShortestPath for the robot on ``start``; returns the vertices expanded."""
        ...

    def repair(self, pending: Collection[int], start: int, km: int) -> None:
        """Recompute rhs of every vertex whose outgoing edges the changed cells ``pending`` touch
        (lines 21-29 of Fig. 40), in id order, and requeue them."""
        ...

    def argmin(self, s: int, heading: Heading | None) -> tuple[int, Heading] | None:
        """The legal successor of ``s`` minimising c + g (finite), ties by the tie-break for
        ``heading``: ``(id, direction)``, or None."""
        ...

    def path(self, s: int, goal: int, heading: Heading | None, limit: int) -> list[int]:
        """Ids of the greedy path from ``s`` (included) towards ``goal``, at most ``limit``, following
        ``argmin`` with the heading updated at each step."""
        ...

    def value(self, which: Which, s: int) -> float:
        """g(s) or rhs(s) in internal units (``math.inf`` when infinite)."""
        ...

    def field(self, which: Which) -> npt.NDArray[np.float64]:
        """g or rhs per id, internal units, inf where infinite."""
        ...

    def top(self) -> tuple[float, float, int] | None:
        """The smallest valid queue entry ``(k1, k2, id)``, None when the queue is empty."""
        ...

    @property
    def flags(self) -> Flags:
        """The blocked flags per id, written by the façade's ``set_blocked``."""
        ...

    @property
    def queue_size(self) -> int: ...

    @property
    def compactions(self) -> int: ...
