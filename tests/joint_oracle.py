"""An exact oracle for small multi-robot instances: breadth-first search over joint states.

Written from the validator's rules (docs/validator.md) and sharing no code with the planners: a joint
move is legal when each robot stays or makes one move of the move model (no corner cutting round an
obstacle unless allowed), no two robots end on one cell, none swap, and no two cross the diagonals of one
2x2 square. Moving into a cell that another robot leaves is legal. Exponential: for 2-3 robots on maps
of at most 5x5.
"""

from __future__ import annotations

from collections import deque
from itertools import product

import numpy as np

Cell = tuple[int, int]
STRAIGHT = ((0, -1), (1, 0), (0, 1), (-1, 0))
DIAGONAL = ((1, -1), (1, 1), (-1, 1), (-1, -1))


def _moves(blocked: np.ndarray, c: Cell, corner_cutting: bool, connectivity: int) -> list[Cell]:
    h, w = blocked.shape
    x, y = c
    out = [c]
    for dx, dy in STRAIGHT + (DIAGONAL if connectivity == 8 else ()):
        nx, ny = x + dx, y + dy
        if not (0 <= nx < w and 0 <= ny < h) or blocked[ny, nx]:
            continue
        if dx and dy and not corner_cutting and (blocked[y, nx] or blocked[ny, x]):
            continue
        out.append((nx, ny))
    return out


def _legal(frm: tuple[Cell, ...], to: tuple[Cell, ...]) -> bool:
    if len(set(to)) < len(to):
        return False
    for a in range(len(frm)):
        for b in range(a + 1, len(frm)):
            if frm[a] == to[b] and frm[b] == to[a]:
                return False  # swap
            (ax, ay), (bx, by) = frm[a], frm[b]
            (cx, cy), (dx, dy) = to[a], to[b]
            both_diagonal = ax != cx and ay != cy and bx != dx and by != dy
            # crossing: b runs along the other diagonal of a's 2x2 square
            if both_diagonal and {frm[b], to[b]} == {(ax, cy), (cx, ay)}:
                return False
    return True


def shortest_makespan(
    blocked: np.ndarray,
    starts: tuple[Cell, ...],
    goals: tuple[Cell, ...],
    corner_cutting: bool = False,
    connectivity: int = 8,
    limit: int = 10**6,
) -> int | None:
    """Fewest synchronous steps that bring every robot to its goal; None if no joint plan exists.

    Raises ``RuntimeError`` if more than ``limit`` joint states would be visited."""
    if len(set(starts)) < len(starts) or len(set(goals)) < len(goals):
        return None
    moves = {}
    seen = {starts: 0}
    queue = deque([starts])
    while queue:
        q = queue.popleft()
        if q == goals:
            return seen[q]
        for c in q:
            if c not in moves:
                moves[c] = _moves(blocked, c, corner_cutting, connectivity)
        for nq in product(*(moves[c] for c in q)):
            if nq in seen or not _legal(q, nq):
                continue
            seen[nq] = seen[q] + 1
            if len(seen) > limit:
                raise RuntimeError("joint state space too large for the oracle")
            queue.append(nq)
    return None
