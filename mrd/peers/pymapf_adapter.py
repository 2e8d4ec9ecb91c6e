"""pymapf 0.9 solvers (PIBT, prioritized planning, LaCAM) as mrd planners, for comparisons (docs/peers.md).

pymapf plans offline: it solves the whole instance once, with full knowledge of the map, and returns one
time-indexed path per agent. ``PymapfPlanner`` does that solve at construction and then replays the plan
one step per ``decide``, emitting the same ``StepRecord`` stream as mrd's own planners so recorders, the
viewer, the validator and the analysis treat the peers exactly like ours.

Translation of the instance (everything else of the scenario is ignored):

* every real obstacle, known (truth 1) or hidden (truth 2), is an obstacle for pymapf: it does not sense;
* cells ``(x, y)`` become pymapf ``(row, col) = (y, x)``;
* ``connectivity == 8`` -> ``allow_diagonals=True``. pymapf's ``GridMap`` never cuts corners, so pymapf
  gets its public ``ExplicitGraph`` built from mrd's move model instead (``_pymapf_map``): both sides use
  the same moves, corner cutting or not;
* pymapf's cost is time: every move, diagonal or not, takes one timestep. Octile scenarios are therefore
  solved as unit-cost ones. Prioritized planning gets the Chebyshev heuristic (Manhattan under
  4-connectivity), the admissible one for that cost; pymapf's default, Manhattan, overestimates diagonal
  moves and makes single-agent paths suboptimal, and octile would overestimate them too. PIBT and LaCAM
  take no heuristic: they use exact BFS distances.

Importing this module does not import pymapf; constructing a planner does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from mrd.errors import MrdError
from mrd.grid import Cell
from mrd.moves import DIRECTIONS, MoveModel
from mrd.planner import Planner
from mrd.replay import WAIT_PLANNED as WAIT_PLANNED  # re-exported: the wait reason of a planned wait
from mrd.replay import PathReplayer, PathRobot
from mrd.scenario import Scenario

ALGORITHMS: dict[str, str] = {
    "pymapf-pibt": "pibt",
    "pymapf-pp": "prioritized",
    "pymapf-lacam": "lacam",
}
"""mrd planner name -> pymapf solver registry name."""

DEFAULT_TIME_LIMIT = 10.0
"""Seconds for one offline solve (LaCAM's own default); pymapf's PP has none, the adapter enforces it."""

WAIT_SOLVER_FAILED = "solver_failed"
"""wait_reason: pymapf returned no plan (incomplete solver gave up, or an agent cannot reach its goal)."""
WAIT_SOLVER_TIMEOUT = "solver_timeout"
"""wait_reason: the solve hit ``time_limit`` without a plan."""
WAIT_SOLVER_ERROR = "solver_error"
"""wait_reason: pymapf raised an exception (its type and message are in ``PeerSolve.detail``)."""


@dataclass(frozen=True)
class PeerSolve:
    """The outcome of the one offline solve, kept on the planner (``PymapfPlanner.solve_info``)."""

    planner: str
    solver: str
    heuristic: str
    allow_diagonals: bool
    corner_cutting: bool
    time_limit: float | None
    seed: int
    status: str
    """``solved``, or the failure, one of the wait reasons ``solver_failed/_timeout/_error``."""
    detail: str = ""
    runtime_s: float = 0.0
    sum_of_costs: int | None = None
    makespan: int | None = None
    pymapf_valid: bool | None = None
    """pymapf's own check (vertex and swap conflicts only: it does not know diagonal crossings)."""
    paths: tuple[tuple[Cell, ...], ...] = field(default=(), repr=False)
    """Per robot, in mrd ``(x, y)`` cells: the cell at t = 0, 1, ... until it parks on its goal."""

    def as_extra(self) -> dict[str, str]:
        """Flat strings, the shape of ``RunStart.extra``."""
        out = {
            "peer": "pymapf " + _pymapf_version(),
            "peer_solver": self.solver,
            "peer_status": self.status,
            "peer_heuristic": self.heuristic,
            "peer_knowledge": "offline, full (hidden obstacles known)",
            "peer_runtime_s": f"{self.runtime_s:.6f}",
        }
        if self.detail:
            out["peer_detail"] = self.detail
        if self.sum_of_costs is not None:
            out["peer_sum_of_costs"] = str(self.sum_of_costs)
        return out


class _Timeout(Exception):
    """Raised from the observer to stop prioritized planning, which has no time limit of its own."""


def _import_pymapf(planner: str) -> Any:
    try:
        import pymapf
    except ImportError:
        raise MrdError(f"planner {planner} needs the optional extra: pip install 'mrd[peers]'") from None
    return pymapf


def _pymapf_version() -> str:
    try:
        import pymapf
    except ImportError:  # pragma: no cover - only reachable after a successful solve
        return "?"
    return str(getattr(pymapf, "__version__", "?"))


_PYMAPF_ORDER = (0, 4, 6, 2, 7, 1, 5, 3)
"""``GridMap.neighbors``' order in mrd's direction numbers: N, S, W, E, then NW, NE, SW, SE."""


def _pymapf_map(pymapf: Any, blocked: npt.NDArray[np.bool_], model: MoveModel) -> Any:
    """The map ``blocked`` (``[y, x]``, every real obstacle) for pymapf: its public ``ExplicitGraph``
    (usable anywhere a ``GridMap`` is) holding exactly the moves of mrd's move model
    (``MoveModel.neighbours``: connectivity and corner cutting), nodes ``(row, col)``; obstacles are
    blocked nodes, so bounds, ``is_free`` and ``free_cells`` (the solvers' horizon) are what a
    ``GridMap`` of the same map says.

    Each cell's neighbours are listed in ``GridMap.neighbors``' order, so pymapf's solvers break ties as
    they do on their own grid; without corner cutting the graph is the same as ``GridMap``'s.
    """
    w = blocked.shape[1]
    neighbours = model.neighbours(blocked)
    rank = {DIRECTIONS[d]: k for k, d in enumerate(_PYMAPF_ORDER)}
    adjacency: dict[tuple[int, int], list[tuple[int, int]]] = {}
    positions: dict[tuple[int, int], tuple[float, float]] = {}
    for s, targets in enumerate(neighbours):
        y, x = divmod(s, w)
        steps = sorted(((t % w - x, t // w - y) for t in targets), key=rank.__getitem__)
        adjacency[(y, x)] = [(y + dy, x + dx) for dx, dy in steps]
        positions[(y, x)] = (float(y), float(x))
    cells = np.argwhere(blocked)
    return pymapf.ExplicitGraph(adjacency, positions=positions, blocked=[(int(r), int(c)) for r, c in cells])


def solve_with_pymapf(
    scenario: Scenario,
    planner: str,
    *,
    time_limit: float | None = DEFAULT_TIME_LIMIT,
    seed: int | None = None,
) -> PeerSolve:
    """Solve the scenario offline with the pymapf solver behind ``planner`` (a key of ``ALGORITHMS``).

    Never raises for a solver failure: a failed, timed-out or crashed solve is a ``PeerSolve`` with that
    status, so a batch of runs keeps going. Raises MrdError for an unknown name or a missing pymapf.
    """
    if planner not in ALGORITHMS:
        raise MrdError(f"unknown pymapf planner {planner!r} (choose from: {', '.join(ALGORITHMS)})")
    pm = _import_pymapf(planner)
    solver_name = ALGORITHMS[planner]
    diagonals = scenario.connectivity == 8
    heuristic = "chebyshev" if diagonals else "manhattan"
    grid = _pymapf_map(pm, scenario.obstacles(), scenario.model)
    agents = [pm.Agent(r.id, (r.start[1], r.start[0]), (r.goal[1], r.goal[0])) for r in scenario.robots]
    info: dict[str, Any] = dict(
        planner=planner, solver=solver_name, heuristic=heuristic if solver_name == "prioritized" else "exact",
        allow_diagonals=diagonals, corner_cutting=diagonals and scenario.corner_cutting,
        time_limit=time_limit, seed=scenario.seed if seed is None else seed,
    )  # fmt: skip

    started = time.perf_counter()
    failures: list[str] = []

    def observer(event: Any) -> None:
        if event.kind == "failed":
            failures.append(str(event.get("reason", "")))
        elif event.kind != "solved" and time_limit is not None and time.perf_counter() - started > time_limit:
            raise _Timeout  # between agents: PP has no time limit of its own

    try:
        problem = pm.MAPFProblem(grid, agents, allow_diagonals=diagonals)
        if solver_name == "pibt":
            solver = pm.PIBT(seed=info["seed"], time_limit=time_limit)
            solution = solver.solve(problem)  # an observer would make PIBT copy every path every step
        elif solver_name == "lacam":
            solver = pm.LaCAM(time_limit=time_limit, seed=info["seed"])
            solution = solver.solve(problem)  # likewise: LaCAM backtracks the whole plan per expansion
        else:
            solver = pm.PrioritizedPlanning(heuristic=heuristic)
            solution = solver.solve(problem, observer=observer)
    except _Timeout:
        return PeerSolve(**info, status=WAIT_SOLVER_TIMEOUT, detail=f"time limit ({time_limit}s) reached",
                         runtime_s=time.perf_counter() - started)  # fmt: skip
    except Exception as exc:  # pymapf is third-party code: a crash must not take a batch of runs down
        return PeerSolve(**info, status=WAIT_SOLVER_ERROR, detail=f"{type(exc).__name__}: {exc}",
                         runtime_s=time.perf_counter() - started)  # fmt: skip
    runtime = time.perf_counter() - started
    if solution is None:
        timed_out = time_limit is not None and runtime > time_limit
        status = WAIT_SOLVER_TIMEOUT if timed_out else WAIT_SOLVER_FAILED
        if timed_out:
            detail = f"time limit ({time_limit}s) reached"
        else:
            detail = _why_unsolved(pm, grid, agents, diagonals) or (failures[-1] if failures else "")
            detail = detail or "no solution (the solver gave up: livelock or exhausted search)"
        return PeerSolve(**info, status=status, detail=detail, runtime_s=runtime)

    paths: list[tuple[Cell, ...]] = []
    for spec, agent in zip(scenario.robots, agents, strict=True):
        raw = solution.paths.get(agent.name)
        path = tuple((int(c[1]), int(c[0])) for c in raw) if raw else ()
        if not path or path[0] != spec.start or path[-1] != spec.goal:
            detail = f"pymapf's path for {spec.id} does not run from its start to its goal"
            return PeerSolve(**info, status=WAIT_SOLVER_ERROR, detail=detail, runtime_s=runtime)
        paths.append(path)
    return PeerSolve(
        **info,
        status="solved",
        runtime_s=runtime,
        sum_of_costs=int(solution.sum_of_costs),
        makespan=int(solution.makespan),
        pymapf_valid=bool(solution.is_valid()),
        paths=tuple(paths),
    )


def _why_unsolved(pm: Any, grid: Any, agents: list[Any], diagonals: bool) -> str:
    """The common cause, named alike for every solver ("" if it is not that): an unreachable goal.

    PIBT and LaCAM only say why through an observer, which is too costly to attach (see above).
    """
    for agent in agents:
        reachable, _parents = pm.dijkstra(grid, agent.goal, allow_diagonals=diagonals)  # moves are symmetric
        if agent.start not in reachable:
            return f"robot {agent.name} cannot reach its goal"
    return ""


PeerRobot = PathRobot
"""A robot that replays its part of the solve (``mrd.replay.PathRobot``)."""


class PymapfPlanner(PathReplayer):
    """Replays one offline pymapf solve as mrd steps (see the module docstring); a ``mrd.planner.Planner``.

    The replay is ``mrd.replay.PathReplayer``'s (no D* Lite: the plan was made with every obstacle known).
    When the solve fails, the first step has every unfinished robot wait with the failure as
    ``wait_reason``; they are then stopped, so the run ends ``stuck`` with them in ``no_path``.
    """

    def __init__(
        self,
        scenario: Scenario,
        planner: str,
        capture_fields: bool = False,
        *,
        time_limit: float | None = DEFAULT_TIME_LIMIT,
        seed: int | None = None,
    ) -> None:
        self.capture_fields = capture_fields  # accepted, but there are no g/rhs fields to capture
        self.name = planner
        self.solve_info = solve_with_pymapf(scenario, planner, time_limit=time_limit, seed=seed)
        solved = self.solve_info.status == "solved"
        paths = self.solve_info.paths if solved else None
        super().__init__(scenario, paths, failure=self.solve_info.status, extra=self.solve_info.as_extra())

    @property
    def peers(self) -> list[PathRobot]:
        return self.robots


def make_peer_planner(name: str, scenario: Scenario, capture_fields: bool = False) -> Planner:
    """The factory ``mrd.simulate.make_planner`` calls for ``pymapf-*`` names (``DEFAULT_TIME_LIMIT``)."""
    return PymapfPlanner(scenario, name, capture_fields, time_limit=DEFAULT_TIME_LIMIT)
