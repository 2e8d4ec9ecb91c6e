"""What a multi-robot run yields, step by step: the only interface between planners and recorders.

Planners (``mrd.mrdstar``, ``mrd.naive``, ``mrd.peers`` on ``mrd.planner_base``) are pure: through
``mrd.simulate.iter_run`` they yield a ``RunStart`` once, then one ``StepRecord`` per step, then a
``RunEnd``. Recorders (``mrd.recorders``) consume these and do all I/O.

Step semantics: at step ``t`` every robot stands at ``RobotStep.position`` (p_t); the planner decides and
the robot ends the step at ``RobotStep.next_position`` (p_{t+1}). ``RunEnd.final_positions`` are the cells
after the last step. A trajectory is ``[p_0, p_1, ..., p_T]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from mrd.grid import Cell
from mrd.moves import Heading
from mrd.settings import RunSettings, WithSettings

Action: TypeAlias = Literal["move", "wait", "at_goal", "stopped"]
"""move: changed cell; wait: stayed this step (see ``wait_reason``); at_goal: stays at its goal and no
longer plans; stopped: announced "no path" because of obstacles (section 3.3) and stays put."""

ConflictKind: TypeAlias = Literal["CST1", "CST2", "CST3", "CST4", "CST5", "crowding", "adjacent", "crossing"]

ROBOT_ACTIONS: tuple[Action, ...] = ("move", "wait", "at_goal", "stopped")
CONFLICT_KINDS: tuple[ConflictKind, ...] = (
    "CST1", "CST2", "CST3", "CST4", "CST5", "crowding", "adjacent", "crossing",
)  # fmt: skip
"""``crossing`` is mrd's one extension to the paper (docs/decisions.md); the others are the paper's."""


@dataclass(frozen=True)
class AuvCell:
    """One artificial untraversable vertex set for a robot this step, and why."""

    cell: Cell
    template: str
    """``AUVT1``, ``AUVT2``, ``AUVT3`` or ``cell`` (a single cell: CST1's conflict cell, a robot's
    current cell for CST3/CST4/adjacency, or the next cell a crossing would use); ``robot`` for the naive
    planner's blocked robot cells."""
    source: int
    """Index (priority order) of the robot whose position and heading produced it."""


@dataclass(frozen=True)
class ConflictEvent:
    """A conflict detected between a higher- and a lower-priority robot, and what was applied."""

    step: int
    kind: ConflictKind
    higher: int
    lower: int
    target: int
    """The robot the AUVs were set for (the one whose UpdatePath detected it)."""
    template: str
    """``AUVT1``/``AUVT2``/``AUVT3``/``cell``: what was applied to ``target``."""
    cells: tuple[Cell, ...]
    """The cells the rule made AUVs for ``target`` (its own cell and off-map cells dropped), including
    cells that already were AUVs from an earlier rule this step."""
    new_cells: int = 0
    """How many of ``cells`` this conflict newly made AUVs (the rest already were)."""


RunStatus: TypeAlias = Literal["solved", "max_steps", "stuck"]
"""How a run ended: every robot home, the step limit, or no robot left active (some stopped)."""
EscapeAction: TypeAlias = Literal["start", "replan", "done", "failed", "guard"]
ESCAPE_ACTIONS: tuple[EscapeAction, ...] = ("start", "replan", "done", "failed", "guard")


@dataclass(frozen=True)
class EscapeEvent:
    """What ``mrdstar``'s escape layer did this step (docs/decisions.md, "Escape from deadlocks").

    * ``start``: ``trigger`` made no progress for the stall window; ``group`` now follows a joint plan of
      ``plan_steps`` steps that brings every robot of it to its goal.
    * ``replan``: the plan was blocked (``cause`` ``blocked`` by robot ``trigger``, who joins the group,
      or ``discovered`` obstacles) and was made again for ``group``.
    * ``done``: every robot of ``group`` is at its goal; they are parked again.
    * ``failed``: no joint plan was found; the robots go on with MR-D* Lite. ``cause`` says why:
      ``budget: ...`` (the search was stopped by its iteration budget, the step's included), or
      ``unsolvable: ...`` (proven: ``group`` holds every robot that can move in its part of the map and
      the search exhausted its space, or a robot cannot reach its goal): the robots of ``group`` off
      their goals stop for good (status ``stopped``), and the run ends without trying again.
    * ``guard``: the final collision check made robot ``trigger`` wait (a bug guard: never expected).
    """

    step: int
    action: EscapeAction
    trigger: int
    """The robot that stalled (start), blocked the plan (replan), or was held (guard); -1 if none."""
    cause: str
    """start: ``cycle`` (the wait-for chain closes), ``parked`` (it ends at a robot that does not plan),
    ``wait`` (the robot waited throughout the window) or ``livelock`` (it moved without progress);
    replan: ``blocked`` or ``discovered``; done/failed/guard: a short reason."""
    chain: tuple[int, ...] = ()
    """The wait-for chain from ``trigger``: each robot waits for the next (AUVs it produced, or its cell
    on the path); a cycle repeats its first robot at the end."""
    group: tuple[int, ...] = ()
    plan_steps: int = 0
    lower_bound: int = 0
    """start/replan/done: no plan for ``group`` is shorter (the robots outside the group standing still):
    the longest solo breadth-first distance, raised by two-robot searches of the pairs that meet
    (``mrd.escape_bounds.pair_bound``); ``plan_steps / lower_bound`` is the plan's quality."""
    method: str = ""
    """start/replan/done: ``lacam`` (LaCAM, continued as LaCAM*, refined) or ``sequential`` (one robot at
    a time, refined): mrd/escape_plans.py."""


@dataclass(frozen=True)
class DStarKeys:
    """D* Lite bookkeeping of one robot after its UpdatePath this step (for recording)."""

    km: float
    start_key: tuple[float, float]
    top_key: tuple[float, float]
    queue_size: int
    expansions: int
    """Vertices expanded by this robot's searches during this step."""
    g_start: float
    rhs_start: float


PATH_CAP = 64
"""``RobotStep.planned_path`` holds at most this many cells: part of the event contract (planners cut
their paths to it; a recorder may keep fewer), so that one step's events stay small on 1000-cell paths."""


@dataclass(frozen=True)
class RobotStep:
    robot: int
    position: Cell
    heading: Heading
    """Heading at the start of the step (last move's direction; initially start -> goal snapped)."""
    next_position: Cell
    action: Action
    wait_reason: str = ""
    """Empty unless ``action == "wait"``: ``no_path_auv`` (the AUVs cut every path: section 3.3),
    ``blocked_by_robot`` (a planner that waits for a robot in the way), ..."""
    auvs: tuple[AuvCell, ...] = ()
    planned_path: tuple[Cell, ...] = ()
    """The greedy path through the g-values after UpdatePath, from ``position``, at most ``PATH_CAP``
    cells; empty for planning robots when the run was made with ``iter_run(plans=False)`` (no recorder
    that stores paths: summary detail, batches without recordings, ``mrd run``)."""
    discovered: tuple[Cell, ...] = ()
    """Cells this robot's sensors turned from unknown into known obstacles this step."""
    keys: DStarKeys | None = None
    replan_us: float = 0.0
    """Wall time of this robot's UpdatePath in microseconds (not deterministic, never compared)."""
    g_field: npt.NDArray[np.float64] | None = None
    rhs_field: npt.NDArray[np.float64] | None = None
    """Per-cell g/rhs ``[y, x]`` arrays, only when the planner was asked to capture them."""


@dataclass(frozen=True)
class StepRecord:
    step: int
    robots: tuple[RobotStep, ...]
    conflicts: tuple[ConflictEvent, ...] = ()
    escapes: tuple[EscapeEvent, ...] = ()


@dataclass(frozen=True, init=False)
class RunStart(WithSettings):
    """Static description of a run, yielded before the first step.

    ``settings`` are the scenario's (``start.cost``... read them); they may also be given one by one, as
    for ``Scenario``."""

    scenario: str
    planner: str
    truth: npt.NDArray[np.uint8]
    """Ground truth ``[y, x]``: 0 free, 1 obstacle known in advance, 2 obstacle hidden until sensed."""
    robot_ids: tuple[str, ...]
    starts: tuple[Cell, ...]
    goals: tuple[Cell, ...]
    description: str = ""
    extra: dict[str, str] = field(default_factory=dict)
    """Planner settings as flat strings (template set, a peer's solve...)."""
    settings: RunSettings = field(default_factory=RunSettings)

    def __init__(
        self,
        scenario: str,
        planner: str,
        truth: npt.NDArray[np.uint8],
        robot_ids: tuple[str, ...],
        starts: tuple[Cell, ...],
        goals: tuple[Cell, ...],
        description: str = "",
        extra: dict[str, str] | None = None,
        settings: RunSettings | None = None,
        *,
        seed: int | None = None,
        cost: str | None = None,
        corner_cutting: bool | None = None,
        sensing_radius: int | None = None,
        max_steps: int | None = None,
        connectivity: int | None = None,
    ) -> None:
        values = {"scenario": scenario, "planner": planner, "truth": truth, "robot_ids": robot_ids,
                  "starts": starts, "goals": goals, "description": description,
                  "extra": {} if extra is None else extra}  # fmt: skip
        for key, value in values.items():
            object.__setattr__(self, key, value)
        given = {"seed": seed, "cost": cost, "corner_cutting": corner_cutting,
                 "sensing_radius": sensing_radius, "max_steps": max_steps,
                 "connectivity": connectivity}  # fmt: skip
        object.__setattr__(self, "settings", (settings or RunSettings()).overridden(**given))


@dataclass(frozen=True)
class RunEnd:
    steps: int
    """Number of steps taken (T); trajectories have T + 1 cells."""
    final_positions: tuple[Cell, ...]
    reached: tuple[bool, ...]
    status: RunStatus
    """solved: all robots at their goals; max_steps: limit hit; stuck: every robot not at its goal
    announced "no path"."""
    no_path: tuple[int, ...] = ()
    """Robots that stopped because obstacles leave them no path."""


Event: TypeAlias = RunStart | StepRecord | RunEnd
"""One item of a run's stream: ``RunStart``, then ``StepRecord``s, then ``RunEnd``."""
