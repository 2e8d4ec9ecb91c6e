"""A tighter lower bound on an escape plan's length: the pair bound.

The solo bound (``mrd.escape_plans.lower_bound``, the longest solo distance of the group) ignores that
robots meet: two robots that must pass each other in a 1-wide corridor need one of them to back out into
a bay, and the solo bound is then far below every plan. ``pair_bound`` raises it with exact (or
budget-stopped, still valid) two-robot searches over the pairs whose shortest paths interfere.

**Why it is a lower bound.** Take any legal joint plan of the group of makespan ``T`` (every robot at its
goal at ``T``) on the group's ``JointGraph`` (static obstacles and the outsiders removed). Keep only robots
i and j: every move of each is still a stay or a graph edge, and every conflict rule of ``mrd.validate``
(vertex, swap, diagonal crossing) is a rule about two robots, so the pair's moves break none of them: the
restriction is a legal two-robot plan of makespan ``T``. Hence ``T >= OPT(i, j)``, the optimal two-robot
makespan, for every pair; and ``T >= d_i`` (solo distance). The search for ``OPT(i, j)`` is A* over the
pair's joint states with ``h = max(d_i(u), d_j(v))``: admissible (each robot needs its distance) and
consistent (one step changes each distance by at most one, so the maximum too). With a consistent
heuristic the ``f = g + h`` of the states A* pops never decreases and the goal is popped at
``f = OPT``; so when the search is stopped by its budget, the smallest ``f`` still open is a lower bound
on ``OPT(i, j)`` (every way to the goal runs through an open state, whose ``f`` cannot overestimate). If
the open list empties without the goal, the pair (so the group) has no plan: the solo bound is returned
and the planner's own search reports it.

The value is the maximum of the solo bound and the pair bounds found, so it never is below the solo
bound and never above the optimum (tests/test_escape_bounds.py checks both against the exact joint
oracle, tests/joint_oracle.py). Deterministic: pairs in index order, A* ties by larger ``g`` then
insertion order.
"""

from __future__ import annotations

import heapq
from collections.abc import Mapping, Sequence

from mrd.lacam import UNREACHABLE, Config, JointGraph

Table = Mapping[int, int] | Sequence[int]
"""A robot's distance table: a list, or the lazy ``mrd.joint_bfs.DistTable`` (looked up, never iterated)."""

PAIR_WORK = 20_000
"""Pair states all of one bound's A* searches may expand together (about 0.1 s of CPU at most)."""
MAX_PAIRS = 64
"""Pairs whose shortest paths interfere that are searched at most (the first in index order)."""


def pair_bound(
    graph: JointGraph, starts: Config, goals: Config, dist: Sequence[Table], max_work: int = PAIR_WORK
) -> int:
    """The largest of the solo bound and, for each pair whose greedy walk along shortest paths
    collides, a lower bound on its optimal two-robot makespan (see the module docstring)."""
    n = len(starts)
    solo = [dist[i][starts[i]] for i in range(n)]
    bound = max(solo, default=0)
    if n < 2 or bound >= UNREACHABLE:
        return bound
    paths = [_descent(graph, dist[i], starts[i]) for i in range(n)]
    near: dict[int, set[int]] = {}  # cell -> robots whose path passes on or next to it
    for i, p in enumerate(paths):
        for c in p:
            for d in (c, *graph.neighbours[c]):
                near.setdefault(d, set()).add(i)
    candidates: set[tuple[int, int]] = set()  # a conflict needs the two paths within one move of each other:
    for j, p in enumerate(paths):  # a shared cell (vertex), or adjacent cells (swap, crossing diagonals)
        for c in p:
            candidates.update((min(i, j), max(i, j)) for i in near.get(c, ()) if i != j)
    work = 0
    tried = 0
    for i, j in sorted(candidates):
        if tried >= MAX_PAIRS or work >= max_work:
            break
        if not _walks_collide(paths[i], paths[j], graph.width):
            continue
        tried += 1
        value, used = _pair_astar(graph, (starts[i], starts[j]), (goals[i], goals[j]), (dist[i], dist[j]),
                                  max_work - work)  # fmt: skip
        work += used
        bound = max(bound, value)
    return bound


def _descent(graph: JointGraph, di: Table, start: int) -> list[int]:
    """A shortest path from ``start`` down the distance table (first neighbour in direction order)."""
    path = [start]
    s = start
    while di[s] > 0:
        s = next(t for t in graph.neighbours[s] if di[t] == di[s] - 1)
        path.append(s)
    return path


def _walks_collide(a: list[int], b: list[int], width: int) -> bool:
    """Do two robots walking their paths at once (each waiting at its end) break a conflict rule?"""
    steps = max(len(a), len(b))
    for t in range(steps):
        u, v = a[min(t, len(a) - 1)], b[min(t, len(b) - 1)]
        if u == v:
            return True
        if t + 1 < steps:
            u2, v2 = a[min(t + 1, len(a) - 1)], b[min(t + 1, len(b) - 1)]
            if not _legal(u, u2, v, v2, width):
                return True
    return False


def _legal(u: int, u2: int, v: int, v2: int, width: int) -> bool:
    """Robot a moving u -> u2 and robot b moving v -> v2 in one step: no vertex, swap or crossing."""
    if u2 == v2 or (u2 == v and v2 == u):
        return False
    yu, xu = divmod(u, width)
    yu2, xu2 = divmod(u2, width)
    if xu != xu2 and yu != yu2:  # a diagonal: b along the square's other one, either way, crosses it
        a, b = yu * width + xu2, yu2 * width + xu
        if (v, v2) in ((a, b), (b, a)):
            return False
    return True


def _pair_astar(
    graph: JointGraph,
    starts: tuple[int, int],
    goals: tuple[int, int],
    dist: tuple[Table, Table],
    max_work: int,
) -> tuple[int, int]:
    """(lower bound on the pair's optimal makespan, states expanded): exact when the goal is popped."""
    di, dj = dist
    nbrs = graph.neighbours
    width = graph.width
    start = starts
    g_of = {start: 0}
    h0 = max(di[start[0]], dj[start[1]])
    heap = [(h0, 0, 0, start)]
    counter = 1
    work = 0
    closed: set[tuple[int, int]] = set()
    while heap:
        f, neg_g, _k, s = heapq.heappop(heap)
        if s in closed:
            continue
        if s == goals:
            return f, work
        if work >= max_work:
            return f, work  # every way to the goal runs through an open state: f is a lower bound
        closed.add(s)
        work += 1
        g = -neg_g + 1
        u, v = s
        for u2 in (u, *nbrs[u]):
            hu = di[u2]
            for v2 in (v, *nbrs[v]):
                if not _legal(u, u2, v, v2, width):
                    continue
                t = (u2, v2)
                if t in closed or g_of.get(t, UNREACHABLE) <= g:
                    continue
                g_of[t] = g
                heapq.heappush(heap, (g + max(hu, dj[v2]), -g, counter, t))
                counter += 1
    return 0, work  # no two-robot plan: the group has none either (its own search says so)
