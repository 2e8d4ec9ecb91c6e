"""The escape layer's groups and their plans (``mrd.escape``): the wait-for graph, the group that grows
only as far as the search needs, absorbing the running escapes it comes near, and the joint plan.

Several escapes run at once (``EscapeLayer.escapes``): a new group absorbs a running escape when one of
its robots comes within ``MARGIN`` (Chebyshev) of one of the group's, or when the two plans, run side by
side from now on, break a conflict rule (``mrd.validate.step_collisions``); it is then planned as one
group with it. Design: docs/decisions.md, "Escape from deadlocks".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mrd.escape_bounds import pair_bound
from mrd.escape_plans import lower_bound, map_parts, refine, sequential_plan
from mrd.escape_view import EscapeView
from mrd.grid import OBSTACLE, Cell
from mrd.lacam import Config, JointGraph, JointPlanFailed, JointPlanner
from mrd.planner import ACTIVE, STOPPED, RobotStatus
from mrd.scenario import Scenario
from mrd.validate import step_collisions

STALL_STEPS = 8
"""Steps without a new best distance before a robot counts as stuck (the ``--escape-after`` default).
Long enough that yielding to a passing robot (a few steps in the paper's scenes) is not an escape."""
GROUP_DEPTH = 2
"""Hops of the wait-for graph from the stalled robots that form the first group."""
MARGIN = 2
"""Two groups whose robots come within this Chebyshev distance are one group (so two escapes running at
once are at least ``MARGIN + 1`` apart when they start)."""
PATH_LOOKAHEAD = 16
"""Cells of a robot's AUV-free path on which standing robots count as blocking it."""
PARTIAL_BUDGET = 5_000
"""LaCAM iterations for a group that is not every robot (it may need outsiders to move)."""
FULL_BUDGET = 200_000
"""LaCAM iterations for the group of all robots (the complete fallback)."""
MAX_BACKOFF = 3
"""After each failed escape the budgets double and the next try waits twice as long, up to 2**3 times:
a hard instance gets more search, an unsolvable one does not eat the run's time."""
REFINE_BUDGET = 2_000
"""LaCAM* iterations after LaCAM's first plan (within the step's budget), searching for a shorter one."""
SEQUENTIAL_ABOVE = 1.5
"""A joint plan longer than this many times its solo lower bound is also planned one robot at a time
(``mrd.escape_plans.sequential_plan``); the shorter plan is kept."""
SEQUENTIAL_WORK = 2_000_000
"""Cells the sequential planner's breadth-first searches may expand."""
SEQUENTIAL_GROUP = 32
"""A LaCAM plan above ``SEQUENTIAL_ABOVE`` times its bound is also planned one robot at a time only for
groups of at most this many robots (a larger group tries it only when LaCAM finds no plan): one robot at
a time is for a few robots in corridors; for 200 on room-32-32-4 it found nothing, at 2 s of CPU."""
MIN_ITERATION_COST = 10
"""Robot-iterations a LaCAM iteration of a group of at most this many robots counts for in the step's
budget (``mrd.escape.STEP_BUDGET``); a larger group's iteration counts for its size."""


@dataclass
class Escape:
    """One running escape: its group (robot indices, increasing) and its joint plan."""

    group: tuple[int, ...]
    plan: list[Config]
    k: int = 0
    """Index into ``plan`` of the configuration the group stands in."""
    bound: int = 0
    """The plan's lower bound (``mrd.escape_bounds.pair_bound``)."""
    method: str = "lacam"


class Unsolvable(Exception):
    """The group holds every robot that can move in its part of the map and has no joint plan."""

    def __init__(self, why: str, group: tuple[int, ...]) -> None:
        super().__init__(why)
        self.group = group


_AROUND = tuple((dx, dy) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dx or dy)
"""The offsets at Chebyshev distance 1."""


def chebyshev(a: Cell, b: Cell) -> int:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


class EscapeSearch:
    """The searching half of ``EscapeLayer`` (its state is set there)."""

    scenario: Scenario
    escapes: list[Escape]
    failures: int
    moved: list[bool]
    """Per robot: has it moved since its best distance was last reached?"""
    _w: int
    _v: EscapeView
    _status: list[RobotStatus]
    _left: int
    _budget: int
    """The step's budget in robot-iterations (``mrd.escape.STEP_BUDGET``), for messages."""
    _components: np.ndarray | None
    _discovered: dict[int, tuple[Cell, ...]]

    def _cell(self, s: int) -> Cell:
        y, x = divmod(s, self._w)
        return (x, y)

    def _id(self, c: Cell) -> int:
        return c[1] * self._w + c[0]

    def _label(self, i: int) -> int:
        """The connected component of the known map (hidden obstacles counted free) robot i is in."""
        labels = self._components
        if labels is None:
            labels = self._components = map_parts(self.scenario.truth == OBSTACLE, self.scenario.model)
        x, y = self._v.pos[i]
        return int(labels[y, x])

    def _sense(self, group: Sequence[int]) -> None:
        """Group robots look around where they stand before anything is planned for them: a robot parked
        since its start has never sensed, and the joint plan must not lead it into a hidden obstacle."""
        for i in group:
            found = self._v.sense(i)
            if found:
                self._discovered[i] = self._discovered.get(i, ()) + found

    # ---- the wait-for graph ---------------------------------------------------------------------------
    def _waits_for(self, i: int) -> tuple[int, ...]:
        """Robots that robot i waits for: sources of its AUVs, and robots on its AUV-free path.

        Asks the planner to release i (drop its AUVs and replan) to find that path: i is about to join a
        group, which plans without them."""
        sources, path = self._v.release(i, PATH_LOOKAHEAD)
        occupant = {c: k for k, c in enumerate(self._v.pos) if k != i}
        on_path = {occupant[c] for c in path if c in occupant}
        return tuple(sorted(sources | on_path))

    def _chain(self, trigger: int, deps: dict[int, tuple[int, ...]]) -> tuple[tuple[int, ...], str]:
        """Follow the lowest-numbered robot each one waits for, until the chain closes or ends."""
        chain = [trigger]
        while True:
            cur = chain[-1]
            if cur not in deps:
                deps[cur] = self._waits_for(cur) if self._status[cur] == ACTIVE else ()
            nxt = deps[cur]
            if not nxt:
                break
            chain.append(nxt[0])
            if nxt[0] in chain[:-1]:
                return tuple(chain), "cycle"
        if len(chain) > 1 and self._status[chain[-1]] != ACTIVE:
            return tuple(chain), "parked"
        return tuple(chain), ("livelock" if self.moved[trigger] else "wait")

    def _closure(self, seeds: set[int], deps: dict[int, tuple[int, ...]]) -> set[int]:
        group = set(seeds)
        frontier = sorted(seeds)
        pos, status = self._v.pos, self._status
        at: dict[tuple[int, int], list[int]] = {}  # cell -> the robots on it
        for k, (x, y) in enumerate(pos):
            at.setdefault((x, y), []).append(k)
        for _ in range(GROUP_DEPTH):
            nxt: set[int] = set()
            for i in frontier:
                if i not in deps:
                    deps[i] = self._waits_for(i) if status[i] == ACTIVE else ()
                xi, yi = pos[i]  # the robots at Chebyshev distance 1 (``chebyshev``): on the 8 cells around
                near = {k for dx, dy in _AROUND for k in at.get((xi + dx, yi + dy), ())}
                nxt.update(j for j in (*deps[i], *near) if j not in group)
            nxt = {j for j in nxt if status[j] != STOPPED}
            group |= nxt
            frontier = sorted(nxt)
        return group

    # ---- groups and running escapes --------------------------------------------------------------------
    def _absorb(self, group: set[int], absorbed: list[Escape]) -> set[int]:
        """``group`` with every running escape that has a robot in it or within ``MARGIN`` of one of its
        robots (in the same part of the map), repeatedly; the escapes taken are added to ``absorbed``."""
        pos = self._v.pos
        while True:
            parts = {self._label(i) for i in group}
            near = [
                e for e in self.escapes
                if e not in absorbed and self._label(e.group[0]) in parts
                and any(chebyshev(pos[a], pos[b]) <= MARGIN for a in e.group for b in group)
            ]  # fmt: skip
            if not near:
                return group
            for e in near:
                absorbed.append(e)
                group = group | set(e.group)

    def _interferes(self, a: Escape, b: Escape) -> bool:
        """Do two plans, run side by side from now (each group waiting at its end), collide?"""
        pa, pb = a.plan[a.k :], b.plan[b.k :]
        cell = self._cell
        for t in range(max(len(pa), len(pb)) - 1):
            qa0, qa1 = pa[min(t, len(pa) - 1)], pa[min(t + 1, len(pa) - 1)]
            qb0, qb1 = pb[min(t, len(pb) - 1)], pb[min(t + 1, len(pb) - 1)]
            moves = [(cell(u), cell(v)) for u, v in zip(qa0 + qb0, qa1 + qb1, strict=True)]
            if step_collisions(moves):
                return True
        return False

    def _plan_apart(self, seeds: set[int], deps: dict[int, tuple[int, ...]]) -> tuple[Escape, list[Escape]]:
        """A plan for ``seeds``' group that no other running escape's plan interferes with: running
        escapes near the group, or whose plans collide with its plan, are absorbed and the union planned
        again. Returns the plan and the escapes it replaces (``_plan`` raises as it does)."""
        absorbed: list[Escape] = []
        while True:
            esc = self._plan(seeds, deps, absorbed)
            clash = [e for e in self.escapes if e not in absorbed and self._interferes(esc, e)]
            if not clash:
                return esc, absorbed
            absorbed.extend(clash)
            seeds = set(esc.group).union(*(e.group for e in clash))

    def _plan(self, seeds: set[int], deps: dict[int, tuple[int, ...]], absorbed: list[Escape]) -> Escape:
        """The smallest tried group around ``seeds`` that can be planned, and its plan.

        The group starts local (``GROUP_DEPTH`` hops of the wait-for graph, the running escapes within
        ``MARGIN`` absorbed) and grows (every robot within a doubling Chebyshev radius) only while the
        search fails. It stays in the parts of the map (connected components of the known map) the seeds
        are in, and grows until it holds every robot that can move there. If the seeds are in one part, a
        search of that whole group that exhausts its space, or a robot that cannot reach its goal,
        proves that no joint plan exists (``Unsolvable``)."""
        parts = {self._label(i) for i in seeds}
        pos = self._v.pos
        movable = {k for k, s in enumerate(self._status) if s != STOPPED and self._label(k) in parts}
        group = self._absorb(self._closure(seeds, deps) | seeds, absorbed) & movable
        radius = 2
        scale = 2 ** min(self.failures, MAX_BACKOFF)
        while True:
            full = group == movable
            members = tuple(sorted(group))
            if self._left <= 0:
                raise JointPlanFailed(
                    f"no joint plan within the step's {self._budget} robot-iterations", "budget"
                )
            try:
                return self._joint(members, (FULL_BUDGET if full else PARTIAL_BUDGET) * scale)
            except JointPlanFailed as exc:
                if full:
                    if exc.kind != "budget" and len(parts) == 1:
                        raise Unsolvable(str(exc), members) from exc
                    raise
            group |= {
                k for k, c in enumerate(pos)
                if k in movable and any(chebyshev(c, pos[i]) <= radius for i in group)
            }  # fmt: skip
            group = self._absorb(group, absorbed) & movable
            radius *= 2

    def _walls(self, group: Sequence[int]) -> np.ndarray:
        walls = np.zeros((self.scenario.height, self.scenario.width), dtype=bool)
        for i in group:
            walls |= self._v.belief(i) == OBSTACLE
        return walls

    def _joint(self, group: tuple[int, ...], budget: int) -> Escape:
        """LaCAM's plan for ``group`` (shortened by LaCAM*'s continued search and ``refine``), or the
        sequential plan when LaCAM finds none or one far above the solo lower bound: the shorter of the
        two (LaCAM's on a tie). Spends at most ``self._left`` robot-iterations. Every robot outside the
        group (those of other escapes too) is an obstacle where it stands."""
        self._sense(group)
        occupied = np.zeros((self.scenario.height, self.scenario.width), dtype=bool)
        inside = set(group)
        pos = self._v.pos
        for k, (x, y) in enumerate(pos):
            if k not in inside:
                occupied[y, x] = True
        graph = JointGraph.build(self._walls(group), occupied, self.scenario.model)
        starts = tuple(self._id(pos[i]) for i in group)
        goals = tuple(self._id(self._v.goal[i]) for i in group)
        planner = JointPlanner(graph, starts, goals)
        cost = max(len(group), MIN_ITERATION_COST)  # robot-iterations per iteration
        affordable = self._left // cost
        refine_budget = min(REFINE_BUDGET, affordable // 4)  # kept for LaCAM* after the first plan
        budget = min(budget, affordable - refine_budget)
        failure: JointPlanFailed | None = None
        best: list[Config] | None = None
        try:
            best = planner.plan(budget, refine_budget)
        except JointPlanFailed as exc:
            failure = exc
        self._left -= planner.iterations * cost
        if failure is not None and failure.kind != "budget":
            raise failure  # no plan exists (with the outsiders where they stand): nor a sequential one
        solo = lower_bound(planner.dist, starts)
        method = "lacam"
        if best is not None:
            best = refine(best, graph.width)
        long = best is not None and len(best) - 1 > SEQUENTIAL_ABOVE * solo and len(group) <= SEQUENTIAL_GROUP
        if best is None or long:
            seq = sequential_plan(graph, starts, goals, max(4 * solo, 64) * len(group), SEQUENTIAL_WORK)
            if seq is not None:
                seq = refine(seq, graph.width)
                if best is None or len(seq) < len(best):
                    best, method = seq, "sequential"
        if best is None:
            raise failure if failure is not None else JointPlanFailed("no plan", "budget")
        bound = pair_bound(graph, starts, goals, planner.dist)  # recorded; the solo bound chose the method
        return Escape(group, best, 0, bound, method)
