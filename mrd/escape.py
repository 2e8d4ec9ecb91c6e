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
  Chebyshev radius) up to all robots, where the budget is largest; it stops growing at the first plan.
* **Concurrent.** Independent groups escape at the same time, each with its own plan
  (``EscapeLayer.escapes``); a group that comes within ``MARGIN`` of a running one, or whose plan
  collides with its plan, absorbs it and the two are planned as one (``mrd.escape_groups``).
* **Execute.** The group's next cells are fixed before MR-D* Lite runs for the others, who see the groups
  as their highest-priority robots (so their rules avoid it), and a group robot never enters a cell an
  outsider stands on. A robot in the way joins the group and the plan is made again; so does a plan
  crossed by a newly sensed obstacle.

The layer is a decision, not an actor: ``EscapeLayer.decide`` reads the robots through an ``EscapeView``
and returns an ``EscapeDecision`` (the group's next cells, what it sensed, its events, the robots it
stops) that ``MRDStarLite.decide`` applies; the two things it needs done to a robot while it searches
(sense where it stands; drop its AUVs and replan) are the planner's named methods, passed in the view.

Why it ends: an escape ends with its whole group at its goals, and outside escapes MR-D* Lite never
moves a robot that is at its goal, so every escape leaves at least one more robot (its trigger) at its
goal than before (an escape absorbed into another is replaced by one whose group holds its own):
at most N escapes. A robot outside escapes gets closer every ``stall_steps`` steps or
triggers one. Moves are reversible under the validator's rules, so a configuration reached from a
solvable start is solvable, and the all-robot LaCAM, being complete, then finds a plan.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mrd.escape_groups import MARGIN, MAX_BACKOFF, Escape, EscapeSearch, Unsolvable, chebyshev
from mrd.escape_groups import STALL_STEPS as STALL_STEPS
from mrd.escape_view import EscapeDecision, EscapeView
from mrd.events import EscapeEvent
from mrd.grid import Cell
from mrd.lacam import JointPlanFailed
from mrd.planner import ACTIVE, STOPPED, RobotStatus
from mrd.scenario import Scenario
from mrd.validate import step_collisions

STEP_BUDGET = 4_000_000
"""Robot-iterations one step may spend on escape searches in all (every group tried, refinement
included), whatever the backoff: the time of a step is bounded. A LaCAM iteration builds one
configuration, which costs in proportion to the group's size, so it counts as
``max(group size, mrd.escape_groups.MIN_ITERATION_COST)`` robot-iterations (400,000 iterations for a
group of up to 10, 20,000 for 200). A search it stops is reported as ``budget``, not as a missing plan."""
_EPS = 1e-9


class EscapeLayer(EscapeSearch):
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
        self.escapes: list[Escape] = []
        """The running escapes, oldest first: disjoint groups whose plans do not collide."""
        self._left = self._budget = STEP_BUDGET
        """Robot-iterations left to this step's escape searches."""
        self._components = None
        self._discovered = {}
        """Cells the groups' robots discovered this step (they sense as they move)."""
        self._w = scenario.width
        self._status: list[RobotStatus] = []
        """The robots' statuses, with this step's decisions (robots stopped) applied."""
        self._stopped: list[int] = []

    # ---- bookkeeping -----------------------------------------------------------------------------
    def in_group(self, i: int) -> bool:
        return any(i in e.group for e in self.escapes)

    @property
    def group(self) -> tuple[int, ...]:
        """The robots the running escapes move, in index order (none when there is none)."""
        return tuple(sorted(i for e in self.escapes for i in e.group))

    def note_distance(self, i: int, distance: float, discovered: bool) -> None:
        """Robot i's AUV-free distance to its goal at the start of its UpdatePath this step."""
        if discovered or distance < self.best[i] - _EPS:
            self.best[i] = distance
            self.stall[i] = 0
            self.moved[i] = False
        else:
            self.stall[i] += 1

    # ---- the step ----------------------------------------------------------------------------------
    def decide(self, step: int, view: EscapeView) -> EscapeDecision:
        """Before MR-D* Lite: keep, repair or start escapes, and their groups' next cells."""
        self._v = view
        self._status = list(view.status)
        self._stopped = []
        self._discovered = {}
        self._left = self._budget = STEP_BUDGET
        events: list[EscapeEvent] = []
        for esc in list(self.escapes):
            self._sense(esc.group)
        for esc in list(self.escapes):
            if esc in self.escapes:  # (an earlier repair may have absorbed or parked it)
                self._repair(step, esc, events)
        inside = set(self.group)
        stalled = [
            i for i, s in enumerate(self._status)
            if s == ACTIVE and i not in inside and self.stall[i] >= self.stall_steps
        ]  # fmt: skip
        if stalled:
            self._start(step, stalled, events)
        forced: dict[int, Cell] = {}
        for esc in self.escapes:
            nxt = esc.plan[esc.k + 1]
            forced.update((i, self._cell(nxt[m])) for m, i in enumerate(esc.group))
            if esc.k + 2 == len(esc.plan):
                events.append(
                    EscapeEvent(
                        step, "done", -1, "at goals", (), esc.group, len(esc.plan) - 1, esc.bound, esc.method
                    )
                )
        return EscapeDecision(forced, self._discovered, tuple(events), tuple(self._stopped))

    def after_apply(self, before: Sequence[Cell], after: Sequence[Cell]) -> None:
        """After the robots moved (``before`` -> ``after``): advance the plans, end the finished escapes."""
        for i, (a, b) in enumerate(zip(before, after, strict=True)):
            if a != b:
                self.moved[i] = True
        for esc in list(self.escapes):
            esc.k += 1
            if esc.k + 1 == len(esc.plan):
                for i in esc.group:
                    self.stall[i] = 0
                    self.best[i] = math.inf
                self.escapes.remove(esc)

    # ---- starting, repairing, failing ---------------------------------------------------------------
    def _start(self, step: int, stalled: list[int], events: list[EscapeEvent]) -> None:
        """Stalled robots by cluster: robots of one part of the map (connected component) whose first
        groups (``GROUP_DEPTH`` hops of the wait-for graph) meet or come within ``MARGIN``, clusters in
        the order of their lowest robot. Each is planned on its own, beside the running escapes."""
        deps = {i: self._waits_for(i) for i in stalled}
        reach = {i: self._closure({i}, deps) for i in stalled}
        pos = self._v.pos
        clusters: list[list[int]] = []
        for i in stalled:
            near = [
                c for c in clusters
                if self._label(c[0]) == self._label(i)
                and any(chebyshev_sets(reach[i], reach[j], pos) for j in c)
            ]  # fmt: skip
            merged = [i] + [j for c in near for j in c]
            clusters = [c for c in clusters if c not in near] + [sorted(merged)]
        for cluster in sorted(clusters):
            if any(self.in_group(i) for i in cluster):
                continue  # an earlier cluster's plan took it in
            cluster = [i for i in cluster if self._status[i] == ACTIVE]
            if cluster:  # (an earlier cluster's unsolvable group may have stopped it)
                self._start_cluster(step, cluster, deps, events)

    def _start_cluster(
        self, step: int, stalled: list[int], deps: dict[int, tuple[int, ...]], events: list[EscapeEvent]
    ) -> None:
        trigger = stalled[0]
        chain, cause = self._chain(trigger, deps)
        try:
            esc, absorbed = self._plan_apart(set(stalled), deps)
        except Unsolvable as exc:
            self._park(step, trigger, exc, events)
            return
        except JointPlanFailed as exc:
            self._fail(step, sorted(stalled), stalled, exc, events)
            return
        self._replace(absorbed, esc)
        events.append(
            EscapeEvent(
                step, "start", trigger, cause, chain, esc.group, len(esc.plan) - 1, esc.bound, esc.method
            )
        )
        for i in stalled:
            self.stall[i] = 0

    def _replace(self, absorbed: list[Escape], esc: Escape) -> None:
        """``esc`` runs from now on, instead of the escapes it absorbed (a plan of no step: it is done)."""
        self.escapes = [e for e in self.escapes if e not in absorbed] + ([esc] if len(esc.plan) > 1 else [])

    def _repair(self, step: int, esc: Escape, events: list[EscapeEvent]) -> None:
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
        others = self.escapes
        self.escapes = [e for e in others if e is not esc]  # it is planned again: not one of the others
        try:
            new, absorbed = self._plan_apart(seeds, {})
        except Unsolvable as exc:
            self._park(step, trigger, exc, events)
            return
        except JointPlanFailed as exc:
            self._fail(step, sorted(seeds), list(esc.group), exc, events)
            return
        self._replace(absorbed, new)
        events.append(
            EscapeEvent(
                step, "replan", trigger, cause, (), new.group, len(new.plan) - 1, new.bound, new.method
            )
        )

    def _crosses_walls(self, esc: Escape) -> bool:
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

    def _fail(
        self,
        step: int,
        group: list[int],
        reset: list[int],
        exc: JointPlanFailed,
        events: list[EscapeEvent],
    ) -> None:
        """No plan: the robots go on with MR-D* Lite (a repaired escape's too: it is already out of
        ``escapes``; the other escapes run on), and the stalled robots try again later."""
        self.failures += 1
        backoff = 2 ** min(self.failures, MAX_BACKOFF) - 1
        for i in reset:
            self.stall[i] = -self.stall_steps * backoff  # the next try waits 2, 4, 8, ... windows
        why = f"budget: {exc}" if exc.kind == "budget" else str(exc)
        events.append(EscapeEvent(step, "failed", reset[0] if reset else -1, why, (), tuple(group), 0))

    def _park(self, step: int, trigger: int, exc: Unsolvable, events: list[EscapeEvent]) -> None:
        """A group proven unsolvable: reported once; its robots off their goals stop for good (an escape
        with robots in it ends here)."""
        inside = set(exc.group)
        self.escapes = [e for e in self.escapes if not inside & set(e.group)]
        for i in exc.group:
            if self._v.pos[i] != self._v.goal[i]:  # (the others are at their goals: status at_goal)
                self._status[i] = STOPPED
                self._stopped.append(i)
        events.append(EscapeEvent(step, "failed", trigger, f"unsolvable: {exc}", (), exc.group, 0))


def chebyshev_sets(a: set[int], b: set[int], pos: Sequence[Cell]) -> bool:
    """Do robots of ``a`` and ``b`` share a robot or stand within ``MARGIN`` of each other?"""
    return bool(a & b) or any(chebyshev(pos[i], pos[j]) <= MARGIN for i in a for j in b)


def first_collision(moves: Sequence[tuple[Cell, Cell]]) -> tuple[int, int] | None:
    """The first pair (i < j) of moves ``(from, to)`` that collide (vertex, swap, diagonal crossing):
    ``mrd.validate.step_collisions``' first."""
    found = step_collisions(moves)
    return (found[0][0], found[0][1]) if found else None
