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
    """
    args = (hi_c, hi_n, lo_c, lo_n)
    if cst1(*args):
        return "CST1"
    if cst2(*args):
        return "CST2"
    if cst3(*args):
        return "CST3"
    if cst4(*args):
        return "CST4"
    if cst5(*args):
        return "CST5"
    if crowding(*args):
        return "crowding"
    return None


def crossing(hi_c: Cell, hi_n: Cell, lo_c: Cell, lo_n: Cell) -> bool:
    """Two diagonal moves through the same 2x2 square along opposite diagonals.

    Not one of the paper's types (its collision model is vertex-only, section 2.2), but point robots
    moving at the same speed meet in the middle of the square; mrd's validator counts it as a collision
    (this is its rule, ``mrd.validate.crossing``).
    """
    return validate.crossing(hi_c, hi_n, lo_c, lo_n)
