"""Independent oracles for tests: a plain Dijkstra written from the move rules, sharing no code with
D* Lite."""

from __future__ import annotations

import heapq
import math

import numpy as np


def dijkstra_cost(
    blocked: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    cost: str,
    corner_cutting: bool,
    connectivity: int = 8,
) -> float:
    """Shortest path cost on a [y, x] obstacle mask; inf when unreachable."""
    h, w = blocked.shape
    diag = math.sqrt(2) if cost == "octile" else 1.0
    steps = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0)]
    if connectivity == 8:
        steps += [(1, 1, diag), (1, -1, diag), (-1, 1, diag), (-1, -1, diag)]

    def free(x: int, y: int) -> bool:
        return 0 <= x < w and 0 <= y < h and not blocked[y, x]

    if not free(*start) or not free(*goal):
        return math.inf
    dist = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, (x, y) = heapq.heappop(heap)
        if (x, y) == goal:
            return d
        if d > dist[(x, y)]:
            continue
        for dx, dy, c in steps:
            nx, ny = x + dx, y + dy
            if not free(nx, ny):
                continue
            if dx and dy and not corner_cutting and not (free(x + dx, y) and free(x, y + dy)):
                continue
            nd = d + c
            if nd < dist.get((nx, ny), math.inf):
                dist[(nx, ny)] = nd
                heapq.heappush(heap, (nd, (nx, ny)))
    return math.inf


def distances_to(blocked: np.ndarray, goal: tuple[int, int], cost: str, corner_cutting: bool) -> dict:
    """Cost from every reachable cell to ``goal`` (8-connected moves are symmetric, so search from it)."""
    h, w = blocked.shape
    return {
        (x, y): d
        for y in range(h)
        for x in range(w)
        if (d := dijkstra_cost(blocked, goal, (x, y), cost, corner_cutting)) < math.inf
    }
