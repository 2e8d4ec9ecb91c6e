"""The reference D* Lite backend: Python lists and ``heapq`` (``PythonBackend``), the readable oracle the
compiled one (``mrd.dstar_fast.KernelBackend``) must match exactly.

g, rhs and the queue keys are flat Python lists indexed by id: in an interpreted loop a list index is
about three times faster than a numpy scalar index. Allocating them is one C-level fill (no per-vertex
Python work); a vertex is "initialised" (g = rhs = inf) by that fill and touched only when the search
reaches it, as the paper's note on lazy initialisation asks.
"""

from __future__ import annotations

import heapq
from collections.abc import Collection

import numpy as np
import numpy.typing as npt

from mrd.dstar_layout import INF, Layout, Which, legal_moves
from mrd.moves import Heading, TieBreak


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
        blocked, g = self._bl, self._g
        if blocked[s]:
            return INF
        best = INF
        for _d, off, cost, ca, cb in self._moves:  # legal_moves, inlined: this loop is the hot one
            t = s + off
            if blocked[t] or (ca and (blocked[s + ca] or blocked[s + cb])):
                continue
            v = cost + g[t]
            if v < best:
                best = v
        return best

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
                for _d, off, cost, ca, cb in moves:  # legal_moves, inlined (as in _succ_min)
                    s = u + off
                    if blocked[s] or (ca and (blocked[u + ca] or blocked[u + cb])):
                        continue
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
