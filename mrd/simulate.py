"""Running a scenario with a planner: the step loop, as a generator of events for recorders.

``iter_run`` yields a ``RunStart``, one ``StepRecord`` per step and a ``RunEnd``; it does no I/O. The run
ends when every robot is at its goal or stopped (no path because of obstacles), or after
``scenario.max_steps`` steps.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from mrd.errors import MrdError
from mrd.events import Event, RunEnd, RunStart, RunStatus, StepRecord
from mrd.grid import Cell
from mrd.mrdstar import VARIANTS, variant_factory
from mrd.naive import NaivePlanner
from mrd.planner import ACTIVE, AT_GOAL, STOPPED, Planner, PlannerFactory
from mrd.planner_base import GridPlanner
from mrd.scenario import Scenario
from mrd.settings import unknown_planner


def _peer(name: str) -> PlannerFactory:
    """A factory that imports the peer adapter (and its library) only when a planner is built."""

    def make(scenario: Scenario, capture_fields: bool) -> Planner:
        from mrd.peers import make_peer_planner

        return make_peer_planner(name, scenario, capture_fields)

    return make


PLANNERS: dict[str, PlannerFactory] = {
    # MR-D* Lite's named variants (mrd.mrdstar.VARIANTS): mrdstar, mrdstar-paper, mrdstar-no-escape
    **{v.name: variant_factory(v) for v in VARIANTS},
    "naive": lambda sc, capture: NaivePlanner(sc, capture_fields=capture),
    # Peers from the optional extra `peers` (docs/peers.md), imported when first built.
    "pymapf-pibt": _peer("pymapf-pibt"),
    "pymapf-pp": _peer("pymapf-pp"),
    "pymapf-lacam": _peer("pymapf-lacam"),
}
"""Planner names accepted by ``mrd run``/``mrd record``/batch specs; plugins may register more."""


def make_planner(name: str, scenario: Scenario, capture_fields: bool = False) -> Planner:
    try:
        factory = PLANNERS[name]
    except KeyError:
        raise MrdError(unknown_planner(name, PLANNERS)) from None
    return factory(scenario, capture_fields)


def iter_run(
    scenario: Scenario,
    planner: str = "mrdstar",
    *,
    capture_fields: bool = False,
    plans: bool = True,
    keys: bool = True,
    clock: Callable[[], float] = time.perf_counter,
) -> Iterator[Event]:
    """The run as events. ``plans=False`` leaves ``RobotStep.planned_path`` empty for planning robots
    (nothing but a recorder at standard or full detail reads it, and it costs up to 64 argmins per robot
    and step); ``keys=False`` leaves ``RobotStep.keys`` None (recorders read them; ``mrd run``'s summary
    does not); trajectories, conflicts and everything else are the same."""
    p = make_planner(planner, scenario, capture_fields)
    yield from iter_planner(scenario, p, planner, plans=plans, keys=keys, clock=clock)


def iter_planner(
    scenario: Scenario,
    p: Planner,
    planner: str,
    *,
    plans: bool = True,
    keys: bool = True,
    clock: Callable[[], float] = time.perf_counter,
) -> Iterator[Event]:
    """The run of a planner already built (``iter_run`` builds it by name; ``mrd replay`` builds a
    ``mrd.replay.PathReplayer``), recorded under the name ``planner``."""
    p.capture_plans = plans
    if isinstance(p, GridPlanner):
        p.capture_keys = keys
    p.clock = clock  # the only wall-clock reads of a run: its replan times (clock=lambda: 0.0 fixes them)
    yield RunStart(
        scenario=scenario.name,
        planner=planner,
        truth=scenario.truth,
        robot_ids=tuple(r.id for r in scenario.robots),
        starts=tuple(r.start for r in scenario.robots),
        goals=tuple(r.goal for r in scenario.robots),
        description=scenario.description,
        extra=p.run_extra(),
        settings=scenario.settings,
    )
    step = 0
    while step < scenario.max_steps and ACTIVE in p.statuses():
        record = p.decide(step)
        p.apply(record)
        yield record
        step += 1
    statuses = list(p.statuses())
    reached = tuple(s == AT_GOAL for s in statuses)
    status: RunStatus = "solved" if all(reached) else "stuck" if ACTIVE not in statuses else "max_steps"
    yield RunEnd(
        steps=step,
        final_positions=tuple(p.positions()),
        reached=reached,
        status=status,
        no_path=tuple(i for i, s in enumerate(statuses) if s == STOPPED),
    )


@dataclass
class RunResult:
    start: RunStart
    end: RunEnd
    steps: list[StepRecord] = field(default_factory=list)

    @property
    def trajectories(self) -> list[list[Cell]]:
        """Cells of each robot from step 0 to the last step (T + 1 cells each)."""
        trajs: list[list[Cell]] = [[c] for c in self.start.starts]
        for rec in self.steps:
            for traj, rs in zip(trajs, rec.robots, strict=True):
                traj.append(rs.next_position)
        return trajs


def run(
    scenario: Scenario,
    planner: str = "mrdstar",
    *,
    capture_fields: bool = False,
    plans: bool = True,
    keys: bool = True,
) -> RunResult:
    """Run to the end and keep every event (for tests, the CLI and analysis of small runs); ``plans`` and
    ``keys`` as ``iter_run``."""
    events = iter_run(scenario, planner, capture_fields=capture_fields, plans=plans, keys=keys)
    start = next(events)
    assert isinstance(start, RunStart)
    steps: list[StepRecord] = []
    for ev in events:
        if isinstance(ev, StepRecord):
            steps.append(ev)
        elif isinstance(ev, RunEnd):
            return RunResult(start, ev, steps)
    raise RuntimeError("iter_run ended without RunEnd")  # pragma: no cover
