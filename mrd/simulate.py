"""Running a scenario with a planner: the step loop, as a generator of events for recorders.

``iter_run`` yields a ``RunStart``, one ``StepRecord`` per step and a ``RunEnd``; it does no I/O. The run
ends when every robot is at its goal or stopped (no path because of obstacles), or after
``scenario.max_steps`` steps.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from mrd.errors import MrdError
from mrd.events import Event, RunEnd, RunStart, StepRecord
from mrd.grid import Cell
from mrd.mrdstar import MRDStarLite
from mrd.naive import NaivePlanner
from mrd.planner_base import GridPlanner
from mrd.robot import ACTIVE, AT_GOAL, STOPPED
from mrd.scenario import Scenario

PlannerFactory = Callable[[Scenario, bool], GridPlanner]

PLANNERS: dict[str, PlannerFactory] = {
    "mrdstar": lambda sc, capture: MRDStarLite(sc, capture_fields=capture),
    "mrdstar-paper": lambda sc, capture: MRDStarLite(
        sc,
        capture_fields=capture,
        avoid_crossings=False,
        parked_as_obstacles=False,
        recheck=False,
        escape=False,
    ),
    # mrdstar with its escape layer switched off (docs/decisions.md): the paper's rules + 3 extensions
    "mrdstar-no-escape": lambda sc, capture: MRDStarLite(sc, capture_fields=capture, escape=False),
    "naive": lambda sc, capture: NaivePlanner(sc, capture_fields=capture),
    # Peers from the optional extra `peers` (docs/peers.md): make_planner imports mrd.peers on demand.
    "pymapf-pibt": lambda sc, capture: make_planner("pymapf-pibt", sc, capture),
    "pymapf-pp": lambda sc, capture: make_planner("pymapf-pp", sc, capture),
    "pymapf-lacam": lambda sc, capture: make_planner("pymapf-lacam", sc, capture),
}
"""Planner names accepted by ``mrd run``/``mrd record``; adapters may register more."""


def make_planner(name: str, scenario: Scenario, capture_fields: bool = False) -> GridPlanner:
    if name.startswith("pymapf-") and name in PLANNERS:
        from mrd.peers import make_peer_planner  # imports pymapf only when a planner is built

        return make_peer_planner(name, scenario, capture_fields)
    try:
        factory = PLANNERS[name]
    except KeyError:
        raise MrdError(f"unknown planner {name!r} (choose from: {', '.join(sorted(PLANNERS))})") from None
    return factory(scenario, capture_fields)


def planner_extra(p: GridPlanner) -> dict[str, str]:
    """Planner settings worth recording with the run (template set; a peer solver's status)."""
    extra: dict[str, str] = {}
    if isinstance(p, MRDStarLite):
        extra["templates"] = p.templates.name
    extra.update({str(k): str(v) for k, v in getattr(p, "run_extra", {}).items()})
    return extra


def iter_run(
    scenario: Scenario, planner: str = "mrdstar", *, capture_fields: bool = False, plans: bool = True
) -> Iterator[Event]:
    """The run as events. ``plans=False`` leaves ``RobotStep.planned_path`` empty for planning robots
    (nothing but a recorder at standard or full detail reads it, and it costs up to 64 argmins per robot
    and step); trajectories, conflicts and everything else are the same."""
    p = make_planner(planner, scenario, capture_fields)
    p.capture_plans = plans
    yield RunStart(
        scenario=scenario.name,
        planner=planner,
        seed=scenario.seed,
        cost=scenario.cost,
        corner_cutting=scenario.corner_cutting,
        sensing_radius=scenario.sensing_radius,
        max_steps=scenario.max_steps,
        truth=scenario.truth,
        robot_ids=tuple(r.id for r in scenario.robots),
        starts=tuple(r.start for r in scenario.robots),
        goals=tuple(r.goal for r in scenario.robots),
        description=scenario.description,
        extra={"connectivity": str(scenario.connectivity), **planner_extra(p)},
    )
    step = 0
    while step < scenario.max_steps and any(r.status == ACTIVE for r in p.robots):
        record = p.decide(step)
        p.apply(record)
        yield record
        step += 1
    reached = tuple(r.status == AT_GOAL for r in p.robots)
    if all(reached):
        status = "solved"
    elif not any(r.status == ACTIVE for r in p.robots):
        status = "stuck"
    else:
        status = "max_steps"
    yield RunEnd(
        steps=step,
        final_positions=tuple(r.pos for r in p.robots),
        reached=reached,
        status=status,  # type: ignore[arg-type]
        no_path=tuple(r.index for r in p.robots if r.status == STOPPED),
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
    scenario: Scenario, planner: str = "mrdstar", *, capture_fields: bool = False, plans: bool = True
) -> RunResult:
    """Run to the end and keep every event (for tests, the CLI and analysis of small runs)."""
    events = iter_run(scenario, planner, capture_fields=capture_fields, plans=plans)
    start = next(events)
    assert isinstance(start, RunStart)
    steps: list[StepRecord] = []
    for ev in events:
        if isinstance(ev, StepRecord):
            steps.append(ev)
        elif isinstance(ev, RunEnd):
            return RunResult(start, ev, steps)
    raise RuntimeError("iter_run ended without RunEnd")  # pragma: no cover
