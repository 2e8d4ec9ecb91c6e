"""MR-D* Lite (Fig. 40 of the paper): prioritized D* Lite with artificial untraversable vertices.

``MRDStarLite.decide`` is Fig. 40's loop for one step (lines 61-63): the escape decision first (extension
4 below), then ``update_path(r)`` for every robot that plans, in priority order (R1 first).
``update_path`` is UpdatePath (lines 30-55), each part a named call:

1. ``clear_temp``: clear the AUVs set for the robot before (line 30);
2. ``_scan_graph``: sense, repair the plan (line 31). No path now means no path because of obstacles:
   the robot stops and announces it (section 3.3);
3. ``_against_higher``: against each higher-priority robot j, from both next cells (argmin of c + g,
   lines 34-35): CST1 -> j's next cell is an AUV; CST2/CST3/CST4 -> AUVT1 of j; CST5 -> AUVT2 of j;
   crowding -> AUVT3 of j (an else-if chain, lines 36-43); then, separately, adjacent current cells ->
   j's cell (line 44); replan (line 46);
4. ``_against_lower``: against each lower-priority robot j: CST2 -> AUVT1 of j, else adjacent -> j's
   cell (lines 51-54); replan (line 55).

Then every robot moves to argmin c + g (lines 64-67, ``apply``); one that has no path because of its
AUVs waits. Lower-priority robots are seen through their plans of the previous step (they have not run
UpdatePath yet), exactly as in the pseudocode. A robot at its goal, or stopped, does not plan and its
"next cell" is its current cell.

mrd's extensions, where the paper is silent, documented in docs/decisions.md; which of them run is a
``Variant`` (``VARIANTS``: ``mrdstar`` all, ``mrdstar-no-escape`` the first three, ``mrdstar-paper``
none):

1. Parked robots (``_parked``; at their goal, or stopped with no path) have no direction of motion, so
   the conflict types and templates are not applied to them; only the adjacency rule is (their cell is
   an AUV for a neighbour). Applied literally, a parked robot's AUVT3 "front" cells stay blocked for
   ever and can shut a neighbour out of its own goal.
2. Re-check (``_settle``): the pass over the higher-priority robots (lines 33-46) sees the robot's next
   cell as it is when each pair is checked; AUVs set for a later pair can move it into a conflict with
   an earlier one. If the next cell changed during a pass, the pass is repeated (at most ``MAX_PASSES``
   in all) with the collision rules (CST1-5, adjacency), not the crowding precaution; and again if the
   checks against lower-priority robots moved the next cell.
3. Crossings (``_avoid_crossings``, inside ``_settle``): after the checks against the higher-priority
   robots, a robot whose next move would cross a higher-priority robot's diagonal move (opposite
   diagonals of one 2x2 square) makes its next cell an AUV (kind ``crossing``) and replans, until no
   crossing is left, it has no move, or 8 rounds have passed. The paper's vertex-only collision model
   does not see such crossings.
4. Escapes (``mrd.escape``): ``_escape_decision`` before the loop fixes the next cells of a group the
   priority rules keep from progressing (those robots do not run UpdatePath; the others see them as
   their highest-priority robots), ``_note_progress`` in UpdatePath feeds its stall detector, and
   ``_guard`` after the loop holds any robot whose move would still collide.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TypedDict, Unpack

from mrd.auv import PAPER_READING, AuvTemplate, TemplateSet
from mrd.conflicts import adjacent, classify, collides, crossing, cst2
from mrd.escape import STALL_STEPS, EscapeLayer, first_collision
from mrd.escape_view import EscapeDecision, EscapeView
from mrd.events import ConflictEvent, ConflictKind, EscapeEvent, StepRecord
from mrd.grid import Cell
from mrd.planner import ACTIVE, AT_GOAL, STOPPED, PlannerFactory
from mrd.planner_base import GridPlanner, StepReport
from mrd.robot import RobotAgent
from mrd.scenario import Scenario

MAX_PASSES = 4
"""Passes over the higher-priority robots per UpdatePath with ``recheck`` (the first is Fig. 40's)."""
NEAR = 3
"""Pairs farther apart than this (Chebyshev, current cells) are skipped: every rule needs the two next
cells equal or adjacent (CST1, CST4, CST5, crowding: at most 1 + 1 + 1 apart), one robot's next cell on
the other's cell (CST2, CST3), adjacent cells, or moves in one 2x2 square (crossing). A skipped pair adds
no AUV, so its ``ScanGraph`` is a no-op and results are exactly those of checking every pair."""
BLOCK = 2 * NEAR + 1
"""Side of the squares robots are bucketed by for ``_near`` (ranks are distinct, so the order of the
buckets does not matter: the robots found are sorted by rank)."""


@dataclass(frozen=True)
class Variant:
    """Which of mrd's extensions to Fig. 40 a planner runs (module docstring; docs/decisions.md).
    The paper's rules always run."""

    name: str
    """The planner name it is registered under (``mrd.simulate.PLANNERS``)."""
    parked_as_obstacles: bool = True
    """Extension 1: no conflict types for parked robots."""
    recheck: bool = True
    """Extension 2: repeat the higher-priority pass while the next cell changes."""
    avoid_crossings: bool = True
    """Extension 3: no diagonal move across a higher-priority robot's diagonal move."""
    escape: bool = True
    """Extension 4: the escape layer (``mrd.escape``)."""
    escape_after: int = STALL_STEPS
    """Steps without a new best distance before a robot counts as stuck (``escape`` only)."""
    templates: TemplateSet = PAPER_READING
    """The AUV templates (docs/auv-templates.md)."""


MRDSTAR = Variant("mrdstar")
MRDSTAR_NO_ESCAPE = Variant("mrdstar-no-escape", escape=False)
MRDSTAR_PAPER = Variant(
    "mrdstar-paper", parked_as_obstacles=False, recheck=False, avoid_crossings=False, escape=False
)
"""Fig. 40 literally: none of the extensions."""
VARIANTS = (MRDSTAR, MRDSTAR_PAPER, MRDSTAR_NO_ESCAPE)
"""The named variants, registered as planners by ``mrd.simulate``."""


class VariantChanges(TypedDict, total=False):
    """Keyword changes to a ``Variant`` (``MRDStarLite(scenario, recheck=False)``): its fields, not
    ``name``."""

    parked_as_obstacles: bool
    recheck: bool
    avoid_crossings: bool
    escape: bool
    escape_after: int
    templates: TemplateSet


def variant_factory(variant: Variant) -> PlannerFactory:
    """The planner registry's factory for ``variant``."""

    def make(scenario: Scenario, capture_fields: bool) -> MRDStarLite:
        return MRDStarLite(scenario, variant, capture_fields)

    return make


@dataclass
class _Round:
    """One step's loop over the planning robots (what every ``update_path`` of the step shares)."""

    step: int
    rank: dict[int, int]
    """Priority: the escape group first, then Fig. 40's order."""
    by_block: dict[Cell, list[RobotAgent]]
    """The robots by ``BLOCK`` x ``BLOCK`` square of the map (for ``_near``)."""
    conflicts: list[ConflictEvent]


class MRDStarLite(GridPlanner):
    name = "mrdstar"

    def __init__(
        self,
        scenario: Scenario,
        variant: Variant = MRDSTAR,
        capture_fields: bool = False,
        **changes: Unpack[VariantChanges],
    ) -> None:
        super().__init__(scenario, capture_fields)
        for r in self.robots:
            r.keep_plans = True  # among exact ties, keep the previous plan (section 3.4)
        self.variant = v = replace(variant, **changes) if changes else variant
        self.name = v.name
        self.escaper = EscapeLayer(scenario, v.escape_after) if v.escape else None

    @property
    def templates(self) -> TemplateSet:
        """The variant's AUV templates."""
        return self.variant.templates

    @property
    def recheck(self) -> bool:
        """Whether the variant re-checks (extension 2)."""
        return self.variant.recheck

    @property
    def avoid_crossings(self) -> bool:
        """Whether the variant avoids crossings (extension 3)."""
        return self.variant.avoid_crossings

    def run_extra(self) -> dict[str, str]:
        return {"templates": self.variant.templates.name}

    # ---- Fig. 40, lines 61-63: one step --------------------------------------------------------------
    def decide(self, step: int) -> StepRecord:
        """The escape decision, then UpdatePath for every planning robot, then the guard."""
        robots = self.robots
        escape = self._escape_decision(step)  # extension 4: the escape group's next cells, fixed first
        reports: dict[int, StepReport] = {i: (found, 0.0, 0) for i, found in escape.discovered.items()}
        fixed = [r for r in robots if r.forced is not None]
        planning = [r for r in robots if r.forced is None]
        by_block: dict[Cell, list[RobotAgent]] = {}
        for r in robots:
            by_block.setdefault((r.pos[0] // BLOCK, r.pos[1] // BLOCK), []).append(r)
        rnd = _Round(step, {r.index: k for k, r in enumerate(fixed + planning)}, by_block, [])
        for me in planning:
            if me.status == ACTIVE:  # line 62: s_start(i) != s_goal(i) (and not stopped)
                reports[me.index] = self.update_path(me, rnd)  # line 63
        escapes = list(escape.events)
        if self.escaper is not None:
            self._guard(step, escapes)  # extension 4: the last check before moving
        return self.finish_step(step, reports, rnd.conflicts, wait_reason="no_path_auv", escapes=escapes)

    # ---- Fig. 40, lines 30-55: UpdatePath(i) ---------------------------------------------------------
    def update_path(self, me: RobotAgent, rnd: _Round) -> StepReport:
        """UpdatePath for robot ``me`` (active, not in the escape group); its report for the step."""
        t0 = self.clock()
        e0 = me.dstar.expansions
        me.clear_temp()  # line 30
        discovered = self._scan_graph(me)  # line 31
        if not me.dstar.has_path:
            me.status = STOPPED  # no path because of obstacles: it stops for good (section 3.3)
            return (discovered, self.clock() - t0, me.dstar.expansions - e0)
        self._note_progress(me, discovered)  # extension 4: the stall detector
        near = self._near(me, rnd.by_block, rnd.rank)
        mine = rnd.rank[me.index]
        higher = [o for o in near if rnd.rank[o.index] < mine]  # lines 32-33: j = 1 : i-1
        changed = self._against_higher(me, higher, rnd.step, rnd.conflicts, first_pass=True)  # lines 34-46
        self._settle(me, higher, rnd.step, rnd.conflicts, changed)  # extensions 2 and 3
        before_lower = me.next_cell()
        lower = [o for o in near if rnd.rank[o.index] > mine]  # lines 47-48: j = i+1 : N
        self._against_lower(me, lower, rnd.step, rnd.conflicts)  # lines 49-55
        if me.next_cell() != before_lower:
            # extension 2: the lower-priority rules moved the next cell: check it against the higher ones
            # again. Every adjacent lower robot's cell is an AUV by now, so no lower rule can be undone.
            self._settle(me, higher, rnd.step, rnd.conflicts, True)
        return (discovered, self.clock() - t0, me.dstar.expansions - e0)

    def _scan_graph(self, me: RobotAgent) -> tuple[Cell, ...]:
        """Line 31, ScanGraph: sense the window (the changed edge costs, lines 21-28), then replan (29).
        Returns the obstacles found."""
        discovered = me.sense(self.truth, self.scenario.sensing_radius)
        me.dstar.update()
        return discovered

    @staticmethod
    def _apply(
        me: RobotAgent, other: RobotAgent, kind: ConflictKind, how: str, cells: tuple[Cell, ...],
        step: int, higher: int, lower: int, out: list[ConflictEvent], always_log: bool = True,
    ) -> None:  # fmt: skip
        """Set AUVs for ``me`` produced by ``other`` and log the conflict (if new, or ``always_log``)."""
        before = len(me.temp)
        added = me.add_temp(cells, how, other.index)
        new = len(me.temp) - before
        if always_log or new > 0:
            out.append(ConflictEvent(step, kind, higher, lower, me.index, how, added, new))

    @staticmethod
    def _template_cells(template: AuvTemplate, other: RobotAgent, other_next: Cell) -> tuple[Cell, ...]:
        return template.cells(other.pos, other_next, other.moving_heading(other_next))

    def _avoid_crossings(
        self, me: RobotAgent, higher: list[RobotAgent], step: int, out: list[ConflictEvent]
    ) -> bool:
        """Extension 3: no diagonal move across a higher-priority robot's diagonal move.

        Returns whether it moved the next cell (which then needs the collision re-check again).
        """
        moved = False
        for _ in range(8):  # each round removes one of at most 8 moves
            me_n = me.next_cell()
            if me_n == me.pos:
                return moved
            for other in higher:
                if crossing(other.pos, other.next_cell(), me.pos, me_n):
                    self._apply(me, other, "crossing", "cell", (me_n,), step, other.index, me.index, out)
                    me.dstar.update()
                    moved = True
                    break
            else:
                return moved
        return moved

    def _settle(
        self, me: RobotAgent, higher: list[RobotAgent], step: int, out: list[ConflictEvent], changed: bool
    ) -> None:
        """Extensions 2 and 3, re-check and crossings (docs/decisions.md), after a pass that may have
        moved the next cell: repeat the higher-priority pass while the next cell keeps changing, remove
        crossings, and re-check again if that moved the next cell; at most ``MAX_PASSES`` passes in all."""
        passes = 1
        while True:
            while self.variant.recheck and changed and passes < MAX_PASSES:
                changed = self._against_higher(me, higher, step, out, first_pass=False)
                passes += 1
            if not (self.variant.avoid_crossings and self._avoid_crossings(me, higher, step, out)):
                return
            changed = True  # a crossing AUV moved the next cell into unchecked territory
            if not self.variant.recheck or passes >= MAX_PASSES:
                return

    def _parked(self, other: RobotAgent) -> bool:
        """Extension 1: parked robots get no conflict types (docs/decisions.md); a robot the escape layer
        moves is not parked, even when it stands on its goal."""
        return self.variant.parked_as_obstacles and other.status != ACTIVE and other.forced is None

    def _against_higher(
        self, me: RobotAgent, higher: list[RobotAgent], step: int, out: list[ConflictEvent], first_pass: bool
    ) -> bool:
        """One pass of lines 33-46 for robot ``me``; True if its next cell changed during it.

        Later passes (the ``recheck`` extension) skip the crowding rule and log a conflict only when it
        adds new AUV cells.
        """
        t_tpl = self.variant.templates
        changed = False
        for other in higher:
            j, i = other.index, me.index
            me_n, o_n = me.next_cell(), other.next_cell()  # lines 34-35
            kind = None if self._parked(other) else classify(other.pos, o_n, me.pos, me_n)
            if kind == "crowding" and not first_pass:
                kind = None  # a precaution, not a collision: re-applying it breaks the CST1 cue (Fig. 33)
            rule: tuple[str, tuple[Cell, ...]] | None = None
            if kind == "CST1":  # line 37
                rule = ("cell", (o_n,))
            elif kind in ("CST2", "CST3", "CST4"):  # line 39
                rule = ("AUVT1", self._template_cells(t_tpl.auvt1, other, o_n))
            elif kind == "CST5":  # line 41
                rule = ("AUVT2", self._template_cells(t_tpl.auvt2, other, o_n))
            elif kind == "crowding":  # line 43
                rule = ("AUVT3", self._template_cells(t_tpl.auvt3, other, o_n))
            if kind is not None and rule is not None:
                self._apply(me, other, kind, rule[0], rule[1], step, j, i, out, first_pass)
            if adjacent(me.pos, other.pos):  # lines 44-45
                self._apply(me, other, "adjacent", "cell", (other.pos,), step, j, i, out, first_pass)
            me.dstar.update()  # line 46
            if me.next_cell() != me_n:
                changed = True
        return changed

    def _against_lower(
        self, me: RobotAgent, lower: list[RobotAgent], step: int, out: list[ConflictEvent]
    ) -> None:
        """Lines 49-55 for robot ``me``: CST2 or adjacency with each lower-priority robot."""
        t_tpl = self.variant.templates
        for other in lower:
            me_n, o_n = me.next_cell(), other.next_cell()  # lines 49-50
            i, j = me.index, other.index
            if not self._parked(other) and cst2(me.pos, me_n, other.pos, o_n):  # line 51
                cells = self._template_cells(t_tpl.auvt1, other, o_n)
                self._apply(me, other, "CST2", "AUVT1", cells, step, i, j, out)  # line 52
            elif adjacent(me.pos, other.pos):  # line 53
                self._apply(me, other, "adjacent", "cell", (other.pos,), step, i, j, out)  # line 54
            me.dstar.update()  # line 55

    @staticmethod
    def _near(
        me: RobotAgent, by_block: dict[Cell, list[RobotAgent]], rank: dict[int, int]
    ) -> list[RobotAgent]:
        """The other robots within ``NEAR`` of ``me``, in priority order (a 7x7 window, whatever N is: the
        window meets at most 2 x 2 blocks of ``by_block``)."""
        x, y = me.pos
        out = [
            o
            for by in range((y - NEAR) // BLOCK, (y + NEAR) // BLOCK + 1)
            for bx in range((x - NEAR) // BLOCK, (x + NEAR) // BLOCK + 1)
            for o in by_block.get((bx, by), ())
            if o is not me and abs(o.pos[0] - x) <= NEAR and abs(o.pos[1] - y) <= NEAR
        ]
        out.sort(key=lambda o: rank[o.index])
        return out

    # ---- extension 4: the escape layer's decision, applied here ---------------------------------------
    def _escape_decision(self, step: int) -> EscapeDecision:
        """Ask the escape layer (a pure decision over a view of the robots) and apply its answer: the
        group's next cells (``RobotAgent.forced``; a guard hold of the last step ends here) and the
        robots it stopped. It may ask, while it searches, for the two named effects below."""
        if self.escaper is None:
            return EscapeDecision({}, {}, (), ())
        robots = self.robots
        view = EscapeView(
            pos=[r.pos for r in robots],
            goal=[r.goal for r in robots],
            status=[r.status for r in robots],
            belief=lambda i: robots[i].belief,
            sense=self.sense_in_place,
            release=self.release,
        )
        decision = self.escaper.decide(step, view)
        for r in robots:
            r.forced = decision.forced.get(r.index)
        for i in decision.stopped:
            robots[i].status = STOPPED
        return decision

    def sense_in_place(self, i: int) -> tuple[Cell, ...]:
        """For the escape layer: robot i senses where it stands (a group robot, not running line 31)."""
        return self.robots[i].sense(self.truth, self.scenario.sensing_radius)

    def release(self, i: int, lookahead: int) -> tuple[frozenset[int], list[Cell]]:
        """For the escape layer: robot i drops its AUVs (line 30, out of turn) and replans, because it is
        about to join an escape group, which plans without them. Returns the robots its AUVs came from
        and the first ``lookahead`` cells of its AUV-free path (the wait-for graph's edges)."""
        r = self.robots[i]
        sources = frozenset(a.source for a in r.temp.values())
        r.clear_temp()
        r.dstar.update()
        return sources, r.dstar.path(r.heading, lookahead)

    def _note_progress(self, me: RobotAgent, discovered: tuple[Cell, ...]) -> None:
        """The escape layer's stall detector: ``me``'s AUV-free distance right after line 31."""
        if self.escaper is not None:
            self.escaper.note_distance(me.index, me.dstar.path_cost, bool(discovered))

    def _guard(self, step: int, escapes: list[EscapeEvent]) -> None:
        """The last check before moving (escape layer only): a robot whose move would collide waits.

        Nothing in the rules above should let one through; if one does, it is held and logged rather
        than moved into a collision. Waiting is always safe: no robot enters a cell another stands on
        unless both are in the escape group."""
        while True:
            moves = [(r.pos, r.next_cell()) for r in self.robots]
            hit = first_collision(moves) if collides(moves) else None  # the screen first: hits are rare
            if hit is None:
                return
            i, j = hit
            movers = [k for k in (j, i) if self.robots[k].next_cell() != self.robots[k].pos]
            if not movers:
                return  # both stay: they already share a cell (duplicate starts); holding cannot help
            k = next((m for m in movers if self.robots[m].forced is None), movers[0])
            self.robots[k].forced = self.robots[k].pos
            escapes.append(EscapeEvent(step, "guard", k, "collision", (), (i, j)))  # group: both robots

    def apply(self, record: StepRecord) -> None:
        """Lines 64-67: every robot moves. The escape group's statuses follow their cells (it moves robots
        off and onto their goals), then the escape layer advances its plan."""
        before = self.positions()
        group = self.escaper.group if self.escaper is not None else ()
        super().apply(record)
        for i in group:
            r = self.robots[i]
            r.status = AT_GOAL if r.pos == r.goal else ACTIVE
        if self.escaper is not None:
            self.escaper.after_apply(before, self.positions())
