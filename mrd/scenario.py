"""Scenarios: a map, robots in priority order and run settings (docs/scenario-format.md).

Sources: TOML scenario files, the built-in ones shipped in ``datasets/`` (``paper/worked-example``...),
and MovingAI ``.map`` + ``.scen`` pairs (the first N rows become N robots in that priority order).

The map of a scenario is its ground truth, a ``[y, x]`` uint8 array of ``mrd.grid.Truth`` values:
``TRUTH_FREE`` (0), ``TRUTH_KNOWN`` (1, an obstacle every robot knows in advance), ``TRUTH_HIDDEN`` (2, an
obstacle that exists but is absent from every robot's belief until sensed). Robots' beliefs use the other
vocabulary, ``mrd.grid.CellState``, where 2 means unknown.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from mrd.errors import ScenarioError, quote
from mrd.grid import FREE, OBSTACLE, UNKNOWN, Cell, Grid, Truth
from mrd.moves import MoveModel

TRUTH_FREE = Truth.FREE
TRUTH_KNOWN = Truth.KNOWN
TRUTH_HIDDEN = Truth.HIDDEN

DEFAULT_SENSING_RADIUS = 3
"""The paper's 48 cells around the robot: a 7x7 window."""
DEFAULT_MAX_STEPS = 500
INT64_MAX = 2**63 - 1


@dataclass(frozen=True)
class RobotSpec:
    id: str
    start: Cell
    goal: Cell


@dataclass(frozen=True)
class Scenario:
    name: str
    truth: npt.NDArray[np.uint8]
    robots: tuple[RobotSpec, ...]
    description: str = ""
    cost: str = "unit"
    corner_cutting: bool = False
    connectivity: int = 8
    sensing_radius: int = DEFAULT_SENSING_RADIUS
    max_steps: int = DEFAULT_MAX_STEPS
    seed: int = 0
    source: str = ""

    def __post_init__(self) -> None:
        truth = np.array(self.truth, dtype=np.uint8, copy=True)
        truth.setflags(write=False)
        object.__setattr__(self, "truth", truth)
        validate_scenario(self)

    @property
    def width(self) -> int:
        return int(self.truth.shape[1])

    @property
    def height(self) -> int:
        return int(self.truth.shape[0])

    @property
    def model(self) -> MoveModel:
        return MoveModel(cost=self.cost, corner_cutting=self.corner_cutting, connectivity=self.connectivity)  # type: ignore[arg-type]

    def obstacles(self) -> npt.NDArray[np.bool_]:
        """Every real obstacle (known or hidden), ``[y, x]``: what the validator checks against."""
        return np.asarray(self.truth != TRUTH_FREE)

    def initial_belief(self) -> Grid:
        """What every robot knows at the start: known obstacles; hidden ones are UNKNOWN."""
        states = np.full(self.truth.shape, FREE, dtype=np.uint8)
        states[self.truth == TRUTH_KNOWN] = OBSTACLE
        states[self.truth == TRUTH_HIDDEN] = UNKNOWN
        return Grid(states)


def setting_overrides(
    cost: str | None = None,
    corner_cutting: bool | None = None,
    sensing_radius: int | None = None,
    max_steps: int | None = None,
    connectivity: int | None = None,
) -> dict[str, Any]:
    """The run settings actually given (None keeps the scenario's own), as ``Scenario`` keywords.

    One definition for ``mrd run``/``mrd record`` options and batch specs alike."""
    given = {"cost": cost, "corner_cutting": corner_cutting, "sensing_radius": sensing_radius,
             "max_steps": max_steps, "connectivity": connectivity}  # fmt: skip
    return {k: v for k, v in given.items() if v is not None}


def with_settings(sc: Scenario, overrides: dict[str, Any]) -> Scenario:
    """``sc`` with ``overrides`` (from :func:`setting_overrides`) applied and validated again."""
    return replace(sc, **overrides) if overrides else sc


def validate_scenario(sc: Scenario) -> None:
    """Clear errors for scenarios that cannot be run (raises ScenarioError)."""
    where = f"{sc.source or sc.name}: "
    if sc.truth.ndim != 2 or sc.truth.size == 0:
        raise ScenarioError(f"{where}the map is empty")
    if sc.truth.max(initial=0) > 2:
        raise ScenarioError(f"{where}map values must be 0 (free), 1 (obstacle) or 2 (hidden obstacle)")
    if sc.cost not in ("unit", "octile"):
        raise ScenarioError(f"{where}cost must be 'unit' or 'octile', not {quote(sc.cost)}")
    if sc.connectivity not in (4, 8):
        raise ScenarioError(f"{where}connectivity must be 4 or 8, not {quote(sc.connectivity)}")
    if sc.sensing_radius < 1:
        raise ScenarioError(
            f"{where}sensing_radius must be at least 1 (a robot must see a hidden obstacle before it "
            f"could step into it), got {sc.sensing_radius}"
        )
    if sc.max_steps < 1:
        raise ScenarioError(f"{where}max_steps must be at least 1, got {sc.max_steps}")
    limits = (("seed", sc.seed), ("max_steps", sc.max_steps), ("sensing_radius", sc.sensing_radius))
    for what, value in limits:
        if not 0 <= value <= INT64_MAX:  # recordings and result tables store them as int64
            raise ScenarioError(f"{where}{what} must be between 0 and {INT64_MAX}, got {value}")
    if not sc.robots:
        raise ScenarioError(f"{where}a scenario needs at least one robot")
    h, w = sc.truth.shape
    ids: set[str] = set()
    starts: dict[Cell, str] = {}
    goals: dict[Cell, str] = {}
    for r in sc.robots:
        if r.id in ids:
            raise ScenarioError(f"{where}duplicate robot id {quote(r.id)}")
        ids.add(r.id)
        for what, cell, seen in (("start", r.start, starts), ("goal", r.goal, goals)):
            x, y = cell
            if not (0 <= x < w and 0 <= y < h):
                raise ScenarioError(f"{where}robot {r.id}: {what} ({x},{y}) is outside the {w}x{h} map")
            if sc.truth[y, x] != TRUTH_FREE:
                raise ScenarioError(f"{where}robot {r.id}: {what} ({x},{y}) is on an obstacle")
            if cell in seen:
                raise ScenarioError(f"{where}robots {seen[cell]} and {r.id} have the same {what} ({x},{y})")
            seen[cell] = r.id


# ---- TOML ------------------------------------------------------------------------------------------
