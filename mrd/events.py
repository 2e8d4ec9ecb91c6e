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
    """The AUV cells added for ``target`` (after dropping its own cell and off-map cells)."""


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
    """The greedy path through the g-values after UpdatePath, from ``position``, capped in length."""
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


@dataclass(frozen=True)
class RunStart:
    """Static description of a run, yielded before the first step."""

    scenario: str
    planner: str
    seed: int
    cost: str
    corner_cutting: bool
    sensing_radius: int
    max_steps: int
    truth: npt.NDArray[np.uint8]
    """Ground truth ``[y, x]``: 0 free, 1 obstacle known in advance, 2 obstacle hidden until sensed."""
    robot_ids: tuple[str, ...]
    starts: tuple[Cell, ...]
    goals: tuple[Cell, ...]
    description: str = ""
    extra: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class RunEnd:
    steps: int
    """Number of steps taken (T); trajectories have T + 1 cells."""
    final_positions: tuple[Cell, ...]
    reached: tuple[bool, ...]
    status: Literal["solved", "max_steps", "stuck"]
    """solved: all robots at their goals; max_steps: limit hit; stuck: every robot not at its goal
    announced "no path"."""
    no_path: tuple[int, ...] = ()
    """Robots that stopped because obstacles leave them no path."""
