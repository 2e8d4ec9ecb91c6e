"""Breadth-first move counts to one goal over a neighbour list: LaCAM's distance tables
(``mrd.lacam.JointGraph.distances``), compiled with numba when the kernel is in use, with a plain Python
reference (``distances_reference``) that the compiled loop must match (tests/test_dstar_kernel.py).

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
