"""The escape layer's interface (``mrd.escape``): what it sees of the robots, and what it answers.

The layer is a decision over a read-only view: it holds no robot and writes no robot state. The two
effects its search needs (a robot senses where it stands; a robot drops its AUVs and replans) are the
planner's named methods, passed in the view (``MRDStarLite.sense_in_place``, ``MRDStarLite.release``);
the planner applies the ``EscapeDecision`` (``MRDStarLite._escape_decision``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mrd.events import EscapeEvent
from mrd.grid import Cell
from mrd.planner import RobotStatus


@dataclass(frozen=True)
class EscapeView:
    """What the escape layer sees of the robots (in robot order), and the two things it may ask of the
    planner, which does them (``MRDStarLite.sense_in_place``, ``MRDStarLite.release``): no escape code
    holds a robot. Both are asked for lazily, in the order the layer's search needs them."""

    pos: Sequence[Cell]
    goal: Sequence[Cell]
    status: Sequence[RobotStatus]
    belief: Callable[[int], npt.NDArray[np.uint8]]
    """Robot i's map (read only)."""
    sense: Callable[[int], tuple[Cell, ...]]
    """Robot i looks around where it stands; returns the obstacles it found."""
    release: Callable[[int, int], tuple[frozenset[int], list[Cell]]]
    """Robot i drops its AUVs and replans (it is about to join a group, which plans without them):
    the robots its AUVs came from, and the first ``n`` cells of its AUV-free path."""


@dataclass(frozen=True)
class EscapeDecision:
    """The escape layer's answer for one step, which ``MRDStarLite.decide`` applies."""

    forced: dict[int, Cell]
    """The escape group's next cells (robot -> cell); the other robots run Fig. 40's UpdatePath."""
    discovered: dict[int, tuple[Cell, ...]]
    """Obstacles the group's robots found (they sense as they move)."""
    events: tuple[EscapeEvent, ...]
    stopped: tuple[int, ...]
    """Robots of a group proven unsolvable, off their goals: they stop for good (status ``stopped``)."""
