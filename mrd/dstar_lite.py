"""D* Lite, optimized version (Koenig & Likhachev 2002, Fig. 4; 2005 journal version).

One instance is one robot's search: it owns its g and rhs values, its priority queue, its key modifier
``km`` and its own view of which cells are blocked (the robot's belief plus any AUVs). Nothing here is
shared between robots, so robots can never corrupt each other's search state.

The search runs backwards from the goal, so g(s) is the cost from s to the goal and the robot moves to
argmin over successors s' of c(start, s') + g(s').

One layout, two backends. ``DStarLite`` is the façade every caller uses: it owns the ``Layout`` (the
geometry and the move table), the start, ``km``, the pending cell changes and the bookkeeping, and hands
the search itself to a ``DStarBackend`` (the protocol, in ``mrd.dstar_layout``): the readable reference
``mrd.dstar_python.PythonBackend``, or ``mrd.dstar_fast.KernelBackend``, the same loops compiled with
numba. ``make_dstar`` (``mrd.dstar_fast``) is the one factory robots and ``mrd path`` use.

Layout (``mrd.dstar_layout``): cells are integer ids on a grid padded with a permanently blocked one-cell
border, ``id = (y+1)*(W+2) + (x+1)``, so neighbour lookups need no bounds checks. ``g_field()`` and
``rhs_field()`` return numpy arrays for recording.

"No path" is ``rhs(start) == inf`` after ``compute_shortest_path()``. With the optimized loop exit
(``TopKey < key(start) or rhs(start) > g(start)``), g(start) may stay infinite while rhs(start) is
finite and correct, so g(start) must not be used for that test.

Costs are exact integers internally (``OCTILE_SCALE``), so "equally good" is exact equality. Ties among
equally good successors are broken by a pluggable ``TieBreak``
(``mrd.moves``): the first direction in its order for the given heading wins.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from mrd.dstar_layout import HEAP_SLACK, INF, DStarBackend, Key, Layout, legal_moves
from mrd.dstar_python import PythonBackend
from mrd.grid import Cell
from mrd.moves import FixedOrder, Heading, MoveModel, TieBreak

__all__ = ["HEAP_SLACK", "INF", "DStarBackend", "DStarLite", "Key", "Layout", "PythonBackend"]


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
        self._wp = self.layout.wp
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
        x, y = cell
        if not (0 <= x < self.width and 0 <= y < self.height):  # Layout.inside and Layout.id, inlined
            raise ValueError(f"cell {cell} is outside the grid")
        s = (y + 1) * self._wp + x + 1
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
