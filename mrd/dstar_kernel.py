"""The compiled inner loops of D* Lite (numba), over the flat layout of ``mrd.dstar_lite``.

``mrd.dstar_fast.KernelBackend`` keeps its search state in numpy arrays and calls these functions;
``mrd.dstar_lite.PythonBackend`` is the readable reference they must match exactly: the same g and rhs
values, the same expansions in the same order, the same next moves and ties (``tests/test_dstar_kernel.py``).

The state travels packed in four int64 arrays, so every entry point takes a handful of parameters (and
numba's dispatcher stays on its fast path for plain arrays, which tuples of arrays leave):

* ``cells[C_*, id]``: per padded cell id its g, rhs, queued key (k1, k2), whether it is queued and
  whether it is blocked;
* ``moves[M_*, k]``: the move table (``mrd.moves.MoveTable``): id offset, integer cost, the two corner
  offsets (0 = none) and the direction of move k;
* ``heap[H_*, i]``: the binary heap of (k1, k2, id) with lazy deletion;
* ``state[S_*]``: goal and start ids, km, the padded row stride, the height, the heuristic mode
  (0 Manhattan, 1 Chebyshev, 2 octile), the straight and diagonal costs, then the heap size, the queue
  size, the compaction count and the heap size that triggers a compaction (at most the heap's capacity,
  so that a push always has room after one).

Costs are exact integers (as in the reference); "infinite" is ``INF``, far above any path cost, and sums
that involve it stay above it, so every comparison the reference makes with ``math.inf`` comes out the
same. The vertex expanded next is the smallest (k1, k2, id) among queued vertices whatever the heap's
internal order, so the kernel and the reference's ``heapq`` pop the same sequence.

Every function is compiled ``nogil=True``: they touch only integers and numpy arrays (no Python objects),
so other threads of the process (a worker's watchdog) run while a search does.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from mrd.kernel_cache import njit

INF = int(np.int64(1) << np.int64(62))
I64 = npt.NDArray[np.int64]

C_G, C_RHS, C_K1, C_K2, C_INQ, C_BLOCKED = range(6)
CELL_ROWS = 6
M_OFF, M_COST, M_CA, M_CB, M_DIR = range(5)
H_K1, H_K2, H_ID = range(3)
S_GOAL, S_START, S_KM, S_WP, S_HEIGHT, S_HMODE, S_SCALE, S_DIAG = range(8)
S_HEAP, S_QSIZE, S_COMPACTIONS, S_COMPACT_AT = range(8, 12)
STATE_SIZE = 12


@njit(nogil=True, inline="always")
def heuristic(a: int, b: int, hp: tuple[int, int, int, int]) -> int:
    """``hp = (wp, hmode, scale, diag)``: the distance of ``mrd.dstar_lite.Layout.h``."""
    wp, hmode, scale, diag = hp
    dx = abs(a % wp - b % wp)
    dy = abs(a // wp - b // wp)
    if hmode == 1:
        return dx if dx > dy else dy
    if hmode == 0:
        return dx + dy
    lo, hi = (dx, dy) if dx < dy else (dy, dx)
    return (hi - lo) * scale + lo * diag


@njit(nogil=True, inline="always")
def _hparams(state: I64) -> tuple[int, int, int, int]:
    return (state[S_WP], state[S_HMODE], state[S_SCALE], state[S_DIAG])


@njit(nogil=True, inline="always")
def legal(s: int, k: int, cells: I64, moves: I64) -> bool:
    """May a robot on ``s`` take move ``k`` (target free, corners free where the model requires it)?"""
    blocked = cells[C_BLOCKED]
    if blocked[s + moves[M_OFF, k]]:
        return False
    ca = moves[M_CA, k]
    return ca == 0 or not (blocked[s + ca] or blocked[s + moves[M_CB, k]])


@njit(nogil=True, inline="always")
def _less(heap: I64, i: int, j: int) -> bool:
    """Is heap entry i smaller than entry j, comparing (k1, k2, id)?"""
    a, b = heap[H_K1, i], heap[H_K1, j]
    if a != b:
        return bool(a < b)
    a, b = heap[H_K2, i], heap[H_K2, j]
    if a != b:
        return bool(a < b)
    return bool(heap[H_ID, i] < heap[H_ID, j])


@njit(nogil=True, inline="always")
def _swap(heap: I64, i: int, j: int) -> None:
    heap[H_K1, i], heap[H_K1, j] = heap[H_K1, j], heap[H_K1, i]
    heap[H_K2, i], heap[H_K2, j] = heap[H_K2, j], heap[H_K2, i]
    heap[H_ID, i], heap[H_ID, j] = heap[H_ID, j], heap[H_ID, i]


@njit(nogil=True, inline="always")
def _sift_down(heap: I64, n: int, i: int) -> None:
    while True:
        left = 2 * i + 1
        if left >= n:
            return
        m = left
        if left + 1 < n and _less(heap, left + 1, left):
            m = left + 1
        if _less(heap, m, i):
            _swap(heap, i, m)
            i = m
        else:
            return


@njit(nogil=True, inline="always")
def _valid(heap: I64, i: int, cells: I64) -> bool:
    """Is heap entry i live: its vertex queued with exactly this key?"""
    s = heap[H_ID, i]
    return bool(cells[C_INQ, s]) and cells[C_K1, s] == heap[H_K1, i] and cells[C_K2, s] == heap[H_K2, i]


@njit(nogil=True)
def _compact(heap: I64, cells: I64, state: I64) -> None:
    """Drop stale entries (and duplicates) and re-heapify: changes no pop order."""
    state[S_COMPACTIONS] += 1
    seen = np.zeros(cells.shape[1], dtype=np.uint8)
    j = 0
    for i in range(state[S_HEAP]):
        s = heap[H_ID, i]
        if _valid(heap, i, cells) and not seen[s]:
            seen[s] = 1
            for r in range(3):
                heap[r, j] = heap[r, i]
            j += 1
    state[S_HEAP] = j
    for i in range(j // 2 - 1, -1, -1):
        _sift_down(heap, j, i)


@njit(nogil=True, inline="always")
def push(s: int, k1: int, k2: int, cells: I64, heap: I64, state: I64) -> None:
    """Queue ``s`` with key (k1, k2), or give it that key (a stale entry stays in the heap)."""
    if not cells[C_INQ, s]:
        cells[C_INQ, s] = 1
        state[S_QSIZE] += 1
    elif cells[C_K1, s] == k1 and cells[C_K2, s] == k2:
        return
    cells[C_K1, s] = k1
    cells[C_K2, s] = k2
    if state[S_HEAP] >= state[S_COMPACT_AT]:
        _compact(heap, cells, state)
    i = state[S_HEAP]
    state[S_HEAP] = i + 1
    heap[H_K1, i], heap[H_K2, i], heap[H_ID, i] = k1, k2, s
    while i > 0:  # sift up
        p = (i - 1) // 2
        if _less(heap, i, p):
            _swap(heap, i, p)
            i = p
        else:
            break


@njit(nogil=True, inline="always")
def top(cells: I64, heap: I64, state: I64) -> bool:
    """Index 0 holds the smallest valid entry afterwards; returns False when the queue is empty."""
    while state[S_HEAP] > 0:
        if _valid(heap, 0, cells):
            return True
        n = state[S_HEAP] - 1  # pop the stale top
        state[S_HEAP] = n
        if n > 0:
            for r in range(3):
                heap[r, 0] = heap[r, n]
            _sift_down(heap, n, 0)
    return False


@njit(nogil=True, inline="always")
def _dequeue(s: int, cells: I64, state: I64) -> None:
    if cells[C_INQ, s]:
        cells[C_INQ, s] = 0
        state[S_QSIZE] -= 1


@njit(nogil=True, inline="always")
def update_vertex(s: int, cells: I64, heap: I64, state: I64, hp: tuple[int, int, int, int]) -> None:
    gs, r = cells[C_G, s], cells[C_RHS, s]
    if gs != r:
        m = gs if gs < r else r
        push(s, m + heuristic(state[S_START], s, hp) + state[S_KM], m, cells, heap, state)
    else:
        _dequeue(s, cells, state)


@njit(nogil=True, inline="always")
def succ_min(s: int, cells: I64, moves: I64) -> int:
    """min over legal successors s' of c(s, s') + g(s'): the right-hand side of eq. (2)."""
    if cells[C_BLOCKED, s]:
        return INF
    g = cells[C_G]
    best = INF
    for k in range(moves.shape[1]):
        t = s + moves[M_OFF, k]
        if not legal(s, k, cells, moves) or g[t] >= INF:
            continue
        val = moves[M_COST, k] + g[t]
        if val < best:
            best = val
    return best


@njit(nogil=True)
def repair(pending: I64, cells: I64, moves: I64, heap: I64, state: I64) -> None:
    """The rhs repair of ``DStarLite.update`` for the changed cells ``pending`` (km already bumped)."""
    goal, wp, height = state[S_GOAL], state[S_WP], state[S_HEIGHT]
    hp = _hparams(state)
    nb = moves.shape[1]
    cand = np.empty(pending.shape[0] * (nb + 1), dtype=np.int64)
    j = 0
    for s in pending:
        cand[j] = s
        j += 1
        for k in range(nb):
            cand[j] = s + moves[M_OFF, k]
            j += 1
    for u in np.unique(cand[:j]):
        row = u // wp
        col = u % wp
        if row == 0 or row == height + 1 or col == 0 or col == wp - 1:
            continue
        if u != goal:
            cells[C_RHS, u] = succ_min(u, cells, moves)
        update_vertex(u, cells, heap, state, hp)


@njit(nogil=True)
def compute_shortest_path(cells: I64, moves: I64, heap: I64, state: I64) -> int:
    """ComputeShortestPath of the optimized D* Lite (as ``PythonBackend.compute``)."""
    g, rhs, blocked = cells[C_G], cells[C_RHS], cells[C_BLOCKED]
    goal, start, km = state[S_GOAL], state[S_START], state[S_KM]
    hp = _hparams(state)
    expanded = 0
    while True:
        if not top(cells, heap, state):
            break
        gs, rs = g[start], rhs[start]
        ms = gs if gs < rs else rs
        k1, k2, u = heap[H_K1, 0], heap[H_K2, 0], heap[H_ID, 0]
        sk1 = ms + km if ms < INF else INF
        if not (k1 < sk1 or (k1 == sk1 and k2 < ms) or rs > gs):
            break
        gu, ru = g[u], rhs[u]
        mu = gu if gu < ru else ru
        n1 = mu + heuristic(start, u, hp) + km
        if k1 < n1 or (k1 == n1 and k2 < mu):
            push(u, n1, mu, cells, heap, state)
            continue
        expanded += 1
        overconsistent = gu > ru
        if overconsistent:
            g[u] = ru
            _dequeue(u, cells, state)
        else:
            g[u] = INF
        if not blocked[u]:  # only the goal can be blocked and overconsistent: it has no in-edges
            for k in range(moves.shape[1]):
                if not legal(u, k, cells, moves):
                    continue
                s = u + moves[M_OFF, k]
                if s != goal:
                    if overconsistent:
                        val = moves[M_COST, k] + ru
                        if val < rhs[s]:
                            rhs[s] = val
                    elif rhs[s] == moves[M_COST, k] + gu:
                        rhs[s] = succ_min(s, cells, moves)
                update_vertex(s, cells, heap, state, hp)
        if not overconsistent:
            update_vertex(u, cells, heap, state, hp)
    return expanded


@njit(nogil=True)
def argmin(s: int, cells: I64, moves: I64, order: I64) -> tuple[int, int]:
    """The successor of ``s`` minimising c + g, ties by ``order`` (directions); -1 when none."""
    g = cells[C_G]
    best = INF
    vals = np.full(8, INF, dtype=np.int64)
    tgt = np.full(8, -1, dtype=np.int64)
    for k in range(moves.shape[1]):
        t = s + moves[M_OFF, k]
        if not legal(s, k, cells, moves) or g[t] >= INF:
            continue
        val = moves[M_COST, k] + g[t]
        d = moves[M_DIR, k]
        vals[d] = val
        tgt[d] = t
        if val < best:
            best = val
    if best >= INF:
        return -1, -1
    for d in order:
        if tgt[d] >= 0 and vals[d] == best:
            return tgt[d], d
    return -1, -1


@njit(nogil=True)
def path(s: int, heading: int, limit: int, cells: I64, moves: I64, state: I64, orders: I64) -> I64:
    """Cell ids of the greedy path from ``s`` (included) towards the goal, at most ``limit`` of them;
    ``orders[h]`` is the tie-break order for heading h (row 8: no heading), the heading following the path."""
    goal = state[S_GOAL]
    out = np.empty(limit, dtype=np.int64)
    out[0] = s
    n = 1
    while s != goal and n < limit:
        t, d = argmin(s, cells, moves, orders[heading])
        if t < 0:
            break
        s, heading = t, d
        out[n] = s
        n += 1
    return out[:n]
