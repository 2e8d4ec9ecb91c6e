"""The joint planner's graph, built with numpy: every cell's legal moves under the move model, as CSR
arrays, and the small caches that let escapes on the same map state share a graph and its distance
tables (``mrd.lacam.JointGraph.build``).

A graph has two parts: what the walls allow (a ``WallMoves``: for every cell and direction of the
``MoveModel``'s table, whether the move stays off walls and, where corner cutting is forbidden, clear of
wall corners), kept per walls state; and what the robots outside the group take away (``restrict``:
moves into or out of their cells), made for each group. Both are array operations over the
``cells x directions`` table; the neighbour lists come out in direction order, exactly as
``MoveModel.neighbours(walls | occupied, walls)`` lists them (tests/test_joint_tables.py).

The caches are bounded by entries (``WALL_STATES``, ``GRAPH_STATES``) and hold only values that are a
function of their key, so a run's results never depend on what an earlier run left in them.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
import numpy.typing as npt

from mrd.moves import DIRECTIONS, MoveModel

I64 = npt.NDArray[np.int64]
B = npt.NDArray[np.bool_]
V = TypeVar("V")

WALL_STATES = 4
"""Walls states whose move tables are kept (a run's escapes see few: the group's beliefs)."""
GRAPH_STATES = 4
"""Map states (walls and outsiders) whose graphs, with their distance tables, are kept."""


class Lru(Generic[V]):
    """A least-recently-used map of at most ``size`` entries; with ``weigh``, the entries but the newest
    also go, oldest first, while the weights (bytes, weighed at each ``put``) sum to more than
    ``max_weight``."""

    def __init__(self, size: int, weigh: Callable[[V], int] | None = None, max_weight: int = 0) -> None:
        self.size = size
        self.weigh = weigh
        self.max_weight = max_weight
        self._items: OrderedDict[Hashable, V] = OrderedDict()

    def get(self, key: Hashable) -> V | None:
        value = self._items.get(key)
        if value is not None:
            self._items.move_to_end(key)
        return value

    def put(self, key: Hashable, value: V) -> None:
        self._items[key] = value
        self._items.move_to_end(key)
        while len(self._items) > self.size:
            self._items.popitem(last=False)
        weigh = self.weigh
        if weigh is not None:
            while len(self._items) > 1 and sum(weigh(v) for v in self._items.values()) > self.max_weight:
                self._items.popitem(last=False)

    def __len__(self) -> int:
        return len(self._items)


def _bits(a: B) -> bytes:
    return np.packbits(np.ascontiguousarray(a, dtype=bool)).tobytes()


def state_key(walls: B, occupied: B, model: MoveModel) -> Hashable:
    """The map state a graph depends on: move model, shape, walls and outsiders' cells."""
    return (model, walls.shape, _bits(walls), _bits(occupied))


@dataclass(frozen=True, eq=False)
class WallMoves:
    """Per cell ``s`` and move ``k`` of the model's direction order: ``targets[s, k]`` (the cell it goes
    to; 0 where ``legal[s, k]`` is False) and ``legal[s, k]`` (both cells off walls and, where the model
    forbids corner cutting, both cells beside a diagonal off walls too)."""

    targets: I64
    legal: B
    free: B
    """Per cell: not a wall."""

    def restrict(self, occupied: B) -> tuple[I64, I64, B]:
        """The CSR arrays ``ptr``, ``idx`` and the open mask with the ``occupied`` cells closed (no move
        into or out of them; they are not walls, so they do not block corners)."""
        open_mask = self.free & ~np.ascontiguousarray(occupied, dtype=bool).ravel()
        ok = self.legal & open_mask[:, None] & open_mask[self.targets]
        ptr = np.zeros(ok.shape[0] + 1, dtype=np.int64)
        np.cumsum(ok.sum(axis=1), out=ptr[1:])
        idx = np.ascontiguousarray(self.targets[ok], dtype=np.int64)  # row-major: cell by cell, in order
        return ptr, idx, open_mask


_WALLS: Lru[WallMoves] = Lru(WALL_STATES)
GRAPH_BYTES = 256 << 20
"""Bytes the kept graphs and their distance tables may hold (all but the newest graph go past it)."""


def _weight(graph: object) -> int:
    nbytes = getattr(graph, "nbytes", None)
    return int(nbytes()) if callable(nbytes) else 0


GRAPHS: Lru[object] = Lru(GRAPH_STATES, _weight, GRAPH_BYTES)
"""``mrd.lacam.JointGraph`` by ``state_key`` (typed ``object`` here: this module does not import lacam)."""


def wall_moves(walls: B, model: MoveModel) -> WallMoves:
    """``WallMoves`` for ``walls`` ``[y, x]`` (kept for the last ``WALL_STATES`` walls states)."""
    key = (model, walls.shape, _bits(walls))
    cached = _WALLS.get(key)
    if cached is None:
        cached = _build_wall_moves(np.asarray(walls, dtype=bool), model)
        _WALLS.put(key, cached)
    return cached


def _build_wall_moves(walls: B, model: MoveModel) -> WallMoves:
    h, w = walls.shape
    table = model.table(w + 2)
    pad_free = np.zeros((h + 2, w + 2), dtype=bool)
    pad_free[1:-1, 1:-1] = ~walls
    flat = pad_free.ravel()
    ys, xs = np.divmod(np.arange(h * w, dtype=np.int64), w)
    ids = (ys + 1) * (w + 2) + xs + 1  # each cell's id on the padded grid
    offsets = table.offsets[None, :]
    legal = flat[ids][:, None] & flat[ids[:, None] + offsets]
    corners = table.corner_a != 0
    if corners.any():
        ca, cb = table.corner_a[corners][None, :], table.corner_b[corners][None, :]
        legal[:, corners] &= flat[ids[:, None] + ca] & flat[ids[:, None] + cb]
    steps = np.asarray([DIRECTIONS[d][1] * w + DIRECTIONS[d][0] for d in table.dirs.tolist()], dtype=np.int64)
    targets = np.where(legal, np.arange(h * w, dtype=np.int64)[:, None] + steps[None, :], 0)
    return WallMoves(targets, legal, ~walls.ravel())


class Neighbours(dict[int, tuple[int, ...]]):
    """Per cell id, its neighbour ids (a tuple, made the first time it is asked for) from CSR arrays: a
    ``dict`` of the cells asked for so far, so a repeated look-up costs what a dict's does."""

    def __init__(self, ptr: I64, idx: I64) -> None:
        super().__init__()
        self._ptr, self._idx = ptr, idx

    def __missing__(self, s: int) -> tuple[int, ...]:
        if not 0 <= s < self._ptr.shape[0] - 1:
            raise KeyError(s)
        made = self[s] = tuple(self._idx[self._ptr[s] : self._ptr[s + 1]].tolist())
        return made
