"""Shorter escape plans: post-processing of a joint plan and a sequential fallback planner.

The escape layer (``mrd.escape``) takes LaCAM's joint plan (``mrd.lacam``) and runs it through
``refine`` before executing it; when LaCAM finds no plan, or one far above the lower bound, it also tries
``sequential_plan`` (one robot at a time) and keeps the shorter plan. Every function here maps a legal
plan to a legal plan (the rules of ``mrd.validate``: no vertex, swap or diagonal-crossing conflict, moves
along ``JointGraph`` edges or stays) that starts and ends in the same configurations, and is
deterministic. Design and tie-breaks: docs/decisions.md, "Escape from deadlocks".

* ``cut_cycles``: a configuration seen at t1 < t2: the steps t1+1..t2 are cut.
* ``shortcut_revisits``: a robot back on a cell it stood on, where no other robot stood in between,
  waits there instead (its other robots' moves are unchanged, so nothing new can collide).
* ``retime``: every robot keeps its sequence of cells and every cell the order in which robots use it;
  a robot moves as soon as its next cell is free (or being left, not towards it) and it is that cell's
  next user. The first unexecuted move of the original plan can always be made, so the result is never
  longer than the input; it removes waits.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from collections.abc import Mapping, Sequence

import numpy as np

from mrd import escape_bfs
from mrd.lacam import Config, JointGraph
from mrd.moves import MoveModel

Plan = list[Config]

REFINE_ROUNDS = 4
"""Rounds of cut_cycles -> shortcut_revisits -> retime while the plan gets shorter."""


def lower_bound(dist: Sequence[Mapping[int, int] | Sequence[int]], starts: Config) -> int:
    """The longest solo distance of the group (each robot's breadth-first distance under the same move
    rules, the group's outsiders standing still): no joint plan is shorter."""
    return max((dist[i][s] for i, s in enumerate(starts)), default=0)


def refine(plan: Plan, width: int) -> Plan:
    """``plan`` made shorter (never longer): see the module docstring."""
    best = cut_cycles(plan)
    for _ in range(REFINE_ROUNDS):
        nxt = cut_cycles(retime(shortcut_revisits(best), width))
        if len(nxt) >= len(best):
            break
        best = nxt
    return best


def cut_cycles(plan: Plan) -> Plan:
    """Drop every loop of the joint plan: when a configuration comes back, the steps in between go."""
    out: Plan = []
    index: dict[Config, int] = {}
    for q in plan:
        k = index.get(q)
        if k is None:
            index[q] = len(out)
            out.append(q)
            continue
        for r in out[k + 1 :]:
            del index[r]
        del out[k + 1 :]
    return out


def shortcut_revisits(plan: Plan) -> Plan:
    """A robot that comes back to a cell no other robot used in between waits there instead.

    Robot by robot in index order, times in increasing order; a robot's first stand on a cell takes the
    latest return that qualifies. Checked against the original occupancy, which is conservative."""
    if len(plan) < 3:
        return list(plan)
    n = len(plan[0])
    occ: dict[int, list[tuple[int, int]]] = {}  # cell -> (time, robot), by time
    for t, q in enumerate(plan):
        for i, c in enumerate(q):
            occ.setdefault(c, []).append((t, i))
    paths = [[q[i] for q in plan] for i in range(n)]
    for i in range(n):
        p = paths[i]
        mine: dict[int, list[int]] = {}
        for t, c in enumerate(p):
            mine.setdefault(c, []).append(t)
        t1 = 0
        last = len(p) - 1
        while t1 < last:
            c = p[t1]
            visits = occ[c]
            k = bisect_right(visits, (t1, n))
            t_next = len(p)
            while k < len(visits):
                if visits[k][1] != i:
                    t_next = visits[k][0]
                    break
                k += 1
            times = mine[c]
            t2 = times[bisect_left(times, t_next) - 1]  # i's last stand on c before anyone else comes
            if t2 > t1 + 1:
                for t in range(t1 + 1, t2):
                    p[t] = c
                t1 = t2
            else:
                t1 += 1
    return [tuple(paths[i][t] for i in range(n)) for t in range(len(plan))]


def retime(plan: Plan, width: int) -> Plan:
    """The plan with every robot moving as early as the order of cell uses allows (see the module
    docstring). Robots decide in the order of the time their next cell was entered in ``plan`` (then
    index), in passes until no one else can move; a robot may follow one that leaves its next cell."""
    if len(plan) < 2:
        return list(plan)
    n = len(plan[0])
    seqs: list[list[int]] = []
    entered: list[list[int]] = []  # per robot: the time it entered each cell of its sequence
    uses: dict[int, list[tuple[int, int, int]]] = {}  # cell -> (entry time, robot, k)
    for i in range(n):
        seq = [plan[0][i]]
        at = [0]
        for t in range(1, len(plan)):
            c = plan[t][i]
            if c != seq[-1]:
                seq.append(c)
                at.append(t)
        seqs.append(seq)
        entered.append(at)
        for k, (c, t) in enumerate(zip(seq, at, strict=True)):
            uses.setdefault(c, []).append((t, i, k))
    queue = {c: [(i, k) for _t, i, k in sorted(u)] for c, u in uses.items()}
    done = dict.fromkeys(queue, 0)  # finished uses of each cell
    k_at = [0] * n
    where = {seqs[i][0]: i for i in range(n)}
    out: Plan = [tuple(plan[0])]
    limit = len(plan)
    while any(k_at[i] + 1 < len(seqs[i]) for i in range(n)):
        if len(out) >= limit:
            return list(plan)  # cannot happen (see above); the input is the safe answer
        order = sorted(
            (i for i in range(n) if k_at[i] + 1 < len(seqs[i])), key=lambda i: (entered[i][k_at[i] + 1], i)
        )
        target: dict[int, int] = {}  # robot -> next cell, decided this step
        taken: set[int] = set()
        diagonals: set[tuple[int, int]] = set()
        changed = True
        while changed:
            changed = False
            for i in order:
                if i in target:
                    continue
                u, v = seqs[i][k_at[i]], seqs[i][k_at[i] + 1]
                if v in taken:
                    continue
                j = where.get(v)
                q = queue[v]
                if j is None:
                    ok = q[done[v]] == (i, k_at[i] + 1)
                else:
                    ok = j in target and target[j] != u and done[v] + 1 < len(q) and q[done[v] + 1] == (
                        i, k_at[i] + 1,
                    )  # fmt: skip
                if not ok:
                    continue
                yu, xu = divmod(u, width)
                yv, xv = divmod(v, width)
                if xu != xv and yu != yv:
                    a, b = yu * width + xv, yv * width + xu
                    if (a, b) in diagonals or (b, a) in diagonals:
                        continue
                    diagonals.add((u, v))
                target[i] = v
                taken.add(v)
                changed = True
        if not target:
            return list(plan)  # cannot happen either
        for i in target:
            u = seqs[i][k_at[i]]
            done[u] += 1
            if where.get(u) == i:
                del where[u]
        for i, v in target.items():
            where[v] = i
            k_at[i] += 1
        out.append(tuple(seqs[i][k_at[i]] for i in range(n)))
    return out


def sequential_plan(
    graph: JointGraph, starts: Config, goals: Config, max_steps: int, max_work: int
) -> Plan | None:
    """A plan that moves one robot at a time, or None.

    Rounds. (1) Every robot not at its goal, in index order, whose goal is on no other unfinished
    robot's route (its shortest path ignoring robots) and that has a path with the others standing
    still, walks it. (2) If none did, the first robot (index order) that can be brought forward goes:
    to its goal, or, when its goal is on another unfinished robot's route, to a waiting cell (the
    nearest cell to its goal on no such route); robots in its way first step off its route, each to the
    nearest cell off it (moving the robots in *its* way first, recursively, the farthest along first).
    Breadth-first searches in direction order throughout. Gives up (None) after ``max_steps`` steps, or
    when the searches have expanded ``max_work`` cells: incomplete, but cheap, and it solves corridor
    swaps with bays that LaCAM finds only very long plans for."""
    return _Sequential(graph, starts, goals, max_work).run(max_steps)


class _Sequential:
    """One ``sequential_plan``: where the robots stand, the plan so far and the work spent."""

    def __init__(self, graph: JointGraph, starts: Config, goals: Config, max_work: int) -> None:
        self.n = len(starts)
        self.pos = list(starts)
        self.goals = goals
        self.plan: Plan = [tuple(self.pos)]
        self.work = 0
        """Cells the breadth-first searches expanded so far."""
        self.max_work = max_work
        self.nbrs = graph.neighbours
        self.ptr, self.idx = graph.ptr, graph.idx

    def run(self, max_steps: int) -> Plan | None:
        """Rounds (see ``sequential_plan``) until every robot is home or the bounds are reached."""
        pos, goals = self.pos, self.goals
        while True:
            pending = [i for i in range(self.n) if pos[i] != goals[i]]
            if not pending:
                return self.plan
            if len(self.plan) > max_steps or self.work > self.max_work:
                return None
            routes: dict[int, set[int]] = {}
            for i in pending:
                r = self.bfs(pos[i], set(), goals[i])
                if r is None:
                    return None
                routes[i] = set(r)
            if self.walk_free(pending, routes):
                continue
            if not self.bring_forward(pending, routes):
                return None

    def walk_free(self, pending: list[int], routes: dict[int, set[int]]) -> bool:
        """Round (1): robots whose goals are on no other unfinished route walk home; did any?"""
        progress = False
        for i in pending:
            if self.goals[i] in _others(routes, i):
                continue
            path = self.bfs(self.pos[i], self.occupied(i), self.goals[i])
            if path is not None:
                self.walk(i, path)
                progress = True
        return progress

    def bring_forward(self, pending: list[int], routes: dict[int, set[int]]) -> bool:
        """Round (2): the first robot that can be brought forward (to its goal or a waiting cell) goes."""
        pos = self.pos
        for i in pending:
            others = _others(routes, i)
            target = self.goals[i]
            if target in others:
                if pos[i] not in others:
                    continue  # already waiting off everyone's route
                wait = self.bfs(self.goals[i], set(), avoid=others | self.occupied(i))
                if wait is None or wait[-1] == pos[i]:
                    continue
                target = wait[-1]
            if self.go(i, target):
                return True
        return False

    def bfs(
        self, src: int, blocked: set[int], goal: int = -1, avoid: set[int] | None = None
    ) -> list[int] | None:
        """Shortest path from src round ``blocked`` to ``goal``, or (with ``avoid``) to the nearest cell
        not in ``avoid`` (``mrd.escape_bfs``: compiled when the kernel is in use)."""
        path, work = escape_bfs.search(self.ptr, self.idx, self.nbrs, src, blocked, goal, avoid)
        self.work += work
        return path

    def walk(self, i: int, path: list[int]) -> None:
        pos = self.pos
        for c in path[1:]:
            pos[i] = c
            self.plan.append(tuple(pos))

    def occupied(self, but: int) -> set[int]:
        return {self.pos[j] for j in range(self.n) if j != but}

    def clear(self, j: int, forbidden: set[int], fixed: set[int], depth: int) -> bool:
        """Move robot j to the nearest cell off ``forbidden``, the robots of ``fixed`` standing still."""
        if depth > self.n or self.work > self.max_work:
            return False
        path = self.bfs(self.pos[j], {self.pos[k] for k in fixed}, avoid=forbidden)
        if path is None:
            return False
        on = set(path)
        if not self.make_way(j, path, forbidden, fixed, depth + 1):
            return False
        if on & self.occupied(j):
            return False
        self.walk(j, path)
        return True

    def make_way(self, mover: int, path: list[int], forbidden: set[int], fixed: set[int], depth: int) -> bool:
        """Clear the other robots standing on ``path`` off it, the farthest along first (ties: index),
        each kept off ``forbidden`` and the path, ``fixed`` and the mover standing still."""
        pos = self.pos
        on = set(path)
        ahead = sorted(
            (k for k in range(self.n) if k != mover and pos[k] in on), key=lambda k: (-path.index(pos[k]), k)
        )
        return all(pos[k] not in on or self.clear(k, forbidden | on, fixed | {mover}, depth) for k in ahead)

    def go(self, i: int, target: int) -> bool:
        route = self.bfs(self.pos[i], set(), target)
        if route is None:
            return False
        if not self.make_way(i, route, set(), set(), 1):
            return False
        path = self.bfs(self.pos[i], self.occupied(i), target)
        if path is None:
            return False
        self.walk(i, path)
        return True


def _others(routes: dict[int, set[int]], i: int) -> set[int]:
    """The cells on the routes of the unfinished robots other than i."""
    return set().union(*(r for j, r in routes.items() if j != i))


def map_parts(blocked: np.ndarray, model: MoveModel) -> np.ndarray:
    """Connected components ``[y, x]`` of the free cells under the move model (-1 on obstacles).

    Without corner cutting a diagonal move needs both orthogonal cells free, so it joins nothing the
    straight moves do not: components are 4-connected then, 8-connected with corner cutting."""
    h, w = blocked.shape
    labels = np.full((h, w), -1, dtype=np.int64)
    steps = [(0, -1), (1, 0), (0, 1), (-1, 0)]
    if model.connectivity == 8 and model.corner_cutting:
        steps += [(1, -1), (1, 1), (-1, 1), (-1, -1)]
    free = ~blocked
    label = 0
    for y0, x0 in zip(*np.nonzero(free), strict=True):
        if labels[y0, x0] >= 0:
            continue
        labels[y0, x0] = label
        stack = [(int(x0), int(y0))]
        while stack:
            x, y = stack.pop()
            for dx, dy in steps:
                nx, ny = x + dx, y + dy
                if 0 <= nx < w and 0 <= ny < h and free[ny, nx] and labels[ny, nx] < 0:
                    labels[ny, nx] = label
                    stack.append((nx, ny))
        label += 1
    return labels
