"""Occupancy grids with the paper's three cell states.

Section 2.2 of the paper: "a vertex is either unknown, free, or entirely occupied by obstacles".
Planners use the *freespace assumption* of D* Lite (Koenig & Likhachev 2005): an UNKNOWN cell is planned
through as if free until a sensor says otherwise.

Coordinates: a cell is ``(x, y)`` = (column, row), row 0 at the top, as in MovingAI files. The state
array is indexed ``[y, x]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import TypeAlias

import numpy as np
import numpy.typing as npt

from mrd.errors import ScenarioError

Cell: TypeAlias = tuple[int, int]
"""A grid cell ``(x, y)``: column, row; row 0 is the top (north)."""


class CellState(IntEnum):
    """What a robot believes about a cell: the values of a ``Grid`` / a robot's belief array.

    Not the same vocabulary as a scenario's ground truth (``Truth``): there, 2 is an obstacle that exists
    but no robot knows of; here, 2 is a cell the robot has no knowledge of (planned through as free).
    ``Scenario.initial_belief`` maps one to the other (``Truth.KNOWN`` -> ``OBSTACLE``, ``Truth.HIDDEN``
    -> ``UNKNOWN``).
    """

    FREE = 0
    OBSTACLE = 1
    UNKNOWN = 2


class Truth(IntEnum):
    """What a cell of a scenario's map really is: the values of ``Scenario.truth``."""

    FREE = 0
    KNOWN = 1
    """An obstacle every robot knows in advance."""
    HIDDEN = 2
    """An obstacle that exists but is absent from every robot's belief until sensed."""


FREE = CellState.FREE
OBSTACLE = CellState.OBSTACLE
UNKNOWN = CellState.UNKNOWN

CellStates: TypeAlias = npt.NDArray[np.uint8]


MAX_MAP_CELLS = 1 << 26
"""Largest map mrd reads (width x height, e.g. 8192 x 8192): every robot keeps flat per-cell arrays, so a
header that asks for more is refused before anything is allocated."""


@dataclass(frozen=True)
class Grid:
    """A rectangular grid of cell states (FREE, OBSTACLE, UNKNOWN), indexed ``[y, x]``.

    The array is made read-only so that a Grid can be shared between robots safely; beliefs that change
    are copies owned by whoever changes them.
    """

    states: CellStates

    def __post_init__(self) -> None:
        arr = np.array(self.states, dtype=np.uint8, copy=True)
        if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
            raise ScenarioError(f"a grid needs at least one row and one column, got shape {arr.shape}")
        if arr.max(initial=0) > max(CellState):
            raise ScenarioError("grid states must be FREE (0), OBSTACLE (1) or UNKNOWN (2)")
        arr.setflags(write=False)
        object.__setattr__(self, "states", arr)

    @property
    def width(self) -> int:
        return int(self.states.shape[1])

    @property
    def height(self) -> int:
        return int(self.states.shape[0])

    def in_bounds(self, cell: Cell) -> bool:
        x, y = cell
        return 0 <= x < self.width and 0 <= y < self.height

    def state(self, cell: Cell) -> int:
        x, y = cell
        return int(self.states[y, x])

    def is_obstacle(self, cell: Cell) -> bool:
        return self.state(cell) == OBSTACLE

    def obstacles(self) -> npt.NDArray[np.bool_]:
        """Boolean ``[y, x]`` mask of cells known to be blocked."""
        return np.asarray(self.states == OBSTACLE)

    def check_free_cell(self, cell: Cell, what: str) -> None:
        """Raise a ScenarioError unless ``cell`` is inside the grid and not a known obstacle."""
        x, y = cell
        if not self.in_bounds(cell):
            raise ScenarioError(f"{what} ({x},{y}) is outside the {self.width}x{self.height} map")
        if self.is_obstacle(cell):
            raise ScenarioError(f"{what} ({x},{y}) is on an obstacle")
