"""D* Lite, optimized version (Koenig & Likhachev 2002, Fig. 4; 2005 journal version).

One instance is one robot's search: it owns its g and rhs values, its priority queue, its key modifier
``km`` and its own view of which cells are blocked (the robot's belief plus any AUVs). Nothing here is
shared between robots, so robots can never corrupt each other's search state.

The search runs backwards from the goal, so g(s) is the cost from s to the goal and the robot moves to
argmin over successors s' of c(start, s') + g(s').

One layout, two backends. ``DStarLite`` is the façade every caller uses: it owns the ``Layout`` (the
geometry and the move table), the start, ``km``, the pending cell changes and the bookkeeping, and hands
the search itself to a ``DStarBackend`` (the protocol below): ``PythonBackend`` here, the readable
reference, or ``mrd.dstar_fast.KernelBackend``, the same loops compiled with numba. ``make_dstar``
(``mrd.dstar_fast``) is the one factory robots and ``mrd path`` use.

Layout: cells are integer ids on a grid padded with a permanently blocked one-cell border,
``id = (y+1)*(W+2) + (x+1)``, so neighbour lookups need no bounds checks. The reference keeps g, rhs and
the queue keys in flat Python lists indexed by id: in an interpreted loop a list index is about three
times faster than a numpy scalar index. Allocating them is one C-level fill (no per-vertex Python work); a
vertex is "initialised" (g = rhs = inf) by that fill and touched only when the search reaches it, as the
paper's note on lazy initialisation asks. ``g_field()``/``rhs_field()`` return numpy arrays for recording.

"No path" is ``rhs(start) == inf`` after ``compute_shortest_path()``. With the optimized loop exit
(``TopKey < key(start) or rhs(start) > g(start)``), g(start) may stay infinite while rhs(start) is
finite and correct, so g(start) must not be used for that test.

Costs are exact integers internally (``OCTILE_SCALE``), so "equally good" is exact equality. Ties among
equally good successors are broken by a pluggable ``TieBreak``
(``mrd.moves``): the first direction in its order for the given heading wins.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Collection, Iterable
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from mrd.grid import Cell
from mrd.moves import FixedOrder, Heading, MoveModel, TieBreak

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
        return self.model.table(self.wp).rows()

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


class PythonBackend:
    """The reference backend: Python lists and ``heapq`` (see the module docstring)."""

    def __init__(
        self, layout: Layout, mask: npt.NDArray[np.bool_], start: int, goal: int, tie_break: TieBreak,
        heap_slack: int,
    ) -> None:  # fmt: skip
        self.layout, self.tie_break, self._goal = layout, tie_break, goal
        self._moves = layout.moves()
        self.flags = self._bl = bytearray(layout.padded(mask))
        n = layout.size
        self._g: list[float] = [INF] * n
        self._rhs: list[float] = [INF] * n
        self._qk1: list[float] = [INF] * n
        self._qk2: list[float] = [INF] * n
        self._inq = bytearray(n)
        self._heap: list[tuple[float, float, int]] = []
        self._qsize = 0
        self._heap_slack = heap_slack
        self._compactions = 0
        self._start, self._km = start, 0
        self._rhs[goal] = 0
        self._push(goal, (layout.h(start, goal), 0))

    # ---- protocol: state ------------------------------------------------------------------------
    @property
    def queue_size(self) -> int:
        return self._qsize

    @property
    def compactions(self) -> int:
        return self._compactions

    def value(self, which: Which, s: int) -> float:
        return (self._g if which == "g" else self._rhs)[s]

    def field(self, which: Which) -> npt.NDArray[np.float64]:
        return np.asarray(self._g if which == "g" else self._rhs, dtype=np.float64)

    # ---- queue ---------------------------------------------------------------------------------
    def _push(self, s: int, key: tuple[float, float]) -> None:
        if not self._inq[s]:
            self._inq[s] = 1
            self._qsize += 1
        elif self._qk1[s] == key[0] and self._qk2[s] == key[1]:
            return
        self._qk1[s], self._qk2[s] = key
        heapq.heappush(self._heap, (key[0], key[1], s))
        if len(self._heap) > 4 * self._qsize + self._heap_slack:
            self._compact()

    def _remove(self, s: int) -> None:
        if self._inq[s]:
            self._inq[s] = 0
            self._qsize -= 1

    def _compact(self) -> None:
        self._compactions += 1
        inq, qk1, qk2 = self._inq, self._qk1, self._qk2
        self._heap = [e for e in self._heap if inq[e[2]] and qk1[e[2]] == e[0] and qk2[e[2]] == e[1]]
        heapq.heapify(self._heap)
        # identical duplicates may survive; they are harmless (the second becomes stale when popped)

    def top(self) -> tuple[float, float, int] | None:
        heap, inq, qk1, qk2 = self._heap, self._inq, self._qk1, self._qk2
        while heap:
            k1, k2, s = heap[0]
            if inq[s] and qk1[s] == k1 and qk2[s] == k2:
                return heap[0]
            heapq.heappop(heap)
        return None

    def _update_vertex(self, s: int) -> None:
        g, r = self._g[s], self._rhs[s]
        if g != r:
            m = g if g < r else r
            self._push(s, (m + self.layout.h(self._start, s) + self._km, m))
        elif self._inq[s]:
            self._inq[s] = 0
            self._qsize -= 1

    # ---- graph ---------------------------------------------------------------------------------
    def _succ_min(self, s: int) -> float:
        """min over successors s' of c(s, s') + g(s'): the right-hand side of eq. (2)."""
        if self._bl[s]:
            return INF
        g = self._g
        return min((cost + g[t] for _d, t, cost in legal_moves(self._moves, self._bl, s)), default=INF)

    # ---- protocol: search ----------------------------------------------------------------------
    def repair(self, pending: Collection[int], start: int, km: int) -> None:
        self._start, self._km = start, km
        affected: set[int] = set()
        for s in pending:
            affected.add(s)
            affected.update(s + off for _d, off, _c, _a, _b in self._moves)
        for u in sorted(affected):
            if self.layout.border(u):
                continue
            if u != self._goal:
                self._rhs[u] = self._succ_min(u)
            self._update_vertex(u)

    def compute(self, start: int, km: int) -> int:
        """ComputeShortestPath of the optimized D* Lite; returns the number of expansions."""
        self._start, self._km = start, km
        g, rhs, blocked, moves = self._g, self._rhs, self._bl, self._moves
        goal, h, upd = self._goal, self.layout.h, self._update_vertex
        expanded = 0
        while True:
            top = self.top()
            if top is None:
                break
            gs, rs = g[start], rhs[start]
            ms = gs if gs < rs else rs
            k1, k2, u = top
            if not ((k1, k2) < (ms + km, ms) or rs > gs):
                break
            gu, ru = g[u], rhs[u]
            mu = gu if gu < ru else ru
            knew = (mu + h(start, u) + km, mu)
            if (k1, k2) < knew:
                self._push(u, knew)
                continue
            expanded += 1
            overconsistent = gu > ru
            if overconsistent:
                g[u] = ru
                self._remove(u)
            else:
                g[u] = INF
            if not blocked[u]:  # only the goal can be blocked and overconsistent: it has no in-edges
                for _d, s, cost in legal_moves(moves, blocked, u):
                    if s != goal:
                        if overconsistent:
                            if cost + ru < rhs[s]:
                                rhs[s] = cost + ru
                        elif rhs[s] == cost + gu:
                            rhs[s] = self._succ_min(s)
                    upd(s)
            if not overconsistent:
                upd(u)
        return expanded

    def argmin(self, s: int, heading: Heading | None) -> tuple[int, Heading] | None:
        g = self._g
        values = {d: (cost + g[t], t) for d, t, cost in legal_moves(self._moves, self._bl, s) if g[t] < INF}
        if not values:
            return None
        best = min(v for v, _t in values.values())
        for d in self.tie_break.order(heading):
            entry = values.get(d)
            if entry is not None and entry[0] == best:
                return entry[1], d
        raise AssertionError("tie-break order must list every direction")  # pragma: no cover

    def path(self, s: int, goal: int, heading: Heading | None, limit: int) -> list[int]:
        out = [s]
        while s != goal and len(out) < limit:
            found = self.argmin(s, heading)
            if found is None:
                break
            s, heading = found
            out.append(s)
        return out


class DStarLite:
    """Incremental shortest paths from a moving start to a fixed goal on an 8- (or 4-) connected grid.

    The façade over one backend (``PythonBackend`` here; ``mrd.dstar_fast.FastDStarLite`` is this class
    with the compiled one): every public method behaves identically whichever backend runs.
    """

    def __init__(
        self,
        blocked: npt.ArrayLike,
        start: Cell,
        goal: Cell,
        model: MoveModel | None = None,
        tie_break: TieBreak | None = None,
        heap_slack: int = HEAP_SLACK,
    ) -> None:
        mask = np.asarray(blocked, dtype=bool)
        if mask.ndim != 2:
            raise ValueError("blocked must be a 2-D [y, x] mask")
        self.model = model or MoveModel()
        self.tie_break: TieBreak = tie_break or FixedOrder()
        self.height, self.width = (int(n) for n in mask.shape)
        self.layout = Layout(self.width, self.height, self.model)
        self._scale = self.layout.scale
        self._moves = self.layout.moves()
        for name, cell in (("start", start), ("goal", goal)):
            if not self.layout.inside(cell):
                raise ValueError(f"{name} {cell} is outside the {self.width}x{self.height} grid")
        self._start = self.layout.id(start)
        self._goal = self.layout.id(goal)
        self._last = self._start
        self._km = 0
        self.expansions = 0
        """Vertices expanded (popped and made consistent or underconsistent) since creation."""
        self.last_expansions = 0
        """Vertices expanded by the most recent ``compute_shortest_path`` call."""
        self._pending: set[int] = set()
        self.version = 0
        """Bumped whenever g, rhs, a blocked cell or the start changes: callers may memoize anything
        derived from the search (the next move, the path) until it moves on."""
        self._settled = False  # compute_shortest_path ran since the last start or cell change
        self.backend: DStarBackend = self._make_backend(mask, heap_slack)

    def _make_backend(self, mask: npt.NDArray[np.bool_], heap_slack: int) -> DStarBackend:
        return PythonBackend(self.layout, mask, self._start, self._goal, self.tie_break, heap_slack)

    # ---- public state --------------------------------------------------------------------------
    @property
    def start(self) -> Cell:
        return self.layout.cell(self._start)

    @property
    def goal(self) -> Cell:
        return self.layout.cell(self._goal)

    @property
    def compactions(self) -> int:
        """How often the queue's heap was compacted (its stale entries dropped): a test statistic."""
        return self.backend.compactions

    @property
    def queue_size(self) -> int:
        """Vertices currently in the priority queue (stale heap entries are not counted)."""
        return self.backend.queue_size

    @property
    def km(self) -> float:
        """The key modifier k_m (in cost units)."""
        return self._km / self._scale

    def g(self, cell: Cell) -> float:
        return self.backend.value("g", self.layout.id(cell)) / self._scale

    def rhs(self, cell: Cell) -> float:
        return self.backend.value("rhs", self.layout.id(cell)) / self._scale

    def _public(self, key: tuple[float, float]) -> Key:
        return (key[0] / self._scale, key[1] / self._scale)

    def start_key(self) -> Key:
        s = self._start
        m = min(self.backend.value("g", s), self.backend.value("rhs", s))
        return self._public((m + self.layout.h(s, s) + self._km, m))

    def top_key(self) -> Key:
        """Smallest key in the queue, ``(inf, inf)`` when it is empty."""
        top = self.backend.top()
        return self._public((top[0], top[1])) if top is not None else (INF, INF)

    @property
    def path_cost(self) -> float:
        """Cost of the current shortest path from start to goal; inf when there is none."""
        return self.backend.value("rhs", self._start) / self._scale if self._start != self._goal else 0.0

    @property
    def has_path(self) -> bool:
        return self.path_cost < INF

    def g_field(self) -> npt.NDArray[np.float64]:
        """g values as a ``[y, x]`` array (inf where never reached)."""
        return self.layout.crop(self.backend.field("g"))

    def rhs_field(self) -> npt.NDArray[np.float64]:
        return self.layout.crop(self.backend.field("rhs"))

    # ---- changes -------------------------------------------------------------------------------
    def set_blocked(self, cell: Cell, blocked: bool) -> bool:
        """Mark a cell blocked or traversable; returns whether that changed anything.

        Changes are applied by the next ``update()`` (the ScanGraph step of the paper).
        """
        if not self.layout.inside(cell):
            raise ValueError(f"cell {cell} is outside the grid")
        s = self.layout.id(cell)
        flags = self.backend.flags
        if bool(flags[s]) == blocked:
            return False
        flags[s] = 1 if blocked else 0
        self._pending.add(s)
        self.version += 1
        return True

    def set_many(self, cells: Iterable[Cell], blocked: bool) -> int:
        return sum(self.set_blocked(c, blocked) for c in cells)

    def move_start(self, cell: Cell) -> None:
        """The robot moved; keys are corrected lazily through km at the next update (D* Lite)."""
        if not self.layout.inside(cell):
            raise ValueError(f"start {cell} is outside the grid")
        s = self.layout.id(cell)
        if s != self._start:
            self._start = s
            self.version += 1
            self._settled = False

    def update(self) -> int:
        """Apply pending cell changes and replan; returns the expansions it took.

        Lines 21-29 of Fig. 40: if any edge cost changed, ``km += h(s_last, s_start)``, every vertex
        with a changed outgoing edge gets its rhs recomputed, then ComputeShortestPath. A blocked or
        freed cell changes the edges of itself and its 8 neighbours (with no corner cutting also the
        diagonals that pass its corner, whose ends are among those neighbours).

        Returns at once when nothing changed since the last search (no pending cell, same start): the
        search would stop before its first expansion.
        """
        if not self._pending and self._settled:
            return 0
        if self._pending:
            self._km += self.layout.h(self._last, self._start)
            self._last = self._start
            self.version += 1  # rhs values change even if no vertex is expanded
            pending = sorted(self._pending)
            self._pending.clear()
            self.backend.repair(pending, self._start, self._km)
        return self.compute_shortest_path()

    # ---- search --------------------------------------------------------------------------------
    def compute_shortest_path(self) -> int:
        """ComputeShortestPath of the optimized D* Lite; returns the number of expansions."""
        expanded = self.backend.compute(self._start, self._km)
        self.expansions += expanded
        self.last_expansions = expanded
        if expanded:
            self.version += 1
        self._settled = True
        return expanded

    # ---- moving along the plan -----------------------------------------------------------------
    def best_successors(self, cell: Cell | None = None) -> list[tuple[Heading, Cell, float]]:
        """All legal successors of ``cell`` (default: the start) with c + g, in direction order."""
        s = self._start if cell is None else self.layout.id(cell)
        backend, scale, cell_of = self.backend, self._scale, self.layout.cell
        if backend.flags[s]:
            return []
        legal = legal_moves(self._moves, backend.flags, s)
        return [(d, cell_of(t), (cost + backend.value("g", t)) / scale) for d, t, cost in legal]

    def next_move(self, heading: Heading | None = None) -> tuple[Cell, Heading] | None:
        """The next cell and its direction on the current plan; None at the goal or with no path.

        This is argmin_{s' in Succ(start)} c(start, s') + g(s') (line 66 of Fig. 40), ties broken by
        ``tie_break.order(heading)``.
        """
        if self._start == self._goal or not self.has_path:
            return None
        found = self.backend.argmin(self._start, heading)
        if found is None:
            return None
        return self.layout.cell(found[0]), found[1]

    def path(self, heading: Heading | None = None, max_len: int | None = None) -> list[Cell]:
        """The greedy path start -> goal through the g-values (start included), at most ``max_len`` cells.

        Each step updates the heading used for tie-breaks, so the path is the one the robot would
        follow if nothing changed. Empty when there is no path.
        """
        if not self.has_path:
            return []
        limit = max_len if max_len is not None else self.width * self.height + 1
        ids = self.backend.path(self._start, self._goal, heading, limit)
        return [self.layout.cell(s) for s in ids]
