"""What the grid planners share: one RobotAgent per robot, and turning their state into StepRecords.

A planner's ``decide(step)`` runs its per-step logic and returns the StepRecord (with every robot's
chosen next cell); ``apply(record)`` then moves all robots at once (synchronous moves).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence

from mrd.events import PATH_CAP, ConflictEvent, EscapeEvent, RobotStep, StepRecord
from mrd.grid import Cell
from mrd.planner import ACTIVE, AT_GOAL, STOPPED, RobotStatus, no_clock
from mrd.robot import RobotAgent, StartKnowledge
from mrd.scenario import Scenario

StepReport = tuple[tuple[Cell, ...], float, int]
"""Per planning robot: (cells discovered, seconds spent planning, expansions)."""


class GridPlanner(ABC):
    """The D* Lite planners' base: one ``RobotAgent`` per robot (a ``mrd.planner.Planner``)."""

    name = "base"
    capture_plans = True
    """Build ``RobotStep.planned_path`` (up to ``PATH_CAP`` argmin steps per robot and step): only a
    recorder at standard or full detail reads it, so ``iter_run(plans=False)`` turns it off."""
    capture_keys = True
    """Build ``RobotStep.keys`` (the D* Lite keys of the robots that ran UpdatePath): recorders read them,
    ``mrd run``'s summary does not, so ``iter_run(keys=False)`` leaves them None."""

    def __init__(self, scenario: Scenario, capture_fields: bool = False) -> None:
        self.clock: Callable[[], float] = no_clock
        """Times each robot's search (``RobotStep.replan_us``); the step loop sets the wall clock, so the
        planner itself never reads it (and a fixed clock makes every event deterministic)."""
        self.scenario = scenario
        self.truth = scenario.truth
        self.capture_fields = capture_fields
        start = StartKnowledge(scenario)
        self.robots = [RobotAgent(i, spec, scenario, start=start) for i, spec in enumerate(scenario.robots)]
        self._parked_steps: dict[int, tuple[tuple[object, ...], RobotStep]] = {}
        """Per parked robot, the key of its last record and the record (``finish_step``)."""

    @abstractmethod
    def decide(self, step: int) -> StepRecord:
        """Plan one step for every robot; robots do not move until ``apply``."""

    def finish_step(
        self,
        step: int,
        reports: dict[int, StepReport],
        conflicts: list[ConflictEvent],
        wait_reason: str,
        escapes: Sequence[EscapeEvent] = (),
    ) -> StepRecord:
        out = []
        parked = self._parked_steps
        for r in self.robots:
            if r.status != ACTIVE and r.forced is None and r.index not in reports and not self.capture_fields:
                # a parked robot (at its goal or stopped, not planning, not moved): its record is that of
                # the last step it was parked the same way (records are immutable; the key is all it reads)
                key = (r.status, r.pos, r.heading, r.temp_changes)
                kept = parked.get(r.index)
                if kept is None or kept[0] != key:
                    kept = parked[r.index] = (key, self._robot_step(r, (), 0.0, 0, wait_reason, False))
                out.append(kept[1])
                continue
            discovered, seconds, expansions = reports.get(r.index, ((), 0.0, 0))
            out.append(self._robot_step(r, discovered, seconds, expansions, wait_reason, r.index in reports))
        return StepRecord(step, tuple(out), tuple(conflicts), tuple(escapes))

    def _robot_step(
        self, r: RobotAgent, discovered: tuple[Cell, ...], seconds: float, expansions: int, wait_reason: str,
        reported: bool,
    ) -> RobotStep:  # fmt: skip
        """Robot ``r``'s record of this step (``reported``: it ran UpdatePath, or sensed for an escape)."""
        nxt = r.next_move()
        if r.forced is not None:  # moved by mrdstar's escape layer (or held by its guard)
            action, target = ("move", r.forced) if r.forced != r.pos else ("wait", r.pos)
            reason = "" if action == "move" else "escape"
        elif r.status == AT_GOAL:
            action, target, reason = "at_goal", r.pos, ""
        elif r.status == STOPPED:
            action, target, reason = "stopped", r.pos, ""
        elif nxt is None:
            action, target, reason = "wait", r.pos, wait_reason
        else:
            action, target, reason = "move", nxt[0], ""
        path: tuple[Cell, ...]
        if r.forced is not None:
            path = (r.pos, r.forced) if r.forced != r.pos else (r.pos,)
        elif r.status == ACTIVE and self.capture_plans:
            path = tuple(r.dstar.path(r.heading, PATH_CAP))
        elif r.status == ACTIVE:
            path = ()
        else:
            path = (r.pos,)
        return RobotStep(
            robot=r.index,
            position=r.pos,
            heading=r.heading,
            next_position=target,
            action=action,  # type: ignore[arg-type]
            wait_reason=reason,
            auvs=tuple(r.temp.values()),
            planned_path=path,
            discovered=discovered,
            keys=r.keys(expansions) if self.capture_keys and reported else None,
            replan_us=seconds * 1e6,
            g_field=r.dstar.g_field() if self.capture_fields else None,
            rhs_field=r.dstar.rhs_field() if self.capture_fields else None,
        )

    def apply(self, record: StepRecord) -> None:
        for r, rs in zip(self.robots, record.robots, strict=True):
            r.advance(rs.next_position)

    def statuses(self) -> list[RobotStatus]:
        return [r.status for r in self.robots]

    def positions(self) -> list[Cell]:
        return [r.pos for r in self.robots]

    def run_extra(self) -> dict[str, str]:
        return {}
