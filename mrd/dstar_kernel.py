"""The compiled inner loops of D* Lite (numba), over the flat layout of ``mrd.dstar_lite``.

``mrd.dstar_fast.KernelBackend`` keeps its search state in numpy arrays and calls these functions;
``mrd.dstar_lite.PythonBackend`` is the readable reference they must match exactly: the same g and rhs
values, the same expansions in the same order, the same next moves and ties (``tests/test_dstar_kernel.py``).

The arrays travel packed, so every entry point takes a handful of parameters:

* ``Graph``: the blocked flags per padded cell id and the move table (``mrd.moves.MoveTable``);
* ``Values``: g and rhs per cell id;
* ``Queue``: the binary heap of (k1, k2, id) with lazy deletion, each queued vertex's current key and
  the bookkeeping ``meta`` (see ``push``);
* ``params``: the search's integers, indexed by the ``P_*`` constants.

Costs are exact integers (as in the reference); "infinite" is ``INF``, far above any path cost, and sums
that involve it stay above it, so every comparison the reference makes with ``math.inf`` comes out the
same. The vertex expanded next is the smallest (k1, k2, id) among queued vertices whatever the heap's
internal order, so the kernel and the reference's ``heapq`` pop the same sequence.

Every function is compiled ``nogil=True``: they touch only integers and numpy arrays (no Python objects),
so other threads of the process (a worker's watchdog) run while a search does.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

INF = int(np.int64(1) << np.int64(62))
I64 = npt.NDArray[np.int64]
U8 = npt.NDArray[np.uint8]

P_GOAL, P_START, P_KM, P_WP, P_HEIGHT, P_HMODE, P_SCALE, P_DIAG = range(8)
"""Indices into ``params``: goal and start ids, km, padded row stride, height, heuristic mode (0
Manhattan, 1 Chebyshev, 2 octile), straight and diagonal integer costs."""
N_PARAMS = 8


class Graph(NamedTuple):
    blocked: U8
    offs: I64
    costs: I64
    ca: I64
    cb: I64
    dirs: I64


class Values(NamedTuple):
    g: I64
    rhs: I64


class Queue(NamedTuple):
    hk1: I64
    hk2: I64
    hs: I64
    meta: I64
    """[heap size, queue size, compactions, heap size that triggers a compaction (at most the heap's
    capacity, so that a push always has room after one)]."""
    qk1: I64
    qk2: I64
    inq: U8


@njit(cache=True, nogil=True, inline="always")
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


@njit(cache=True, nogil=True, inline="always")
def legal(s: int, k: int, gr: Graph) -> bool:
    """May a robot on ``s`` take move ``k`` of the table (target free, corners free where required)?"""
    blocked = gr.blocked
    if blocked[s + gr.offs[k]]:
        return False
    ca = gr.ca[k]
    return ca == 0 or not (blocked[s + ca] or blocked[s + gr.cb[k]])


@njit(cache=True, nogil=True, inline="always")
def _less(a1: int, a2: int, a3: int, b1: int, b2: int, b3: int) -> bool:
    if a1 != b1:
        return a1 < b1
    if a2 != b2:
        return a2 < b2
    return a3 < b3


@njit(cache=True, nogil=True, inline="always")
def _swap(q: Queue, i: int, j: int) -> None:
    hk1, hk2, hs = q.hk1, q.hk2, q.hs
    hk1[i], hk1[j] = hk1[j], hk1[i]
    hk2[i], hk2[j] = hk2[j], hk2[i]
    hs[i], hs[j] = hs[j], hs[i]


@njit(cache=True, nogil=True, inline="always")
def _sift_down(q: Queue, n: int, i: int) -> None:
    hk1, hk2, hs = q.hk1, q.hk2, q.hs
    while True:
        left = 2 * i + 1
        if left >= n:
            return
        m = left
        right = left + 1
        if right < n and _less(hk1[right], hk2[right], hs[right], hk1[left], hk2[left], hs[left]):
            m = right
        if _less(hk1[m], hk2[m], hs[m], hk1[i], hk2[i], hs[i]):
            _swap(q, i, m)
            i = m
        else:
            return


@njit(cache=True, nogil=True, inline="always")
def _heap_pop(q: Queue) -> None:
    meta = q.meta
    n = meta[0] - 1
    meta[0] = n
    if n > 0:
        q.hk1[0], q.hk2[0], q.hs[0] = q.hk1[n], q.hk2[n], q.hs[n]
        _sift_down(q, n, 0)


@njit(cache=True, nogil=True)
def _compact(q: Queue) -> None:
    """Drop stale entries (and duplicates) and re-heapify: changes no pop order."""
    hk1, hk2, hs, meta, qk1, qk2, inq = q
    meta[2] += 1
    n = meta[0]
    seen = np.zeros(inq.shape[0], dtype=np.uint8)
    j = 0
    for i in range(n):
        s = hs[i]
        if inq[s] and qk1[s] == hk1[i] and qk2[s] == hk2[i] and not seen[s]:
            seen[s] = 1
            hk1[j], hk2[j], hs[j] = hk1[i], hk2[i], s
            j += 1
    meta[0] = j
    for i in range(j // 2 - 1, -1, -1):
        _sift_down(q, j, i)


@njit(cache=True, nogil=True, inline="always")
def push(s: int, k1: int, k2: int, q: Queue) -> None:
    """Queue ``s`` with key (k1, k2), or give it that key (a stale entry stays in the heap)."""
    hk1, hk2, hs, meta, qk1, qk2, inq = q
    if not inq[s]:
        inq[s] = 1
        meta[1] += 1
    elif qk1[s] == k1 and qk2[s] == k2:
        return
    qk1[s] = k1
    qk2[s] = k2
    if meta[0] >= meta[3]:
        _compact(q)
    i = meta[0]
    meta[0] = i + 1
    hk1[i], hk2[i], hs[i] = k1, k2, s
    while i > 0:  # sift up
        p = (i - 1) // 2
        if _less(hk1[i], hk2[i], hs[i], hk1[p], hk2[p], hs[p]):
            _swap(q, i, p)
            i = p
        else:
            break


@njit(cache=True, nogil=True, inline="always")
def top(q: Queue) -> bool:
    """Index 0 holds the smallest valid entry afterwards; returns False when the queue is empty."""
    hk1, hk2, hs, meta, qk1, qk2, inq = q
    while meta[0] > 0:
        s = hs[0]
        if inq[s] and qk1[s] == hk1[0] and qk2[s] == hk2[0]:
            return True
        _heap_pop(q)
    return False


@njit(cache=True, nogil=True, inline="always")
def update_vertex(s: int, v: Values, start: int, km: int, hp: tuple[int, int, int, int], q: Queue) -> None:
    gs, r = v.g[s], v.rhs[s]
    if gs != r:
        m = gs if gs < r else r
        push(s, m + heuristic(start, s, hp) + km, m, q)
    elif q.inq[s]:
        q.inq[s] = 0
        q.meta[1] -= 1


@njit(cache=True, nogil=True, inline="always")
def succ_min(s: int, g: I64, gr: Graph) -> int:
    """min over legal successors s' of c(s, s') + g(s'): the right-hand side of eq. (2)."""
    if gr.blocked[s]:
        return INF
    best = INF
    for k in range(gr.offs.shape[0]):
        t = s + gr.offs[k]
        if not legal(s, k, gr) or g[t] >= INF:
            continue
        val = gr.costs[k] + g[t]
        if val < best:
            best = val
    return best


@njit(cache=True, nogil=True, inline="always")
def _hparams(params: I64) -> tuple[int, int, int, int]:
    return (params[P_WP], params[P_HMODE], params[P_SCALE], params[P_DIAG])


@njit(cache=True, nogil=True)
def repair(pending: I64, v: Values, gr: Graph, q: Queue, params: I64) -> None:
    """The rhs repair of ``DStarLite.update`` for the changed cells ``pending`` (km already bumped)."""
    goal, start, km = params[P_GOAL], params[P_START], params[P_KM]
    wp, height = params[P_WP], params[P_HEIGHT]
    hp = _hparams(params)
    nb = gr.offs.shape[0]
    cand = np.empty(pending.shape[0] * (nb + 1), dtype=np.int64)
    j = 0
    for s in pending:
        cand[j] = s
        j += 1
        for k in range(nb):
            cand[j] = s + gr.offs[k]
            j += 1
    for u in np.unique(cand[:j]):
        row = u // wp
        col = u % wp
        if row == 0 or row == height + 1 or col == 0 or col == wp - 1:
            continue
        if u != goal:
            v.rhs[u] = succ_min(u, v.g, gr)
        update_vertex(u, v, start, km, hp, q)


@njit(cache=True, nogil=True)
def compute_shortest_path(v: Values, gr: Graph, q: Queue, params: I64) -> int:
    """ComputeShortestPath of the optimized D* Lite (as ``PythonBackend.compute``)."""
    g, rhs, blocked, offs, costs = v.g, v.rhs, gr.blocked, gr.offs, gr.costs
    goal, start, km = params[P_GOAL], params[P_START], params[P_KM]
    hp = _hparams(params)
    expanded = 0
    nb = offs.shape[0]
    while True:
        if not top(q):
            break
        gs, rs = g[start], rhs[start]
        ms = gs if gs < rs else rs
        k1, k2, u = q.hk1[0], q.hk2[0], q.hs[0]
        sk1 = ms + km if ms < INF else INF
        if not (k1 < sk1 or (k1 == sk1 and k2 < ms) or rs > gs):
            break
        gu, ru = g[u], rhs[u]
        mu = gu if gu < ru else ru
        n1 = mu + heuristic(start, u, hp) + km
        if k1 < n1 or (k1 == n1 and k2 < mu):
            push(u, n1, mu, q)
            continue
        expanded += 1
        overconsistent = gu > ru
        if overconsistent:
            g[u] = ru
            if q.inq[u]:
                q.inq[u] = 0
                q.meta[1] -= 1
        else:
            g[u] = INF
        if not blocked[u]:  # only the goal can be blocked and overconsistent: it has no in-edges
            for k in range(nb):
                if not legal(u, k, gr):
                    continue
                s = u + offs[k]
                if s != goal:
                    if overconsistent:
                        val = costs[k] + ru
                        if val < rhs[s]:
                            rhs[s] = val
                    elif rhs[s] == costs[k] + gu:
                        rhs[s] = succ_min(s, g, gr)
                update_vertex(s, v, start, km, hp, q)
        if not overconsistent:
            update_vertex(u, v, start, km, hp, q)
    return expanded


@njit(cache=True, nogil=True)
def argmin(s: int, g: I64, gr: Graph, order: I64) -> tuple[int, int]:
    """The successor of ``s`` minimising c + g, ties by ``order`` (directions); -1 when none."""
    best = INF
    vals = np.full(8, INF, dtype=np.int64)
    tgt = np.full(8, -1, dtype=np.int64)
    for k in range(gr.offs.shape[0]):
        t = s + gr.offs[k]
        if not legal(s, k, gr) or g[t] >= INF:
            continue
        val = gr.costs[k] + g[t]
        vals[gr.dirs[k]] = val
        tgt[gr.dirs[k]] = t
        if val < best:
            best = val
    if best >= INF:
        return -1, -1
    for d in order:
        if tgt[d] >= 0 and vals[d] == best:
            return tgt[d], d
    return -1, -1


@njit(cache=True, nogil=True)
def path(s: int, heading: int, limit: int, g: I64, gr: Graph, params: I64, orders: I64) -> I64:
    """Cell ids of the greedy path from ``s`` (included) towards the goal, at most ``limit`` of them;
    ``orders[h]`` is the tie-break order for heading h (row 8: no heading), the heading following the path."""
    goal = params[P_GOAL]
    out = np.empty(limit, dtype=np.int64)
    out[0] = s
    n = 1
    while s != goal and n < limit:
        t, d = argmin(s, g, gr, orders[heading])
        if t < 0:
            break
        s, heading = t, d
        out[n] = s
        n += 1
    return out[:n]
