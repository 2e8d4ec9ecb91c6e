"""Breadth-first move counts to one goal over a neighbour list: LaCAM's distance tables
(``mrd.lacam.JointGraph.distances``), compiled with numba when the kernel is in use, with a plain Python
reference (``distances_reference``) that the compiled loop must match (tests/test_dstar_kernel.py).

``DistTable`` is the lazy form the joint planner uses (as Kei18/pypibt's distance table): a breadth-first
search from the goal that runs only as far as the cells asked for so far, paused and resumed, so a robot
whose escape is local never pays for the whole map. It gives exactly ``distances``' numbers (the same
search in the same order, stopped earlier; tests/test_joint_tables.py checks it against the eager one).

The neighbour list is CSR: cell ``s``'s neighbours are ``idx[ptr[s]:ptr[s + 1]]``. Moves are symmetric,
so a search from the goal gives the distance to it; ``unreachable`` marks cells with no way there.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from mrd.dstar_fast import kernel_available

I64 = npt.NDArray[np.int64]


def _bfs(goal: int, ptr: I64, idx: I64, unreachable: int) -> I64:
    n = ptr.shape[0] - 1
    dist = np.full(n, unreachable, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    dist[goal] = 0
    queue[0] = goal
    head, tail = 0, 1
    while head < tail:
        s = queue[head]
        head += 1
        ds = dist[s] + 1
        for j in range(ptr[s], ptr[s + 1]):
            t = idx[j]
            if dist[t] == unreachable:
                dist[t] = ds
                queue[tail] = t
                tail += 1
    return dist


@functools.cache
def compiled_bfs() -> Callable[[int, I64, I64, int], I64]:
    """The compiled breadth-first search (numpy arrays in and out), compiled on first use (numba is imported
    then, not with this module; cached as ``mrd.kernel_cache`` decides); the plain loop without numba."""
    try:  # numba is a dependency; a platform without it runs the reference
        from mrd.kernel_cache import njit

        compiled: Callable[[int, I64, I64, int], I64] = njit(nogil=True)(_bfs)
    except ImportError:  # pragma: no cover - exercised only where numba is missing
        return _bfs
    return compiled


I32 = npt.NDArray[np.int32]


def _bfs_until(target: int, ptr: I64, idx: I64, dist: I32, queue: I32, ends: I64) -> int:
    """Resume the search whose state is ``dist`` (-1: not reached yet), ``queue`` and ``ends`` (queue head,
    tail) until ``target`` is reached or the queue is empty; ``target``'s distance (-1: unreachable)."""
    head, tail = ends[0], ends[1]
    while dist[target] < 0 and head < tail:
        s = queue[head]
        head += 1
        ds = dist[s] + 1
        for j in range(ptr[s], ptr[s + 1]):
            t = idx[j]
            if dist[t] < 0:
                dist[t] = ds
                queue[tail] = t
                tail += 1
    ends[0], ends[1] = head, tail
    return int(dist[target])


@functools.cache
def compiled_bfs_until() -> Callable[[int, I64, I64, I32, I32, I64], int]:
    """The compiled resumable search behind ``DistTable``, compiled on first use like ``compiled_bfs``."""
    try:  # numba is a dependency; a platform without it runs the reference
        from mrd.kernel_cache import njit

        compiled: Callable[[int, I64, I64, I32, I32, I64], int] = njit(nogil=True)(_bfs_until)
    except ImportError:  # pragma: no cover - exercised only where numba is missing
        return _bfs_until
    return compiled


def distances(
    goal: int, neighbours: Sequence[Sequence[int]], unreachable: int, csr: Callable[[], tuple[I64, I64]]
) -> list[int]:
    """Moves to ``goal`` from every cell: the compiled search over ``csr()`` (the same lists as CSR
    arrays, built only when needed) when the kernel is in use, else ``distances_reference``
    (``MRD_KERNEL=python`` switches both D* Lite and this)."""
    if kernel_available():
        ptr, idx = csr()
        dist: list[int] = compiled_bfs()(goal, ptr, idx, unreachable).tolist()
        return dist
    return distances_reference(goal, neighbours, unreachable)


def distances_reference(goal: int, neighbours: Sequence[Sequence[int]], unreachable: int) -> list[int]:
    """``distances`` in plain Python over per-cell neighbour lists (the oracle of the compiled one)."""
    dist = [unreachable] * len(neighbours)
    dist[goal] = 0
    queue = deque([goal])
    while queue:
        s = queue.popleft()
        ds = dist[s] + 1
        for t in neighbours[s]:
            if dist[t] == unreachable:
                dist[t] = ds
                queue.append(t)
    return dist


class DistTable(dict[int, int]):
    """Moves to ``goal`` from a cell, ``table[cell]``: a lazy ``distances`` (see the module docstring).

    A ``dict`` of the cells asked for so far; a cell not in it resumes the breadth-first search from the
    goal until that cell is reached (or the search has met every cell it can: ``unreachable``). The
    search is the compiled ``bfs_until`` when the kernel is in use, else the same loop over Python lists
    (``MRD_KERNEL=python``); both give ``distances``' numbers. The neighbour lists are the CSR arrays
    ``ptr``, ``idx`` (cell ``s``'s neighbours are ``idx[ptr[s]:ptr[s + 1]]``); a closed goal (not
    ``goal_open``) reaches nothing."""

    def __init__(self, goal: int, ptr: I64, idx: I64, unreachable: int, goal_open: bool = True) -> None:
        super().__init__()
        n = ptr.shape[0] - 1
        self.goal = goal
        self.unreachable = unreachable
        self._csr = (ptr, idx)
        self._ends = np.zeros(2, dtype=np.int64)
        """Queue head (cells expanded so far) and tail."""
        self._lists: tuple[list[int], list[int], list[int], list[int]] | None = None
        if kernel_available():
            self._dist = np.full(n, -1, dtype=np.int32)
            self._queue = np.empty(n, dtype=np.int32)
            if goal_open:
                self._dist[goal] = 0
                self._queue[0] = goal
                self._ends[1] = 1
        else:
            self._lists = (ptr.tolist(), idx.tolist(), [-1] * n, [])
            if goal_open:
                self._lists[2][goal] = 0
                self._lists[3].append(goal)
                self._ends[1] = 1

    @property
    def expanded(self) -> int:
        """Cells the search has expanded so far (each at most once)."""
        return int(self._ends[0])

    def __missing__(self, cell: int) -> int:
        if self._lists is None:
            ptr, idx = self._csr
            d = compiled_bfs_until()(cell, ptr, idx, self._dist, self._queue, self._ends)
        else:
            d = _resume_reference(cell, *self._lists, self._ends)
        value = self.unreachable if d < 0 else int(d)
        self[cell] = value
        return value


def _resume_reference(
    target: int, ptr: list[int], idx: list[int], dist: list[int], queue: list[int], ends: I64
) -> int:
    """``_bfs_until`` over Python lists (``MRD_KERNEL=python``); ``queue`` keeps every cell queued."""
    head = int(ends[0])
    while dist[target] < 0 and head < len(queue):
        s = queue[head]
        head += 1
        ds = dist[s] + 1
        for t in idx[ptr[s] : ptr[s + 1]]:
            if dist[t] < 0:
                dist[t] = ds
                queue.append(t)
    ends[0], ends[1] = head, len(queue)
    return dist[target]
