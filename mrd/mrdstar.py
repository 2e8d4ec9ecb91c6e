"""MR-D* Lite (Fig. 40 of the paper): prioritized D* Lite with artificial untraversable vertices.

Each step, robots in priority order (R1 first) run UpdatePath (lines 30-55):

1. clear the AUVs set for the robot before (line 30);
2. ScanGraph: sense, repair the plan (line 31). No path now means no path because of obstacles: the
   robot stops and announces it (section 3.3);
3. against each higher-priority robot j, from both next cells (argmin of c + g, lines 34-35):
   CST1 -> j's next cell is an AUV; CST2/CST3/CST4 -> AUVT1 of j; CST5 -> AUVT2 of j; crowding ->
   AUVT3 of j (an else-if chain, lines 36-43); then, separately, adjacent current cells -> j's cell
   (line 44); replan (line 46);
4. against each lower-priority robot j: CST2 -> AUVT1 of j, else adjacent -> j's cell (lines 51-54);
   replan (line 55).

Three decisions where the paper is silent, on by default and documented in docs/decisions.md (planner
``mrdstar-paper`` runs with none of them):

* Parked robots (at their goal, or stopped with no path) have no direction of motion, so the conflict
  types and templates are not applied to them; only the adjacency rule is (their cell is an AUV for a
  neighbour). Applied literally, a parked robot's AUVT3 "front" cells stay blocked for ever and can
  shut a neighbour out of its own goal.
* Re-check: the pass over the higher-priority robots (lines 33-46) sees the robot's next cell as it is
  when each pair is checked; AUVs set for a later pair can move it into a conflict with an earlier one.
  If the next cell changed during a pass, the pass is repeated (at most ``MAX_PASSES`` in all) with the
  collision rules (CST1-5, adjacency), not the crowding precaution; and again if the checks against
  lower-priority robots moved the next cell.
* Crossings: after the checks against the higher-priority robots, a robot whose next move would cross a
  higher-priority robot's diagonal move (opposite diagonals of one 2x2 square) makes its next cell an
  AUV (kind ``crossing``) and replans, until no crossing is left, it has no move, or 8 rounds have
  passed. The paper's vertex-only collision model does not see such crossings.

Then every robot moves to argmin c + g (lines 64-67); one that has no path because of its AUVs waits.
Lower-priority robots are seen through their plans of the previous step (they have not run UpdatePath
yet), exactly as in the pseudocode. A robot at its goal, or stopped, does not plan and its "next cell" is
its current cell.
"""

from __future__ import annotations

from mrd.auv import PAPER_READING, AuvTemplate, TemplateSet
from mrd.conflicts import adjacent, classify, crossing, cst2
from mrd.escape import STALL_STEPS, EscapeLayer, first_collision
from mrd.events import ConflictEvent, ConflictKind, EscapeEvent, StepRecord
from mrd.grid import Cell
from mrd.planner import ACTIVE, STOPPED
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


class MRDStarLite(GridPlanner):
    name = "mrdstar"

    def __init__(
        self,
        scenario: Scenario,
        templates: TemplateSet = PAPER_READING,
        capture_fields: bool = False,
        avoid_crossings: bool = True,
        parked_as_obstacles: bool = True,
        recheck: bool = True,
        escape: bool = True,
        escape_after: int = STALL_STEPS,
    ) -> None:
        super().__init__(scenario, capture_fields)
        for r in self.robots:
            r.keep_plans = True  # among exact ties, keep the previous plan (section 3.4)
        self.templates = templates
        self.avoid_crossings = avoid_crossings
        self.parked_as_obstacles = parked_as_obstacles
        self.recheck = recheck
        self.escaper = EscapeLayer(self.robots, scenario, escape_after) if escape else None

    def run_extra(self) -> dict[str, str]:
        return {"templates": self.templates.name}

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
        """mrd's extension: no diagonal move across a higher-priority robot's diagonal move.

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
        """The re-check and crossing extensions (docs/decisions.md) after a pass that may have moved the
        next cell: repeat the higher-priority pass while the next cell keeps changing, remove crossings,
        and re-check again if that moved the next cell; at most ``MAX_PASSES`` passes in all."""
        passes = 1
        while True:
            while self.recheck and changed and passes < MAX_PASSES:
                changed = self._against_higher(me, higher, step, out, first_pass=False)
                passes += 1
            if not (self.avoid_crossings and self._avoid_crossings(me, higher, step, out)):
                return
            changed = True  # a crossing AUV moved the next cell into unchecked territory
            if not self.recheck or passes >= MAX_PASSES:
                return

    def _parked(self, other: RobotAgent) -> bool:
        """Parked robots get no conflict types (docs/decisions.md); a robot the escape layer moves is
        not parked, even when it stands on its goal."""
        return self.parked_as_obstacles and other.status != ACTIVE and other.forced is None

    def _against_higher(
        self, me: RobotAgent, higher: list[RobotAgent], step: int, out: list[ConflictEvent], first_pass: bool
    ) -> bool:
        """One pass of lines 33-46 for robot ``me``; True if its next cell changed during it.

        Later passes (the ``recheck`` extension) skip the crowding rule and log a conflict only when it
        adds new AUV cells.
        """
        t_tpl = self.templates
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

    def decide(self, step: int) -> StepRecord:
        robots = self.robots
        t_tpl = self.templates
        conflicts: list[ConflictEvent] = []
        escapes: list[EscapeEvent] = []
        reports: dict[int, StepReport] = {}
        fixed: list[RobotAgent] = []
        if self.escaper is not None:
            for i, found in self.escaper.prepare(step, escapes).items():
                reports[i] = (found, 0.0, 0)
            fixed = [r for r in robots if r.forced is not None]
        planning = [r for r in robots if r.forced is None]
        rank = {r.index: k for k, r in enumerate(fixed + planning)}  # the escape group first, then Fig. 40's
        by_cell: dict[Cell, list[RobotAgent]] = {}
        for r in robots:
            by_cell.setdefault(r.pos, []).append(r)
        for me in planning:
            if me.status != ACTIVE:
                continue
            t0 = self.clock()
            e0 = me.dstar.expansions
            me.clear_temp()  # line 30
            discovered = me.sense(self.truth, self.scenario.sensing_radius)  # line 31
            me.dstar.update()
            if not me.dstar.has_path:
                me.status = STOPPED
                reports[me.index] = (discovered, self.clock() - t0, me.dstar.expansions - e0)
                continue
            if self.escaper is not None:
                self.escaper.note_distance(me.index, me.dstar.path_cost, bool(discovered))
            near = self._near(me, by_cell, rank)
            mine = rank[me.index]
            higher = [o for o in near if rank[o.index] < mine]
            changed = self._against_higher(me, higher, step, conflicts, first_pass=True)  # lines 33-46
            self._settle(me, higher, step, conflicts, changed)
            before_lower = me.next_cell()
            for other in (o for o in near if rank[o.index] > mine):  # lines 47-55: lower-priority robots
                me_n, o_n = me.next_cell(), other.next_cell()
                i, j = me.index, other.index
                if not self._parked(other) and cst2(me.pos, me_n, other.pos, o_n):
                    cells = self._template_cells(t_tpl.auvt1, other, o_n)
                    self._apply(me, other, "CST2", "AUVT1", cells, step, i, j, conflicts)
                elif adjacent(me.pos, other.pos):
                    self._apply(me, other, "adjacent", "cell", (other.pos,), step, i, j, conflicts)
                me.dstar.update()  # line 55
            if me.next_cell() != before_lower:
                # the lower-priority rules moved the next cell: check it against the higher ones again.
                # Every adjacent lower robot's cell is an AUV by now, so no lower rule can be undone.
                self._settle(me, higher, step, conflicts, True)
            reports[me.index] = (discovered, self.clock() - t0, me.dstar.expansions - e0)
        if self.escaper is not None:
            self._guard(step, escapes)
        return self.finish_step(step, reports, conflicts, wait_reason="no_path_auv", escapes=escapes)

    @staticmethod
    def _near(
        me: RobotAgent, by_cell: dict[Cell, list[RobotAgent]], rank: dict[int, int]
    ) -> list[RobotAgent]:
        """The other robots within ``NEAR`` of ``me``, in priority order (a 7x7 window, whatever N is)."""
        x, y = me.pos
        out = [
            o
            for yy in range(y - NEAR, y + NEAR + 1)
            for xx in range(x - NEAR, x + NEAR + 1)
            for o in by_cell.get((xx, yy), ())
            if o is not me
        ]
        out.sort(key=lambda o: rank[o.index])
        return out

    def _guard(self, step: int, escapes: list[EscapeEvent]) -> None:
        """The last check before moving (escape layer only): a robot whose move would collide waits.

        Nothing in the rules above should let one through; if one does, it is held and logged rather
        than moved into a collision. Waiting is always safe: no robot enters a cell another stands on
        unless both are in the escape group."""
        while True:
            hit = first_collision([(r.pos, r.next_cell()) for r in self.robots])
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
        before = [r.pos for r in self.robots]
        super().apply(record)
        if self.escaper is not None:
            self.escaper.after_apply(before)
