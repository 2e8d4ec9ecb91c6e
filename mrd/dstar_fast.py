"""The compiled D* Lite backend (``KernelBackend``: numpy arrays, loops in ``mrd.dstar_kernel``, numba),
``FastDStarLite`` (the ``DStarLite`` façade on it) and ``make_dstar``, the one factory for a robot's search.
Same API, same results: the reference backend (``mrd.dstar_lite.PythonBackend``) stays the oracle.

``make_dstar`` picks the kernel unless numba cannot be imported or ``MRD_KERNEL=python`` is set (then the
reference runs). The kernel module (and numba with it) is imported by the first ``kernel_available()``, not
with this module, so importing the planners costs no numba. The first call in a process compiles the
kernel, or loads it from numba's on-disk cache in well under a second (``mrd.kernel_cache``: the package's
``__pycache__``, else a user cache folder, else none).
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Collection
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mrd import kernel_cache
from mrd.dstar_layout import DStarBackend, Layout, Which
from mrd.dstar_lite import DStarLite
from mrd.grid import Cell
from mrd.moves import Heading, MoveModel, TieBreak

if TYPE_CHECKING:
    from mrd import dstar_kernel as _k  # at run time: bound by _load_kernel, on first use

IntArray = npt.NDArray[np.int64]


def kernel_available() -> bool:
    """The compiled kernel is in use: not switched off (``MRD_KERNEL=python``) and numba imports."""
    return os.environ.get("MRD_KERNEL", "") != "python" and _load_kernel()


@functools.cache
def _load_kernel() -> bool:
    """Import ``mrd.dstar_kernel`` (numba; cached as ``mrd.kernel_cache`` decides) once; False: no numba."""
    global _k
    try:  # numba is a dependency; a platform without it still runs the reference
        from mrd import dstar_kernel as _k
    except ImportError:  # pragma: no cover - exercised only where numba is missing
        return False
    return True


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
    with kernel_cache.first_use():  # a cold cache: the note, and one compiling process at a time
        d = FastDStarLite(np.zeros((3, 3), dtype=bool), (0, 0), (2, 2))
        d.compute_shortest_path()
        d.next_move()
        d.path(max_len=4)
        d.move_start((1, 0))
        d.set_blocked((1, 1), True)
        d.update()


class KernelBackend:
    """The ``DStarBackend`` on four int64 arrays (``cells``, ``moves``, ``heap``, ``state``: see
    ``mrd.dstar_kernel``), its loops compiled.

    The heap is a fixed array: it is compacted when it holds 2 entries per cell plus the slack; the
    capacity leaves room for every live entry (at most one per cell) and one push after any compaction.
    """

    def __init__(
        self, layout: Layout, mask: npt.NDArray[np.bool_], start: int, goal: int, tie_break: TieBreak,
        heap_slack: int,
    ) -> None:  # fmt: skip
        if not _load_kernel():  # pragma: no cover
            raise RuntimeError("the compiled D* Lite kernel needs numba")
        self.layout, self.tie_break = layout, tie_break
        n = layout.size
        self.cells = np.zeros((_k.CELL_ROWS, n), dtype=np.int64)
        self.cells[[_k.C_G, _k.C_RHS]] = _k.INF
        self.cells[_k.C_BLOCKED] = np.frombuffer(layout.padded(mask), dtype=np.uint8)
        self.flags = self.cells[_k.C_BLOCKED]  # a view: the façade's set_blocked writes into the search
        self.moves = layout.move_array()
        compact_at = max(0, 2 * n + heap_slack)
        self.heap = np.zeros((3, max(compact_at, n + 1)), dtype=np.int64)
        self.state = np.zeros(_k.STATE_SIZE, dtype=np.int64)
        for index, value in ((_k.S_GOAL, goal), (_k.S_START, start), (_k.S_WP, layout.wp),
                             (_k.S_HEIGHT, layout.height), (_k.S_HMODE, layout.hmode),
                             (_k.S_SCALE, layout.scale), (_k.S_DIAG, layout.diag),
                             (_k.S_COMPACT_AT, compact_at)):  # fmt: skip
            self.state[index] = value
        self._orders: dict[Heading | None, IntArray] = {}
        self._order_table: IntArray | None = None  # rows: headings 0..7, then None (for the compiled path)
        self.cells[_k.C_RHS, goal] = 0
        _k.push(goal, layout.h(start, goal), 0, self.cells, self.heap, self.state)

    def arrays(self) -> tuple[IntArray, ...]:
        """Every array the search writes (a test saves and restores them)."""
        return (self.cells, self.heap, self.state)

    def _at(self, start: int, km: int) -> None:
        self.state[_k.S_START] = start
        self.state[_k.S_KM] = km

    # ---- protocol: state ------------------------------------------------------------------------
    @property
    def queue_size(self) -> int:
        return int(self.state[_k.S_QSIZE])

    @property
    def compactions(self) -> int:
        return int(self.state[_k.S_COMPACTIONS])

    def value(self, which: Which, s: int) -> float:
        v = int(self.cells[_k.C_G if which == "g" else _k.C_RHS, s])
        return math.inf if v >= _k.INF else v

    def field(self, which: Which) -> npt.NDArray[np.float64]:
        arr = self.cells[_k.C_G if which == "g" else _k.C_RHS]
        return np.where(arr >= _k.INF, np.inf, arr.astype(np.float64))

    def top(self) -> tuple[float, float, int] | None:
        if not _k.top(self.cells, self.heap, self.state):
            return None
        return (int(self.heap[_k.H_K1, 0]), int(self.heap[_k.H_K2, 0]), int(self.heap[_k.H_ID, 0]))

    # ---- protocol: search -----------------------------------------------------------------------
    def repair(self, pending: Collection[int], start: int, km: int) -> None:
        self._at(start, km)
        ids = np.fromiter(pending, dtype=np.int64, count=len(pending))
        _k.repair(ids, self.cells, self.moves, self.heap, self.state)

    def compute(self, start: int, km: int) -> int:
        self._at(start, km)
        return int(_k.compute_shortest_path(self.cells, self.moves, self.heap, self.state))

    def argmin(self, s: int, heading: Heading | None) -> tuple[int, Heading] | None:
        order = self._orders.get(heading)
        if order is None:
            order = np.asarray(list(self.tie_break.order(heading)), dtype=np.int64)
            self._orders[heading] = order
        t, d = _k.argmin(s, self.cells, self.moves, order)
        if t < 0:
            return None
        return int(t), int(d)

    def path(self, s: int, goal: int, heading: Heading | None, limit: int) -> list[int]:
        if self._order_table is None:
            rows = [list(self.tie_break.order(h)) for h in (*range(8), None)]
            self._order_table = np.asarray(rows, dtype=np.int64)
        h = 8 if heading is None else heading % 8
        ids = _k.path(s, h, limit, self.cells, self.moves, self.state, self._order_table)
        out: list[int] = ids.tolist()
        return out


class FastDStarLite(DStarLite):
    """``DStarLite`` on the compiled backend; every public method behaves identically."""

    def _make_backend(self, mask: npt.NDArray[np.bool_], heap_slack: int) -> DStarBackend:
        return KernelBackend(self.layout, mask, self._start, self._goal, self.tie_break, heap_slack)
