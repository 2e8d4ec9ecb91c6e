"""The paper's strawman (Fig. 1): D* Lite that treats the other robots' current cells as obstacles.

Every robot replans each step with the cells the other robots stand on at the start of the step
blocked, then all move at once. Nothing stops two robots from choosing the same free cell (the paper's
R2 planning D3), so this planner collides and deadlocks; it exists to show what the validator and the
analysis catch. The temporarily blocked robot cells are reported as AUV cells with template ``robot``
so that recordings show what each robot avoided.
"""

from __future__ import annotations

from mrd.events import StepRecord
from mrd.planner import ACTIVE, STOPPED
from mrd.planner_base import GridPlanner, StepReport


class NaivePlanner(GridPlanner):
    name = "naive"

    def decide(self, step: int) -> StepRecord:
        reports: dict[int, StepReport] = {}
        occupied = [r.pos for r in self.robots]
        for me in self.robots:
            if me.status != ACTIVE:
                continue
            t0 = self.clock()
            e0 = me.dstar.expansions
            me.clear_temp()
            discovered = me.sense(self.truth, self.scenario.sensing_radius)
            me.dstar.update()
            if not me.dstar.has_path:
                me.status = STOPPED  # no path even ignoring robots: obstacles
            else:
                for j, cell in enumerate(occupied):
                    if j != me.index:
                        me.add_temp((cell,), "robot", j)
                me.dstar.update()
            reports[me.index] = (discovered, self.clock() - t0, me.dstar.expansions - e0)
        return self.finish_step(step, reports, [], wait_reason="blocked_by_robot")
