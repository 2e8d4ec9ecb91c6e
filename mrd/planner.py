"""The ``Planner`` protocol: exactly what the step loop (``mrd.simulate.iter_run``) uses of a planner.

The D* Lite planners (``mrd.planner_base.GridPlanner`` and its subclasses) and the peers
(``mrd.peers``) are separate implementations of it; neither needs the other's machinery.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal, Protocol, TypeAlias

from mrd.events import StepRecord
from mrd.grid import Cell
from mrd.scenario import Scenario

RobotStatus: TypeAlias = Literal["active", "at_goal", "stopped"]
ACTIVE: RobotStatus = "active"
AT_GOAL: RobotStatus = "at_goal"
STOPPED: RobotStatus = "stopped"
"""``stopped``: the robot gave up (no path to its goal on what it knows); the run may end ``stuck``."""


def no_clock() -> float:
    """A clock that stands still: replan times are 0 unless the step loop gives the planner a clock."""
    return 0.0


class Planner(Protocol):
    """A multi-robot planner as the step loop drives it: ``decide`` then ``apply``, once per step."""

    capture_plans: bool
    """Fill ``RobotStep.planned_path`` (only a recorder at standard or full detail reads it)."""
    clock: Callable[[], float]
    """Seconds, for ``RobotStep.replan_us``: set by the step loop (the wall clock), never read otherwise."""

    def decide(self, step: int) -> StepRecord:
        """Every robot's move for this step (robots do not move until ``apply``)."""
        ...

    def apply(self, record: StepRecord) -> None:
        """Move every robot as ``record`` says (synchronous moves)."""
        ...

    def statuses(self) -> Sequence[RobotStatus]:
        """Each robot's status, in robot order."""
        ...

    def positions(self) -> Sequence[Cell]:
        """Each robot's cell, in robot order."""
        ...

    def run_extra(self) -> dict[str, str]:
        """Settings worth recording with the run (``RunStart.extra``): template set, a peer's solve..."""
        ...


PlannerFactory: TypeAlias = Callable[[Scenario, bool], Planner]
"""``(scenario, capture_fields) -> Planner``: what ``mrd.simulate.PLANNERS`` holds."""
