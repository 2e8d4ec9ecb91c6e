"""The compiled D* Lite backend (``KernelBackend``: numpy arrays, loops in ``mrd.dstar_kernel``, numba),
``FastDStarLite`` (the ``DStarLite`` façade on it) and ``make_dstar``, the one factory for a robot's search.
Same API, same results: the reference backend (``mrd.dstar_lite.PythonBackend``) stays the oracle.

``make_dstar`` picks the kernel unless numba cannot be imported or ``MRD_KERNEL=python`` is set (then the
reference runs). The first call in a process compiles the kernel, or loads it from numba's on-disk cache
(``__pycache__`` beside the module) in well under a second.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Collection

import numpy as np
import numpy.typing as npt

from mrd.dstar_lite import DStarBackend, DStarLite, Layout, Which
from mrd.grid import Cell
from mrd.moves import Heading, MoveModel, TieBreak

try:  # numba is a dependency; a platform without it still runs the reference
    from mrd import dstar_kernel as _k
except ImportError:  # pragma: no cover - exercised only where numba is missing
    _k = None  # type: ignore[assignment]

IntArray = npt.NDArray[np.int64]


def kernel_available() -> bool:
    return _k is not None and os.environ.get("MRD_KERNEL", "") != "python"


def make_dstar(
    blocked: npt.ArrayLike, start: Cell, goal: Cell, model: MoveModel | None = None,
    tie_break: TieBreak | None = None,
) -> DStarLite:  # fmt: skip
    """The fastest available D* Lite for one robot (see the module docstring)."""
    if kernel_available():
        warm_up()
        return FastDStarLite(blocked, start, goal, model, tie_break)
    return DStarLite(blocked, start, goal, model, tie_break)


@functools.cache
def warm_up() -> None:
    """Run every compiled entry point once per process, on a 3 x 3 grid, before any search is timed.

    The first call of each loads it from numba's on-disk cache (or compiles it on a fresh install): that
    used to be charged to the first robot's initial plan and to the first robot's first repair, whose
    recorded replan times were 4-7 ms against 20-100 us for every later one (and set the plot's scale).
    """
    d = FastDStarLite(np.zeros((3, 3), dtype=bool), (0, 0), (2, 2))
    d.compute_shortest_path()
    d.next_move()
    d.path(max_len=4)
    d.move_start((1, 0))
    d.set_blocked((1, 1), True)
    d.update()


class KernelBackend:
    """The ``DStarBackend`` on numpy arrays, its loops compiled (``mrd.dstar_kernel``).

    The heap is a fixed array: it is compacted when it holds 2 entries per cell plus the slack; the
    capacity leaves room for every live entry (at most one per cell) and one push after any compaction.
    """

    def __init__(
        self, layout: Layout, mask: npt.NDArray[np.bool_], start: int, goal: int, tie_break: TieBreak,
        heap_slack: int,
    ) -> None:  # fmt: skip
        if _k is None:  # pragma: no cover
            raise RuntimeError("the compiled D* Lite kernel needs numba")
        self.layout, self.tie_break = layout, tie_break
        n = layout.size
        table = layout.model.table(layout.wp)
        self.flags = np.frombuffer(layout.padded(mask), dtype=np.uint8).copy()
        self.graph = _k.Graph(
            self.flags, table.offsets, table.costs, table.corner_a, table.corner_b, table.dirs
        )
        self.values = _k.Values(np.full(n, _k.INF, dtype=np.int64), np.full(n, _k.INF, dtype=np.int64))
        compact_at = max(0, 2 * n + heap_slack)
        cap = max(compact_at, n + 1)
        self.queue = _k.Queue(
            hk1=np.zeros(cap, dtype=np.int64),
            hk2=np.zeros(cap, dtype=np.int64),
            hs=np.zeros(cap, dtype=np.int64),
            meta=np.array([0, 0, 0, compact_at], dtype=np.int64),  # see dstar_kernel.Queue
            qk1=np.zeros(n, dtype=np.int64),
            qk2=np.zeros(n, dtype=np.int64),
            inq=np.zeros(n, dtype=np.uint8),
        )
        self.params = np.zeros(_k.N_PARAMS, dtype=np.int64)
        for index, value in ((_k.P_GOAL, goal), (_k.P_START, start), (_k.P_WP, layout.wp),
                             (_k.P_HEIGHT, layout.height), (_k.P_HMODE, layout.hmode),
                             (_k.P_SCALE, layout.scale), (_k.P_DIAG, layout.diag)):  # fmt: skip
            self.params[index] = value
        self._orders: dict[Heading | None, IntArray] = {}
        self._order_table: IntArray | None = None  # rows: headings 0..7, then None (for the compiled path)
        self.values.rhs[goal] = 0
        _k.push(goal, layout.h(start, goal), 0, self.queue)

    def _at(self, start: int, km: int) -> None:
        self.params[_k.P_START] = start
        self.params[_k.P_KM] = km

    # ---- protocol: state ------------------------------------------------------------------------
    @property
    def queue_size(self) -> int:
        return int(self.queue.meta[1])

    @property
    def compactions(self) -> int:
        return int(self.queue.meta[2])

    def value(self, which: Which, s: int) -> float:
        v = int((self.values.g if which == "g" else self.values.rhs)[s])
        return math.inf if v >= _k.INF else v

    def field(self, which: Which) -> npt.NDArray[np.float64]:
        arr = self.values.g if which == "g" else self.values.rhs
        return np.where(arr >= _k.INF, np.inf, arr.astype(np.float64))

    def top(self) -> tuple[float, float, int] | None:
        q = self.queue
        if not _k.top(q):
            return None
        return (int(q.hk1[0]), int(q.hk2[0]), int(q.hs[0]))

    # ---- protocol: search -----------------------------------------------------------------------
    def repair(self, pending: Collection[int], start: int, km: int) -> None:
        self._at(start, km)
        ids = np.fromiter(pending, dtype=np.int64, count=len(pending))
        _k.repair(ids, self.values, self.graph, self.queue, self.params)

    def compute(self, start: int, km: int) -> int:
        self._at(start, km)
        return int(_k.compute_shortest_path(self.values, self.graph, self.queue, self.params))

    def argmin(self, s: int, heading: Heading | None) -> tuple[int, Heading] | None:
        order = self._orders.get(heading)
        if order is None:
            order = np.asarray(list(self.tie_break.order(heading)), dtype=np.int64)
            self._orders[heading] = order
        t, d = _k.argmin(s, self.values.g, self.graph, order)
        if t < 0:
            return None
        return int(t), int(d)

    def path(self, s: int, goal: int, heading: Heading | None, limit: int) -> list[int]:
        if self._order_table is None:
            rows = [list(self.tie_break.order(h)) for h in (*range(8), None)]
            self._order_table = np.asarray(rows, dtype=np.int64)
        h = 8 if heading is None else heading % 8
        ids = _k.path(s, h, limit, self.values.g, self.graph, self.params, self._order_table)
        out: list[int] = ids.tolist()
        return out


class FastDStarLite(DStarLite):
    """``DStarLite`` on the compiled backend; every public method behaves identically."""

    def _make_backend(self, mask: npt.NDArray[np.bool_], heap_slack: int) -> DStarBackend:
        return KernelBackend(self.layout, mask, self._start, self._goal, self.tie_break, heap_slack)
