"""The breadth-first path search of ``mrd.escape_plans.sequential_plan``: compiled with numba when the
kernel is in use (``path_search``), with the plain Python search as its reference (``path_search_reference``,
which the compiled one must match: tests/test_escape_bfs.py).

A search from ``src`` over the CSR neighbour list (cell ``s``'s neighbours are ``idx[ptr[s]:ptr[s + 1]]``,
in direction order), never entering a ``blocked`` cell (``src`` itself is expanded even when blocked),
stops at the first cell it takes off the queue that is ``goal`` or, with ``avoid``, that is not in
``avoid``. Each cell is reached first from the earliest expanded neighbour (queue order, then direction
order): the path is that chain of first discoveries. Both forms give the same path and the same work
(cells taken off the queue, the found one included).
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Callable, Mapping, Sequence, Set

import numpy as np
import numpy.typing as npt

from mrd.dstar_fast import kernel_available

I64 = npt.NDArray[np.int64]
U8 = npt.NDArray[np.uint8]


def path_search_reference(
    nbrs: Mapping[int, Sequence[int]], src: int, blocked: Set[int], goal: int, avoid: Set[int] | None
) -> tuple[list[int] | None, int]:
    """The search in plain Python over per-cell neighbour lists: (path or None, work)."""
    prev = {src: src}
    frontier = deque([src])
    work = 0
    while frontier:
        s = frontier.popleft()
        work += 1
        if s == goal if avoid is None else s not in avoid:
            path = [s]
            while path[-1] != src:
                path.append(prev[path[-1]])
            return path[::-1], work
        for t in nbrs[s]:
            if t not in prev and t not in blocked:
                prev[t] = s
                frontier.append(t)
    return None, work


def _search(src: int, goal: int, ptr: I64, idx: I64, blocked: U8, avoid: U8, use_avoid: bool) -> I64:
    """The search over arrays: ``[work, path...]`` (just ``[work]`` when there is no path)."""
    n = ptr.shape[0] - 1
    prev = np.full(n, -1, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    prev[src] = src
    queue[0] = src
    head, tail = 0, 1
    found = -1
    while head < tail:
        s = queue[head]
        head += 1
        if (avoid[s] == 0) if use_avoid else (s == goal):
            found = s
            break
        for j in range(ptr[s], ptr[s + 1]):
            t = idx[j]
            if prev[t] < 0 and blocked[t] == 0:
                prev[t] = s
                queue[tail] = t
                tail += 1
    if found < 0:
        out = np.empty(1, dtype=np.int64)
        out[0] = head
        return out
    length = 1
    c = found
    while c != src:
        c = prev[c]
        length += 1
    out = np.empty(length + 1, dtype=np.int64)
    out[0] = head
    c = found
    for k in range(length, 0, -1):
        out[k] = c
        c = prev[c]
    return out


@functools.cache
def compiled_search() -> Callable[[int, int, I64, I64, U8, U8, bool], I64]:
    """``_search`` compiled on first use (cached as ``mrd.kernel_cache`` decides); the plain loop without
    numba."""
    try:  # numba is a dependency; a platform without it runs the reference
        from mrd.kernel_cache import njit

        compiled: Callable[[int, int, I64, I64, U8, U8, bool], I64] = njit(nogil=True)(_search)
    except ImportError:  # pragma: no cover - exercised only where numba is missing
        return _search
    return compiled


def _mask(cells: Set[int], n: int) -> U8:
    mask = np.zeros(n, dtype=np.uint8)
    if cells:
        mask[np.fromiter(cells, dtype=np.int64, count=len(cells))] = 1
    return mask


def path_search(
    ptr: I64, idx: I64, src: int, blocked: Set[int], goal: int, avoid: Set[int] | None
) -> tuple[list[int] | None, int]:
    """``path_search_reference`` compiled over the CSR arrays: the same (path or None, work)."""
    n = ptr.shape[0] - 1
    out = compiled_search()(
        src, goal, ptr, idx, _mask(blocked, n), _mask(avoid or set(), n), avoid is not None
    ).tolist()
    return (out[1:] or None), out[0]


def search(
    ptr: I64, idx: I64, nbrs: Mapping[int, Sequence[int]], src: int, blocked: Set[int], goal: int,
    avoid: Set[int] | None,
) -> tuple[list[int] | None, int]:  # fmt: skip
    """``path_search`` when the kernel is in use, else ``path_search_reference`` (``MRD_KERNEL=python``)."""
    if kernel_available():
        return path_search(ptr, idx, src, blocked, goal, avoid)
    return path_search_reference(nbrs, src, blocked, goal, avoid)
