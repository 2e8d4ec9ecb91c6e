"""Run settings: everything a run is parametrised by besides its map, its robots and its planner.

One definition (``RunSettings``) that the scenario carries (``Scenario.settings``), the run's start event
repeats (``RunStart.settings``), the recording stores as properties of the same names and batch rows as
columns of the same names. Each setting's rule (what values it takes, what its error says) and its help
text is its field's metadata here, so a TOML scenario, a batch spec and the command line check a value by
the same rule. Also the vocabularies several inputs share: detail levels and the unknown-planner message.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import Field, dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any, Literal, TypeAlias, get_args

from mrd.errors import MrdError, quote
from mrd.moves import CostModel

if TYPE_CHECKING:
    from mrd.moves import MoveModel

Connectivity: TypeAlias = Literal[4, 8]
COSTS: tuple[str, ...] = get_args(CostModel)
"""``unit`` (every move costs 1, MovingAI's MAPF rule) or ``octile`` (diagonals cost sqrt(2))."""
CONNECTIVITIES: tuple[int, ...] = get_args(Connectivity)
DEFAULT_SENSING_RADIUS = 3
"""The paper's 48 cells around the robot: a 7x7 window."""
DEFAULT_MAX_STEPS = 500
MOVINGAI_STEPS_PER_OPTIMAL = 4
"""MovingAI input's default step limit: ``max(DEFAULT_MAX_STEPS, 4 x ceil(longest optimal length))`` of
the agents used (``mrd.movingai.scaled_max_steps``; docs/decisions.md, "A step limit that scales")."""
INT64_MAX = 2**63 - 1
"""Recordings and result tables store the integer settings as int64."""

RecordingDetail: TypeAlias = Literal["summary", "standard", "full"]
RECORDING_DETAILS: tuple[str, ...] = get_args(RecordingDetail)
"""What a recording keeps (docs/recording-schema.md); a batch may also record ``none``."""
BatchDetail: TypeAlias = Literal["none", "summary", "standard", "full"]
BATCH_DETAILS: tuple[str, ...] = get_args(BatchDetail)


def is_int(value: object) -> bool:
    """An integer that is not a bool (TOML and JSON keep them apart; Python does not)."""
    return isinstance(value, int) and not isinstance(value, bool)


def _in_int64(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= INT64_MAX


def _at_least_one(why: str = "") -> Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        if not is_int(value):
            return f"must be an integer >= 1, got {quote(value)}"
        if value < 1:
            return f"must be at least 1{why}, got {value}"
        if value > INT64_MAX:
            return f"must be between 0 and {INT64_MAX}, got {value}"
        return None

    return check


def _rule(toml: type, kind: str, help: str, check: Callable[[Any], str | None]) -> dict[str, Any]:
    """A ``RunSettings`` field's metadata: ``toml`` is the type a TOML file must give, ``kind`` names its
    values in messages (``'unit' or 'octile'``), ``help`` is its help text, ``check`` returns what is
    wrong with a value (``must be ...``), or None."""
    return {"type": toml, "kind": kind, "help": help, "check": check}


@dataclass(frozen=True)
class RunSettings:
    """What a run is parametrised by; every value is checked when the settings are made (SettingError)."""

    seed: int = field(default=0, metadata=_rule(
        int, "an integer", "Seed of the run (planners that draw random numbers).",
        lambda v: None if _in_int64(v) else f"must be between 0 and {INT64_MAX}, got {v}",
    ))  # fmt: skip
    cost: CostModel = field(default="unit", metadata=_rule(
        str, " or ".join(repr(c) for c in COSTS), "Diagonal move cost: unit (1) or octile (sqrt(2)).",
        lambda v: None if v in COSTS else f"must be 'unit' or 'octile', not {quote(v)}",
    ))  # fmt: skip
    corner_cutting: bool = field(default=False, metadata=_rule(
        bool, "true or false", "Allow a diagonal move past an obstacle beside it.",
        lambda v: None if isinstance(v, bool) else f"must be true or false, not {quote(v)}",
    ))  # fmt: skip
    connectivity: Connectivity = field(default=8, metadata=_rule(
        int, "4 or 8", "4: moves N, E, S, W only; 8: also the diagonals.",
        lambda v: None if is_int(v) and v in CONNECTIVITIES else f"must be 4 or 8, not {quote(v)}",
    ))  # fmt: skip
    sensing_radius: int = field(default=DEFAULT_SENSING_RADIUS, metadata=_rule(
        int, "an integer >= 1", "Sensing window radius (3 = the paper's 7x7).",
        _at_least_one(" (a robot must see a hidden obstacle before it could step into it)"),
    ))  # fmt: skip
    max_steps: int = field(default=DEFAULT_MAX_STEPS, metadata=_rule(
        int, "an integer >= 1", "Step limit.", _at_least_one()
    ))  # fmt: skip

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            why = f.metadata["check"](value)
            if why is not None:
                raise SettingError(f.name, why)

    @property
    def model(self) -> MoveModel:
        """The move model these settings give (neighbours, costs, corner cutting)."""
        from mrd.moves import MoveModel

        return MoveModel(cost=self.cost, corner_cutting=self.corner_cutting, connectivity=self.connectivity)

    def overridden(self, **given: Any) -> RunSettings:
        """These settings with every given value that is not None replaced (checked again)."""
        changes = {k: v for k, v in given.items() if v is not None}
        unknown = set(changes) - set(SETTING_NAMES)
        if unknown:
            raise TypeError(f"not a run setting: {', '.join(sorted(unknown))}")
        return replace(self, **changes) if changes else self

    def as_dict(self) -> dict[str, Any]:
        """``{name: value}`` in field order: the recording's properties and a batch row's columns."""
        return {name: getattr(self, name) for name in SETTING_NAMES}


SETTING_NAMES: tuple[str, ...] = tuple(f.name for f in fields(RunSettings))
SETTING_FIELDS: dict[str, Field[Any]] = {f.name: f for f in fields(RunSettings)}
SETTING_KINDS: dict[str, str] = {k: f.metadata["type"].__name__ for k, f in SETTING_FIELDS.items()}
"""Each setting's column kind in a batch's results table (``str``, ``bool``, ``int``)."""


class SettingError(MrdError):
    """A run setting has a value it cannot take: ``key`` and ``message`` (``must be ...``)."""

    def __init__(self, key: str, message: str) -> None:
        self.key, self.message = key, message
        super().__init__(f"{key} {message}")


def setting_problem(name: str, value: Any) -> str | None:
    """What is wrong with ``value`` for the setting ``name`` (``must be ...``), None if nothing."""
    why: str | None = SETTING_FIELDS[name].metadata["check"](value)
    return why


class WithSettings:
    """The settings of a ``Scenario`` or ``RunStart`` as plain attributes (``sc.cost``), read-only."""

    settings: RunSettings

    @property
    def cost(self) -> CostModel:
        return self.settings.cost

    @property
    def corner_cutting(self) -> bool:
        return self.settings.corner_cutting

    @property
    def connectivity(self) -> Connectivity:
        return self.settings.connectivity

    @property
    def sensing_radius(self) -> int:
        return self.settings.sensing_radius

    @property
    def max_steps(self) -> int:
        return self.settings.max_steps

    @property
    def seed(self) -> int:
        return self.settings.seed


def unknown_planner(name: str, known: Iterable[str]) -> str:
    """The one message for a planner name that is not registered."""
    return f"unknown planner {quote(name)} (known: {', '.join(sorted(known))})"
