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

The layer is a decision, not an actor: ``EscapeLayer.decide`` reads the robots through an ``EscapeView``
and returns an ``EscapeDecision`` (the group's next cells, what it sensed, its events, the robots it
stops) that ``MRDStarLite.decide`` applies; the two things it needs done to a robot while it searches
(sense where it stands; drop its AUVs and replan) are the planner's named methods, passed in the view.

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

import numpy as np

from mrd.escape_bounds import pair_bound
from mrd.escape_plans import lower_bound, map_parts, refine, sequential_plan, side_by_side
from mrd.escape_view import EscapeDecision, EscapeView
from mrd.events import EscapeEvent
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
PATH_LOOKAHEAD = 16
"""Cells of a robot's AUV-free path on which standing robots count as blocking it."""
PARTIAL_BUDGET = 5_000
"""LaCAM iterations for a group that is not every robot (it may need outsiders to move)."""
FULL_BUDGET = 200_000
"""LaCAM iterations for the group of all robots (the complete fallback)."""
MAX_BACKOFF = 3
"""After each failed escape the budgets double and the next try waits twice as long, up to 2**3 times:
a hard instance gets more search, an unsolvable one does not eat the run's time."""
STEP_BUDGET = 400_000
"""LaCAM iterations one step may spend on escape searches in all (every group tried, refinement
included), whatever the backoff: the time of a step is bounded. A search it stops is reported as
``budget``, not as a missing plan."""
REFINE_BUDGET = 2_000
"""LaCAM* iterations after LaCAM's first plan (within ``STEP_BUDGET``), searching for a shorter one."""
SEQUENTIAL_ABOVE = 1.5
"""A joint plan longer than this many times its lower bound is also planned one robot at a time
(``mrd.escape_plans.sequential_plan``); the shorter plan is kept."""
SEQUENTIAL_WORK = 2_000_000
"""Cells the sequential planner's breadth-first searches may expand."""
_EPS = 1e-9


@dataclass
class _Escape:
    group: tuple[int, ...]
    plan: list[Config]
    k: int = 0
    """Index into ``plan`` of the configuration the group stands in."""
    bound: int = 0
    """The plan's lower bound (``mrd.escape_plans.lower_bound``)."""
    method: str = "lacam"


class _Unsolvable(Exception):
    """The group holds every robot that can move in its part of the map and has no joint plan."""

    def __init__(self, why: str, group: tuple[int, ...]) -> None:
        super().__init__(why)
        self.group = group


class EscapeLayer:
    """The escape state of one run: ``MRDStarLite`` asks ``decide`` at the start of every step,
    ``note_distance`` in each UpdatePath and ``after_apply`` when the robots have moved."""

    def __init__(self, scenario: Scenario, stall_steps: int = STALL_STEPS):
        if stall_steps < 1:
            raise ValueError(f"stall_steps must be at least 1, not {stall_steps}")
        self.scenario = scenario
        self.stall_steps = stall_steps
        n = len(scenario.robots)
        self.best = [math.inf] * n
        self.stall = [0] * n
        self.moved = [False] * n
        self.failures = 0
        self.escape: _Escape | None = None
        self._left = STEP_BUDGET
        """Iterations left to this step's escape searches."""
        self._components: np.ndarray | None = None
        self._discovered: dict[int, tuple[Cell, ...]] = {}
        """Cells the group's robots discovered this step (they sense as they move)."""
        self._w = scenario.width
        self._v: EscapeView
        """The robots as seen in this step's ``decide``."""
        self._status: list[RobotStatus] = []
        """Their statuses, with this step's decisions (robots stopped) applied."""
        self._stopped: list[int] = []

    # ---- bookkeeping -----------------------------------------------------------------------------
    def in_group(self, i: int) -> bool:
        return self.escape is not None and i in self.escape.group

    @property
    def group(self) -> tuple[int, ...]:
        """The robots the running escape moves (none when there is none)."""
        return () if self.escape is None else self.escape.group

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
    def decide(self, step: int, view: EscapeView) -> EscapeDecision:
        """Before MR-D* Lite: keep, repair or start an escape, and the group's next cells."""
        self._v = view
        self._status = list(view.status)
        self._stopped = []
        self._discovered = {}
        self._left = STEP_BUDGET
        events: list[EscapeEvent] = []
        esc = self.escape
        if esc is not None:
            self._sense(esc.group)
            self._repair(step, esc, events)
        stalled = [
            i for i, s in enumerate(self._status)
            if s == ACTIVE and not self.in_group(i) and self.stall[i] >= self.stall_steps
        ]  # fmt: skip
        if stalled:
            self._start(step, stalled, events)
        forced: dict[int, Cell] = {}
        esc = self.escape
        if esc is not None:
            nxt = esc.plan[esc.k + 1]
            forced = {i: self._cell(nxt[m]) for m, i in enumerate(esc.group)}
            if esc.k + 2 == len(esc.plan):
                events.append(
                    EscapeEvent(
                        step, "done", -1, "at goals", (), esc.group, len(esc.plan) - 1, esc.bound, esc.method
                    )
                )
        return EscapeDecision(forced, self._discovered, tuple(events), tuple(self._stopped))

    def _sense(self, group: Sequence[int]) -> None:
        """Group robots look around where they stand before anything is planned for them: a robot parked
        since its start has never sensed, and the joint plan must not lead it into a hidden obstacle."""
        for i in group:
            found = self._v.sense(i)
            if found:
                self._discovered[i] = self._discovered.get(i, ()) + found

    def after_apply(self, before: Sequence[Cell], after: Sequence[Cell]) -> None:
        """After the robots moved (``before`` -> ``after``): advance the plan, end a finished escape."""
        for i, (a, b) in enumerate(zip(before, after, strict=True)):
            if a != b:
                self.moved[i] = True
        esc = self.escape
        if esc is None:
            return
        esc.k += 1
        if esc.k + 1 == len(esc.plan):
            for i in esc.group:
                self.stall[i] = 0
                self.best[i] = math.inf
            self.escape = None

    # ---- starting, repairing, failing ---------------------------------------------------------------
    def _start(self, step: int, stalled: list[int], events: list[EscapeEvent]) -> None:
        """Stalled robots by part of the map (connected component), the trigger's part first: a part
        the running escape is not in is planned on its own and its plan run beside it (``_merged``)."""
        parts: dict[int, list[int]] = {}
        for i in stalled:
            parts.setdefault(self._label(i), []).append(i)
        for part in parts.values():
            self._start_part(step, part, events)

    def _start_part(self, step: int, stalled: list[int], events: list[EscapeEvent]) -> None:
        trigger = stalled[0]
        deps = {i: self._waits_for(i) for i in stalled}
        chain, cause = self._chain(trigger, deps)
        seeds = set(stalled)
        running = self.escape
        apart = running is not None and self._label(trigger) not in {self._label(i) for i in running.group}
        if running is not None and not apart:
            seeds.update(running.group)
        try:
            esc = self._plan(seeds, deps)
        except _Unsolvable as exc:
            self._park(step, trigger, exc, events, cancel=not apart)
            return
        except JointPlanFailed as exc:
            self._fail(step, sorted(seeds), stalled, exc, events, cancel=not apart)
            return
        if running is not None and apart:
            esc = self._merged(running, esc)
        self.escape = esc
        events.append(
            EscapeEvent(
                step, "start", trigger, cause, chain, esc.group, len(esc.plan) - 1, esc.bound, esc.method
            )
        )
        for i in stalled:
            self.stall[i] = 0

    @staticmethod
    def _merged(running: _Escape, new: _Escape) -> _Escape:
        """Two escapes in different parts of the map as one: the rest of ``running`` beside ``new``."""
        group, plan = side_by_side(running.group, running.plan[running.k :], new.group, new.plan)
        method = running.method if running.method == new.method else f"{running.method}+{new.method}"
        return _Escape(group, plan, 0, max(running.bound - running.k, new.bound), method)

    def _label(self, i: int) -> int:
        """The connected component of the known map (hidden obstacles counted free) robot i is in."""
        labels = self._components
        if labels is None:
            labels = self._components = map_parts(self.scenario.truth == OBSTACLE, self.scenario.model)
        x, y = self._v.pos[i]
        return int(labels[y, x])

    def _repair(self, step: int, esc: _Escape, events: list[EscapeEvent]) -> None:
        """Replan when an outsider stands on the next cells, a known obstacle lies on the rest of the
        plan, or the group is not where the plan says (a guard hold)."""
        group = set(esc.group)
        pos = self._v.pos
        occupant = {c: k for k, c in enumerate(pos)}
        now = tuple(self._id(pos[i]) for i in esc.group)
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
        seeds = group | {b for b in blockers if self._status[b] != STOPPED}
        try:
            new = self._plan(seeds, {})
        except _Unsolvable as exc:
            self._park(step, trigger, exc, events, cancel=True)
            return
        except JointPlanFailed as exc:
            self._fail(step, sorted(seeds), list(esc.group), exc, events)
            return
        self.escape = new
        events.append(
            EscapeEvent(
                step, "replan", trigger, cause, (), new.group, len(new.plan) - 1, new.bound, new.method
            )
        )

    def _crosses_walls(self, esc: _Escape) -> bool:
        """Does the rest of the plan enter a known obstacle, or cut the corner of one (when the move
        model forbids that), now that the group has sensed again?"""
        walls = self._walls(esc.group)
        rest = np.asarray(esc.plan[esc.k :], dtype=np.int64)
        if len(rest) < 2:
            return False
        ys, xs = np.divmod(rest, self._w)
        cells = np.stack((xs, ys), axis=-1)
        src, dst = cells[:-1].reshape(-1, 2), cells[1:].reshape(-1, 2)
        enters = walls[dst[:, 1], dst[:, 0]].any()
        return bool(enters or self.scenario.model.cuts_corner(walls, src, dst).any())

    def _cancel(self) -> None:
        """The running escape ends here; its robots go on with MR-D* Lite (their statuses already follow
        their cells: ``MRDStarLite.apply`` keeps the group's so after every move)."""
        self.escape = None

    def _fail(
        self,
        step: int,
        group: list[int],
        reset: list[int],
        exc: JointPlanFailed,
        events: list[EscapeEvent],
        cancel: bool = True,
    ) -> None:
        """No plan: everyone goes on with MR-D* Lite (the running escape too, unless it is elsewhere:
        ``cancel`` False), and the stalled robots try again later."""
        if cancel:
            self._cancel()
        self.failures += 1
        backoff = 2 ** min(self.failures, MAX_BACKOFF) - 1
        for i in reset:
            self.stall[i] = -self.stall_steps * backoff  # the next try waits 2, 4, 8, ... windows
        why = f"budget: {exc}" if exc.kind == "budget" else str(exc)
        events.append(EscapeEvent(step, "failed", reset[0] if reset else -1, why, (), tuple(group), 0))

    def _park(
        self, step: int, trigger: int, exc: _Unsolvable, events: list[EscapeEvent], cancel: bool
    ) -> None:
        """A group proven unsolvable: reported once; its robots off their goals stop for good."""
        if cancel:
            self._cancel()
        for i in exc.group:
            if self._v.pos[i] != self._v.goal[i]:  # (the others are at their goals: status at_goal)
                self._status[i] = STOPPED
                self._stopped.append(i)
        events.append(EscapeEvent(step, "failed", trigger, f"unsolvable: {exc}", (), exc.group, 0))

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
        for _ in range(GROUP_DEPTH):
            nxt: set[int] = set()
            for i in frontier:
                if i not in deps:
                    deps[i] = self._waits_for(i) if status[i] == ACTIVE else ()
                near = {k for k, c in enumerate(pos) if _chebyshev(c, pos[i]) == 1}
                nxt.update(j for j in (*deps[i], *near) if j not in group)
            nxt = {j for j in nxt if status[j] != STOPPED}
            group |= nxt
            frontier = sorted(nxt)
        return group

    # ---- planning ---------------------------------------------------------------------------------
    def _plan(self, seeds: set[int], deps: dict[int, tuple[int, ...]]) -> _Escape:
        """The smallest tried group around ``seeds`` that can be planned, and its plan.

        The group stays in the parts of the map (connected components of the known map) the seeds are
        in, and grows until it holds every robot that can move there. If the seeds are in one part, a
        search of that whole group that exhausts its space, or a robot that cannot reach its goal,
        proves that no joint plan exists (``_Unsolvable``)."""
        parts = {self._label(i) for i in seeds}
        pos = self._v.pos
        movable = {k for k, s in enumerate(self._status) if s != STOPPED and self._label(k) in parts}
        group = self._closure(seeds, deps) & movable
        radius = 2
        scale = 2 ** min(self.failures, MAX_BACKOFF)
        while True:
            full = group == movable
            members = tuple(sorted(group))
            if self._left <= 0:
                raise JointPlanFailed(f"no joint plan within the step's {STEP_BUDGET} iterations", "budget")
            try:
                return self._joint(members, (FULL_BUDGET if full else PARTIAL_BUDGET) * scale)
            except JointPlanFailed as exc:
                if full:
                    if exc.kind != "budget" and len(parts) == 1:
                        raise _Unsolvable(str(exc), members) from exc
                    raise
            group |= {
                k for k, c in enumerate(pos)
                if k in movable and any(_chebyshev(c, pos[i]) <= radius for i in group)
            }  # fmt: skip
            radius *= 2

    def _walls(self, group: Sequence[int]) -> np.ndarray:
        walls = np.zeros((self.scenario.height, self.scenario.width), dtype=bool)
        for i in group:
            walls |= self._v.belief(i) == OBSTACLE
        return walls

    def _joint(self, group: tuple[int, ...], budget: int) -> _Escape:
        """LaCAM's plan for ``group`` (shortened by LaCAM*'s continued search and ``refine``), or the
        sequential plan when LaCAM finds none or one far above the lower bound: the shorter of the two
        (LaCAM's on a tie). Spends at most ``self._left`` iterations."""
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
        budget = min(budget, self._left)
        failure: JointPlanFailed | None = None
        best: list[Config] | None = None
        try:
            best = planner.plan(budget, min(REFINE_BUDGET, self._left - budget))
        except JointPlanFailed as exc:
            failure = exc
        self._left -= planner.iterations
        if failure is not None and failure.kind != "budget":
            raise failure  # no plan exists (with the outsiders where they stand): nor a sequential one
        bound = lower_bound(planner.dist, starts)
        method = "lacam"
        if best is not None:
            best = refine(best, graph.width)
        if best is None or len(best) - 1 > SEQUENTIAL_ABOVE * bound:
            seq = sequential_plan(graph, starts, goals, max(4 * bound, 64) * len(group), SEQUENTIAL_WORK)
            if seq is not None:
                seq = refine(seq, graph.width)
                if best is None or len(seq) < len(best):
                    best, method = seq, "sequential"
        if best is None:
            raise failure if failure is not None else JointPlanFailed("no plan", "budget")
        bound = pair_bound(graph, starts, goals, planner.dist)  # recorded; the solo bound chose the method
        return _Escape(group, best, 0, bound, method)


def _chebyshev(a: Cell, b: Cell) -> int:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


def first_collision(moves: Sequence[tuple[Cell, Cell]]) -> tuple[int, int] | None:
    """The first pair (i < j) of moves ``(from, to)`` that collide (vertex, swap, diagonal crossing):
    ``mrd.validate.step_collisions``' first."""
    found = step_collisions(moves)
    return (found[0][0], found[0][1]) if found else None
