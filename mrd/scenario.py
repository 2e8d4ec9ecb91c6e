"""Scenarios: a map, robots in priority order and run settings (docs/scenario-format.md).

Sources: TOML scenario files, the built-in ones shipped in ``datasets/`` (``paper/worked-example``...),
and MovingAI ``.map`` + ``.scen`` pairs (the first N rows become N robots in that priority order).

The map of a scenario is its ground truth, a ``[y, x]`` uint8 array of ``mrd.grid.Truth`` values:
``TRUTH_FREE`` (0), ``TRUTH_KNOWN`` (1, an obstacle every robot knows in advance), ``TRUTH_HIDDEN`` (2, an
obstacle that exists but is absent from every robot's belief until sensed). Robots' beliefs use the other
vocabulary, ``mrd.grid.CellState``, where 2 means unknown.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from mrd.errors import ScenarioError, quote
from mrd.grid import FREE, OBSTACLE, UNKNOWN, Cell, Grid, Truth
from mrd.moves import MoveModel
from mrd.settings import RunSettings, SettingError, WithSettings

TRUTH_FREE = Truth.FREE
TRUTH_KNOWN = Truth.KNOWN
TRUTH_HIDDEN = Truth.HIDDEN


@dataclass(frozen=True)
class RobotSpec:
    id: str
    start: Cell
    goal: Cell


@dataclass(frozen=True, init=False)
class Scenario(WithSettings):
    """A map, robots in priority order and the run's ``settings`` (``sc.cost``... read them).

    The settings may also be given one by one (``Scenario(..., max_steps=60)``, ``replace(sc, seed=1)``):
    each one given replaces that of ``settings``."""

    name: str
    truth: npt.NDArray[np.uint8]
    robots: tuple[RobotSpec, ...]
    description: str = ""
    settings: RunSettings = field(default_factory=RunSettings)
    source: str = ""

    def __init__(
        self,
        name: str,
        truth: npt.ArrayLike,
        robots: tuple[RobotSpec, ...],
        description: str = "",
        settings: RunSettings | None = None,
        source: str = "",
        *,
        cost: str | None = None,
        corner_cutting: bool | None = None,
        connectivity: int | None = None,
        sensing_radius: int | None = None,
        max_steps: int | None = None,
        seed: int | None = None,
    ) -> None:
        truth_array = np.array(truth, dtype=np.uint8, copy=True)
        truth_array.setflags(write=False)
        for key, value in (("name", name), ("truth", truth_array), ("robots", tuple(robots)),
                           ("description", description), ("source", source)):  # fmt: skip
            object.__setattr__(self, key, value)
        given = {"cost": cost, "corner_cutting": corner_cutting, "connectivity": connectivity,
                 "sensing_radius": sensing_radius, "max_steps": max_steps, "seed": seed}  # fmt: skip
        try:
            run_settings = (settings or RunSettings()).overridden(**given)
        except SettingError as exc:
            raise ScenarioError(f"{source or name}: {exc}") from None
        object.__setattr__(self, "settings", run_settings)
        validate_scenario(self)

    @property
    def width(self) -> int:
        return int(self.truth.shape[1])

    @property
    def height(self) -> int:
        return int(self.truth.shape[0])

    @property
    def model(self) -> MoveModel:
        return self.settings.model

    def with_settings(self, **given: Any) -> Scenario:
        """This scenario with each given run setting (``max_steps=60``; None keeps its own) replaced,
        checked again (a ScenarioError names the scenario)."""
        if all(v is None or getattr(self.settings, k) == v for k, v in given.items()):
            return self
        return replace(self, **given)

    def obstacles(self) -> npt.NDArray[np.bool_]:
        """Every real obstacle (known or hidden), ``[y, x]``: what the validator checks against."""
        return np.asarray(self.truth != TRUTH_FREE)

    def initial_belief(self) -> Grid:
        """What every robot knows at the start: known obstacles; hidden ones are UNKNOWN."""
        states = np.full(self.truth.shape, FREE, dtype=np.uint8)
        states[self.truth == TRUTH_KNOWN] = OBSTACLE
        states[self.truth == TRUTH_HIDDEN] = UNKNOWN
        return Grid(states)


def validate_scenario(sc: Scenario) -> None:
    """Clear errors for scenarios that cannot be run (raises ScenarioError)."""
    where = f"{sc.source or sc.name}: "
    if sc.truth.ndim != 2 or sc.truth.size == 0:
        raise ScenarioError(f"{where}the map is empty")
    if sc.truth.max(initial=0) > 2:
        raise ScenarioError(f"{where}map values must be 0 (free), 1 (obstacle) or 2 (hidden obstacle)")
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
