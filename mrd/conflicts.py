"""The paper's conflict scenarios between a higher-priority robot Ri and a lower-priority robot Rj
(section 3.1), decided from current cells p_c and next cells p_{c+1} only.

The checks are tried in the order of Fig. 40, lines 36-43 (an else-if chain), so a pair is in at most
one of them; the adjacency rule (line 44) is separate and may hold as well.
"""

from __future__ import annotations

from mrd import validate
from mrd.events import ConflictKind
from mrd.grid import Cell


def adjacent(a: Cell, b: Cell) -> bool:
    """8-neighbours, distinct cells."""
    return a != b and abs(a[0] - b[0]) <= 1 and abs(a[1] - b[1]) <= 1


def diagonal(frm: Cell, to: Cell) -> bool:
    return frm[0] != to[0] and frm[1] != to[1]


def cst1(hi_c: Cell, hi_n: Cell, lo_c: Cell, lo_n: Cell) -> bool:
    """Both move diagonally into the same cell (Fig. 4)."""
    return hi_n == lo_n and diagonal(hi_c, hi_n) and diagonal(lo_c, lo_n)


def cst2(hi_c: Cell, hi_n: Cell, lo_c: Cell, lo_n: Cell) -> bool:
    """Ri's next is Rj's current, and Rj's next is not Ri's current (Fig. 5)."""
    return hi_n == lo_c and hi_c != lo_n


def cst3(hi_c: Cell, hi_n: Cell, lo_c: Cell, lo_n: Cell) -> bool:
    """Rj's next is Ri's current (Figs. 6-13); includes the head-on swap."""
    return lo_n == hi_c


def cst4(hi_c: Cell, hi_n: Cell, lo_c: Cell, lo_n: Cell) -> bool:
    """Adjacent, and the same next cell (Figs. 14-21)."""
    return adjacent(hi_c, lo_c) and hi_n == lo_n


def cst5(hi_c: Cell, hi_n: Cell, lo_c: Cell, lo_n: Cell) -> bool:
    """The same next cell, not adjacent, not CST1 (Figs. 22-29)."""
    return hi_n == lo_n and not adjacent(hi_c, lo_c) and not cst1(hi_c, hi_n, lo_c, lo_n)


def crowding(hi_c: Cell, hi_n: Cell, lo_c: Cell, lo_n: Cell) -> bool:
    """Next cells adjacent (Fig. 38, handled with AUVT3)."""
    return adjacent(hi_n, lo_n)


def classify(hi_c: Cell, hi_n: Cell, lo_c: Cell, lo_n: Cell) -> ConflictKind | None:
    """The first of CST1, CST2, CST3, CST4, CST5, crowding that holds, in Fig. 40's order.

    A robot that does not move this step has next == current.

    The chain of the functions above, unrolled (MR-D* Lite asks it for every near pair, several times per
    step): CST1, CST4 and CST5 need the same next cell, so they are tried in that branch only.
    tests/test_conflicts.py holds it against the chain on every configuration of a small box.
    """
    if hi_n == lo_n:
        if hi_c[0] != hi_n[0] and hi_c[1] != hi_n[1] and lo_c[0] != lo_n[0] and lo_c[1] != lo_n[1]:
            return "CST1"
        if hi_n == lo_c and hi_c != lo_n:
            return "CST2"
        if lo_n == hi_c:
            return "CST3"
        return "CST4" if adjacent(hi_c, lo_c) else "CST5"
    if hi_n == lo_c and hi_c != lo_n:
        return "CST2"
    if lo_n == hi_c:
        return "CST3"
    return "crowding" if adjacent(hi_n, lo_n) else None


def crossing(hi_c: Cell, hi_n: Cell, lo_c: Cell, lo_n: Cell) -> bool:
    """Two diagonal moves through the same 2x2 square along opposite diagonals.

    Not one of the paper's types (its collision model is vertex-only, section 2.2), but point robots
    moving at the same speed meet in the middle of the square; mrd's validator counts it as a collision
    (this is its rule, ``mrd.validate.crossing``).
    """
    return validate.crossing(hi_c, hi_n, lo_c, lo_n)


def collides(moves: list[tuple[Cell, Cell]]) -> bool:
    """Whether ``mrd.validate.step_collisions(moves)`` finds any pair, without listing them: the cheap
    test MR-D* Lite's guard runs over every robot each step (collisions are rare; the pairs, in order,
    are asked of ``step_collisions`` only when there is one).

    Each rule has a witness seen here, and each witness is a collision: a vertex collision is a repeated
    target; a swap is a move whose reverse is also a move; two diagonal moves through one 2x2 square
    cross (opposite diagonals), swap or share a target (one diagonal). tests/test_conflicts.py holds it
    against ``step_collisions``.
    """
    targets = {v for _u, v in moves}
    if len(targets) != len(moves):
        return True
    edges = {(u, v) for u, v in moves if u != v}
    squares: set[Cell] = set()
    for u, v in edges:
        if (v, u) in edges:
            return True
        if u[0] != v[0] and u[1] != v[1]:
            sq = (min(u[0], v[0]), min(u[1], v[1]))
            if sq in squares:
                return True
            squares.add(sq)
    return False
