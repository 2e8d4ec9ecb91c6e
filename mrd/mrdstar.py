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

Two decisions where the paper is silent, on by default and documented in docs/decisions.md (planner
``mrdstar-paper`` runs with neither):

* Parked robots (at their goal, or stopped with no path) have no direction of motion, so the conflict
  types and templates are not applied to them; only the adjacency rule is (their cell is an AUV for a
  neighbour). Applied literally, a parked robot's AUVT3 "front" cells stay blocked for ever and can
  shut a neighbour out of its own goal.
* Crossings: after the checks against the
higher-priority robots, a robot whose next move would cross a higher-priority robot's diagonal move
(opposite diagonals of one 2x2 square) makes its next cell an AUV (kind ``crossing``) and replans,
until no crossing is left or it has no move. The paper's vertex-only collision model does not see such
crossings.

Then every robot moves to argmin c + g (lines 64-67); one that has no path because of its AUVs waits.
Lower-priority robots are seen through their plans of the previous step (they have not run UpdatePath
yet), exactly as in the pseudocode. A robot at its goal, or stopped, does not plan and its "next cell" is
its current cell.
"""

from __future__ import annotations

import time

from mrd.auv import PAPER_READING, AuvTemplate, TemplateSet
from mrd.conflicts import adjacent, classify, crossing, cst2
from mrd.events import ConflictEvent, ConflictKind, StepRecord
from mrd.grid import Cell
from mrd.planner_base import GridPlanner, StepReport
from mrd.robot import ACTIVE, STOPPED, RobotAgent
from mrd.scenario import Scenario


class MRDStarLite(GridPlanner):
    name = "mrdstar"

    def __init__(
        self,
        scenario: Scenario,
        templates: TemplateSet = PAPER_READING,
        capture_fields: bool = False,
        avoid_crossings: bool = True,
        parked_as_obstacles: bool = True,
    ) -> None:
        super().__init__(scenario, capture_fields)
        self.templates = templates
        self.avoid_crossings = avoid_crossings
        self.parked_as_obstacles = parked_as_obstacles

    @staticmethod
    def _apply(
        me: RobotAgent, other: RobotAgent, kind: ConflictKind, how: str, cells: tuple[Cell, ...],
        step: int, higher: int, lower: int, out: list[ConflictEvent],
    ) -> None:  # fmt: skip
        """Set AUVs for ``me`` produced by ``other`` and log the conflict."""
        added = me.add_temp(cells, how, other.index)
        out.append(ConflictEvent(step, kind, higher, lower, me.index, how, added))

    @staticmethod
    def _template_cells(template: AuvTemplate, other: RobotAgent, other_next: Cell) -> tuple[Cell, ...]:
        return template.cells(other.pos, other_next, other.moving_heading(other_next))

    def _avoid_crossings(self, me: RobotAgent, i: int, step: int, out: list[ConflictEvent]) -> None:
        """mrd's extension: no diagonal move across a higher-priority robot's diagonal move."""
        for _ in range(8):  # each round removes one of at most 8 moves
            me_n = me.next_cell()
            if me_n == me.pos:
                return
            for j in range(i):
                other = self.robots[j]
                if crossing(other.pos, other.next_cell(), me.pos, me_n):
                    self._apply(me, other, "crossing", "cell", (me_n,), step, j, i, out)
                    me.dstar.update()
                    break
            else:
                return

    def decide(self, step: int) -> StepRecord:
        robots = self.robots
        t_tpl = self.templates
        conflicts: list[ConflictEvent] = []
        reports: dict[int, StepReport] = {}
        for i, me in enumerate(robots):
            if me.status != ACTIVE:
                continue
            t0 = time.perf_counter()
            e0 = me.dstar.expansions
            me.clear_temp()  # line 30
            discovered = me.sense(self.truth, self.scenario.sensing_radius)  # line 31
            me.dstar.update()
            if not me.dstar.has_path:
                me.status = STOPPED
                reports[i] = (discovered, time.perf_counter() - t0, me.dstar.expansions - e0)
                continue
            for j in range(i):  # lines 33-46: against higher-priority robots
                other = robots[j]
                me_n, o_n = me.next_cell(), other.next_cell()
                parked = self.parked_as_obstacles and other.status != ACTIVE
                kind = None if parked else classify(other.pos, o_n, me.pos, me_n)
                if kind == "CST1":
                    self._apply(me, other, kind, "cell", (o_n,), step, j, i, conflicts)
                elif kind in ("CST2", "CST3", "CST4"):
                    cells = self._template_cells(t_tpl.auvt1, other, o_n)
                    self._apply(me, other, kind, "AUVT1", cells, step, j, i, conflicts)
                elif kind == "CST5":
                    cells = self._template_cells(t_tpl.auvt2, other, o_n)
                    self._apply(me, other, kind, "AUVT2", cells, step, j, i, conflicts)
                elif kind == "crowding":
                    cells = self._template_cells(t_tpl.auvt3, other, o_n)
                    self._apply(me, other, kind, "AUVT3", cells, step, j, i, conflicts)
                if adjacent(me.pos, other.pos):  # line 44
                    self._apply(me, other, "adjacent", "cell", (other.pos,), step, j, i, conflicts)
                me.dstar.update()  # line 46
            if self.avoid_crossings:
                self._avoid_crossings(me, i, step, conflicts)
            for j in range(i + 1, len(robots)):  # lines 47-55: against lower-priority robots
                other = robots[j]
                me_n, o_n = me.next_cell(), other.next_cell()
                parked = self.parked_as_obstacles and other.status != ACTIVE
                if not parked and cst2(me.pos, me_n, other.pos, o_n):
                    cells = self._template_cells(t_tpl.auvt1, other, o_n)
                    self._apply(me, other, "CST2", "AUVT1", cells, step, i, j, conflicts)
                elif adjacent(me.pos, other.pos):
                    self._apply(me, other, "adjacent", "cell", (other.pos,), step, i, j, conflicts)
                me.dstar.update()  # line 55
            reports[i] = (discovered, time.perf_counter() - t0, me.dstar.expansions - e0)
        return self.finish_step(step, reports, conflicts, wait_reason="no_path_auv")
