"""mrdstar's escape layer: find robots that MR-D* Lite's priority rules keep from progressing, and move
them out with a complete joint plan (``mrd.lacam``). Design and argument: docs/decisions.md, "Escape
from deadlocks".

In short:

* **Detect.** A planning robot's AUV-free distance to its goal (its D* Lite ``rhs(start)`` right after
  line 31, before any AUV of this step) must reach a new minimum at least every ``stall_steps`` steps.
  A robot that waits for good (a deadlock: AUVs from each other, or a robot parked on its way) and one
  that moves without getting closer (a livelock) both fail that test; discovering an obstacle restarts
  its window, since its distance function changed.
* **Group.** The stalled robots, and up to ``GROUP_DEPTH`` hops of the *wait-for graph* from them: the
  robots whose AUVs block them, the robots standing on their AUV-free path, the robots next to them.
* **Plan.** LaCAM plans the group from where it stands to all of its goals, with every other robot a
  static obstacle. When that fails within the budget the group grows (every robot within a doubling
  Chebyshev radius) up to all robots, where the budget is largest.
* **Execute.** The group's next cells are fixed before MR-D* Lite runs for the others, who see the group
  as their highest-priority robots (so their rules avoid it), and a group robot never enters a cell an
  outsider stands on. A robot in the way joins the group and the plan is made again; so does a plan
  crossed by a newly sensed obstacle.

Why it ends: an escape ends with its whole group at its goals, and between escapes MR-D* Lite never
moves a robot that is at its goal, so every escape leaves at least one more robot (its trigger) at its
goal than before: at most N escapes. A robot outside escapes gets closer every ``stall_steps`` steps or
triggers one. Moves are reversible under the validator's rules, so a configuration reached from a
solvable start is solvable, and the all-robot LaCAM, being complete, then finds a plan.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from mrd.events import EscapeEvent
from mrd.grid import OBSTACLE, Cell
from mrd.lacam import Config, JointGraph, JointPlanFailed, JointPlanner
from mrd.planner import ACTIVE, AT_GOAL, STOPPED
from mrd.robot import RobotAgent
from mrd.scenario import Scenario

STALL_STEPS = 8
"""Steps without a new best distance before a robot counts as stuck (the ``--escape-after`` default).
Long enough that yielding to a passing robot (a few steps in the paper's scenes) is not an escape."""
GROUP_DEPTH = 2
"""Hops of the wait-for graph from the stalled robots that form the first group."""
PATH_LOOKAHEAD = 16
"""Cells of a robot's AUV-free path on which standing robots count as blocking it."""
PARTIAL_BUDGET = 5_000
"""LaCAM iterations for a group that is not every robot (it may need outsiders to move)."""
FULL_BUDGET = 200_000
"""LaCAM iterations for the group of all robots (the complete fallback)."""
MAX_BACKOFF = 3
"""After each failed escape the budgets double and the next try waits twice as long, up to 2**3 times:
a hard instance gets more search, an unsolvable one does not eat the run's time."""
_EPS = 1e-9


@dataclass
class _Escape:
    group: tuple[int, ...]
    plan: list[Config]
    k: int = 0
    """Index into ``plan`` of the configuration the group stands in."""


class EscapeLayer:
    """The escape state of one run; ``MRDStarLite`` calls it at the start and end of every step."""

    def __init__(self, robots: Sequence[RobotAgent], scenario: Scenario, stall_steps: int = STALL_STEPS):
        if stall_steps < 1:
            raise ValueError(f"stall_steps must be at least 1, not {stall_steps}")
        self.robots = robots
        self.scenario = scenario
        self.stall_steps = stall_steps
        n = len(robots)
        self.best = [math.inf] * n
        self.stall = [0] * n
        self.moved = [False] * n
        self.failures = 0
        self.escape: _Escape | None = None
        self._discovered: dict[int, tuple[Cell, ...]] = {}
        """Cells the group's robots discovered this step (they sense as they move)."""
        self._w = scenario.width

    # ---- bookkeeping -----------------------------------------------------------------------------
    def in_group(self, i: int) -> bool:
        return self.escape is not None and i in self.escape.group

    def note_distance(self, i: int, distance: float, discovered: bool) -> None:
        """Robot i's AUV-free distance to its goal at the start of its UpdatePath this step."""
        if discovered or distance < self.best[i] - _EPS:
            self.best[i] = distance
            self.stall[i] = 0
            self.moved[i] = False
        else:
            self.stall[i] += 1

    def _cell(self, s: int) -> Cell:
        y, x = divmod(s, self._w)
        return (x, y)

    def _id(self, c: Cell) -> int:
        return c[1] * self._w + c[0]

    # ---- the step ----------------------------------------------------------------------------------
    def prepare(self, step: int, events: list[EscapeEvent]) -> dict[int, tuple[Cell, ...]]:
        """Before MR-D* Lite: keep, repair or start an escape and fix the group's next cells.

        Returns the cells the group's robots discovered (they sense as they move)."""
        self._discovered = {}
        esc = self.escape
        if esc is not None:
            self._sense(esc.group)
            self._repair(step, esc, events)
        stalled = [
            i for i, r in enumerate(self.robots)
            if r.status == ACTIVE and not self.in_group(i) and self.stall[i] >= self.stall_steps
        ]  # fmt: skip
        if stalled:
            self._start(step, stalled, events)
        esc = self.escape
        if esc is not None:
            nxt = esc.plan[esc.k + 1]
            for m, i in enumerate(esc.group):
                self.robots[i].forced = self._cell(nxt[m])
            if esc.k + 2 == len(esc.plan):
                events.append(EscapeEvent(step, "done", -1, "at goals", (), esc.group, len(esc.plan) - 1))
        return self._discovered

    def _sense(self, group: Sequence[int]) -> None:
        """Group robots look around where they stand before anything is planned for them: a robot parked
        since its start has never sensed, and the joint plan must not lead it into a hidden obstacle."""
        for i in group:
            found = self.robots[i].sense(self.scenario.truth, self.scenario.sensing_radius)
            if found:
                self._discovered[i] = self._discovered.get(i, ()) + found

    def after_apply(self, before: Sequence[Cell]) -> None:
        """After the robots moved: advance the plan, end a finished escape, keep statuses right."""
        for i, r in enumerate(self.robots):
            if r.pos != before[i]:
                self.moved[i] = True
            if r.forced is not None and not self.in_group(i):
                r.forced = None  # a guard hold lasts one step
        esc = self.escape
        if esc is None:
            return
        esc.k += 1
        finished = esc.k + 1 == len(esc.plan)
        for i in esc.group:
            r = self.robots[i]
            r.status = AT_GOAL if r.pos == r.goal else ACTIVE
            if finished:
                r.forced = None
                self.stall[i] = 0
                self.best[i] = math.inf
        if finished:
            self.escape = None

    # ---- starting, repairing, failing ---------------------------------------------------------------
    def _start(self, step: int, stalled: list[int], events: list[EscapeEvent]) -> None:
        trigger = stalled[0]
        deps = {i: self._waits_for(i) for i in stalled}
        chain, cause = self._chain(trigger, deps)
        seeds = set(stalled)
        if self.escape is not None:
            seeds.update(self.escape.group)
        try:
            group, plan = self._plan(seeds, deps)
        except JointPlanFailed as exc:
            self._fail(step, sorted(seeds), stalled, str(exc), events)
            return
        self.escape = _Escape(group, plan)
        events.append(EscapeEvent(step, "start", trigger, cause, chain, group, len(plan) - 1))
        for i in stalled:
            self.stall[i] = 0

    def _repair(self, step: int, esc: _Escape, events: list[EscapeEvent]) -> None:
        """Replan when an outsider stands on the next cells, a known obstacle lies on the rest of the
        plan, or the group is not where the plan says (a guard hold)."""
        group = set(esc.group)
        occupant = {r.pos: r.index for r in self.robots}
        now = tuple(self._id(self.robots[i].pos) for i in esc.group)
        blockers = sorted(
            {
                occupant[c]
                for c in map(self._cell, esc.plan[esc.k + 1])
                if occupant.get(c, -1) not in (-1, *group)
            }
        )
        # the walls (the group's beliefs) change only when a group robot senses a new obstacle
        blocked_by_wall = bool(self._discovered) and self._crosses_walls(esc)
        if not blockers and not blocked_by_wall and now == esc.plan[esc.k]:
            return
        cause = "blocked" if blockers else ("discovered" if blocked_by_wall else "off plan")
        trigger = blockers[0] if blockers else -1
        seeds = group | {b for b in blockers if self.robots[b].status != STOPPED}
        try:
            new_group, plan = self._plan(seeds, {})
        except JointPlanFailed as exc:
            self._fail(step, sorted(seeds), list(esc.group), str(exc), events)
            return
        self.escape = _Escape(new_group, plan)
        events.append(EscapeEvent(step, "replan", trigger, cause, (), new_group, len(plan) - 1))

    def _crosses_walls(self, esc: _Escape) -> bool:
        """Does the rest of the plan enter a known obstacle, or cut the corner of one (when the move
        model forbids that), now that the group has sensed again?"""
        walls = self._walls(esc.group)
        w = self._w
        cut_ok = self.scenario.corner_cutting
        rest = esc.plan[esc.k :]
        for qa, qb in pairwise(rest):
            for a, b in zip(qa, qb, strict=True):
                by, bx = divmod(b, w)
                if walls[by, bx]:
                    return True
                ay, ax = divmod(a, w)
                if ax != bx and ay != by and not cut_ok and (walls[ay, bx] or walls[by, ax]):
                    return True
        return False

    def _fail(
        self, step: int, group: list[int], reset: list[int], why: str, events: list[EscapeEvent]
    ) -> None:
        """No plan: everyone goes on with MR-D* Lite, and the stalled robots try again later."""
        if self.escape is not None:
            for i in self.escape.group:
                r = self.robots[i]
                r.forced = None
                r.status = AT_GOAL if r.pos == r.goal else ACTIVE
        self.escape = None
        self.failures += 1
        backoff = 2 ** min(self.failures, MAX_BACKOFF) - 1
        for i in reset:
            self.stall[i] = -self.stall_steps * backoff  # the next try waits 2, 4, 8, ... windows
        events.append(EscapeEvent(step, "failed", reset[0] if reset else -1, why, (), tuple(group), 0))

    # ---- the wait-for graph ---------------------------------------------------------------------------
    def _waits_for(self, i: int) -> tuple[int, ...]:
        """Robots that robot i waits for: sources of its AUVs, and robots on its AUV-free path.

        Clears i's AUVs to find that path: i is about to join a group, which plans without them."""
        r = self.robots[i]
        sources = {a.source for a in r.temp.values()}
        r.clear_temp()
        r.dstar.update()
        occupant = {o.pos: o.index for o in self.robots if o.index != i}
        on_path = {occupant[c] for c in r.dstar.path(r.heading, PATH_LOOKAHEAD) if c in occupant}
        return tuple(sorted(sources | on_path))

    def _chain(self, trigger: int, deps: dict[int, tuple[int, ...]]) -> tuple[tuple[int, ...], str]:
        """Follow the lowest-numbered robot each one waits for, until the chain closes or ends."""
        chain = [trigger]
        while True:
            cur = chain[-1]
            if cur not in deps:
                r = self.robots[cur]
                deps[cur] = self._waits_for(cur) if r.status == ACTIVE else ()
            nxt = deps[cur]
            if not nxt:
                break
            chain.append(nxt[0])
            if nxt[0] in chain[:-1]:
                return tuple(chain), "cycle"
        if len(chain) > 1 and self.robots[chain[-1]].status != ACTIVE:
            return tuple(chain), "parked"
        return tuple(chain), ("livelock" if self.moved[trigger] else "wait")

    def _closure(self, seeds: set[int], deps: dict[int, tuple[int, ...]]) -> set[int]:
        group = set(seeds)
        frontier = sorted(seeds)
        for _ in range(GROUP_DEPTH):
            nxt: set[int] = set()
            for i in frontier:
                r = self.robots[i]
                if i not in deps:
                    deps[i] = self._waits_for(i) if r.status == ACTIVE else ()
                near = {o.index for o in self.robots if _chebyshev(o.pos, r.pos) == 1}
                nxt.update(j for j in (*deps[i], *near) if j not in group)
            nxt = {j for j in nxt if self.robots[j].status != STOPPED}
            group |= nxt
            frontier = sorted(nxt)
        return group

    # ---- planning ---------------------------------------------------------------------------------
    def _plan(
        self, seeds: set[int], deps: dict[int, tuple[int, ...]]
    ) -> tuple[tuple[int, ...], list[Config]]:
        """The smallest tried group around ``seeds`` that LaCAM can plan, and its plan."""
        movable = {r.index for r in self.robots if r.status != STOPPED}
        group = self._closure(seeds, deps) & movable
        radius = 2
        scale = 2 ** min(self.failures, MAX_BACKOFF)
        while True:
            full = group == movable
            members = tuple(sorted(group))
            try:
                return members, self._joint(members, (FULL_BUDGET if full else PARTIAL_BUDGET) * scale)
            except JointPlanFailed:
                if full:
                    raise
            group |= {
                o.index for o in self.robots
                if o.index in movable and any(_chebyshev(o.pos, self.robots[i].pos) <= radius for i in group)
            }  # fmt: skip
            radius *= 2

    def _walls(self, group: Sequence[int]) -> np.ndarray:
        walls = np.zeros((self.scenario.height, self.scenario.width), dtype=bool)
        for i in group:
            walls |= self.robots[i].belief == OBSTACLE
        return walls

    def _joint(self, group: tuple[int, ...], budget: int) -> list[Config]:
        self._sense(group)
        occupied = np.zeros((self.scenario.height, self.scenario.width), dtype=bool)
        inside = set(group)
        for r in self.robots:
            if r.index not in inside:
                occupied[r.pos[1], r.pos[0]] = True
        graph = JointGraph.build(self._walls(group), occupied, self.scenario.model)
        starts = [self._id(self.robots[i].pos) for i in group]
        goals = [self._id(self.robots[i].goal) for i in group]
        return JointPlanner(graph, starts, goals).plan(budget)


def _chebyshev(a: Cell, b: Cell) -> int:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


def first_collision(moves: Sequence[tuple[Cell, Cell]]) -> tuple[int, int] | None:
    """The first pair (i < j) of moves ``(from, to)`` that collide (vertex, swap, diagonal crossing)."""
    by_target: dict[Cell, int] = {}
    by_edge: dict[tuple[Cell, Cell], int] = {}
    by_diagonal: dict[tuple[Cell, Cell], int] = {}
    found: list[tuple[int, int]] = []
    for j, (u, v) in enumerate(moves):
        i = by_target.get(v)
        if i is not None:
            found.append((i, j))
        by_target.setdefault(v, j)
        if u != v:
            i = by_edge.get((v, u))
            if i is not None:
                found.append((i, j))
            by_edge[(u, v)] = j
            if u[0] != v[0] and u[1] != v[1]:
                other = ((u[0], v[1]), (v[0], u[1]))
                for key in (other, other[::-1]):
                    i = by_diagonal.get(key)
                    if i is not None:
                        found.append((i, j))
                by_diagonal[(u, v)] = j
    return min(found) if found else None
