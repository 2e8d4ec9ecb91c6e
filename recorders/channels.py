"""The recorder's channels: one small class per entity family of the schema (``mrd.schema.ENTITIES``).

A channel buffers what it needs of each step (``add(step, record)``), adds its end-of-run rows
(``end(end)``) and turns its rows into Arrow columns to send (``columns()``, which empties it): a few
``Columns`` record batches, each holding many entities on the same steps (``recorders/arrow_columns.py``).
Entity paths and component names, types and order come from the schema table; only the values are the
channel's. ``RerunRecorder`` picks the channels a detail level writes (the entity's ``levels``) and sends
their columns every ``flush_every`` steps and at the end.

The families live in ``channels_world`` (the map layer: positions, discs, trails, sensing, sensed cells,
markers), ``channels_robot`` (per robot: moves, metrics, paths, AUVs, beliefs, D* Lite keys, g/rhs
fields) and ``channels_events`` (conflicts, escapes, the text log).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import pyarrow as pa

from mrd.events import RunEnd, RunStart, StepRecord
from mrd.palette import robot_rgb
from mrd.schema_types import FLOAT, INT, STR, Component, Entity

from .arrow_columns import Columns, Comp, floats, ints, rgba, strs
from .style import AUV_ALPHA, SENSING_ALPHA


@dataclass(frozen=True)
class RunInfo:
    """What every channel knows about the run: robots (priority order), their entity names and colours."""

    n: int
    ids: list[str]
    names: list[str]
    standard: bool
    """Standard or full detail (the viewer's entities are written)."""
    width: int
    height: int
    radius: int
    path_cap: int
    rgba: list[int]
    auv_rgba: list[int]
    sense_rgba: list[int]
    trail_rgba: list[int]

    @staticmethod
    def of(start: RunStart, names: list[str], detail: str, path_cap: int) -> RunInfo:
        n = len(start.robot_ids)
        height, width = (int(v) for v in start.truth.shape)
        return RunInfo(
            n=n,
            ids=list(start.robot_ids),
            names=names,
            standard=detail != "summary",
            width=width,
            height=height,
            radius=int(start.sensing_radius),
            path_cap=path_cap,
            rgba=[rgba(robot_rgb(i)) for i in range(n)],
            auv_rgba=[rgba((*robot_rgb(i), AUV_ALPHA)) for i in range(n)],
            sense_rgba=[rgba((*robot_rgb(i), SENSING_ALPHA)) for i in range(n)],
            trail_rgba=[rgba((*robot_rgb(i), 110)) for i in range(n)],
        )


class Channel(Protocol):
    """One entity family: rows in, Arrow columns out."""

    def add(self, step: int, record: StepRecord) -> None: ...

    def end(self, end: RunEnd) -> None: ...

    def columns(self) -> list[Columns]: ...


@functools.cache
def comp(c: Component) -> Comp:
    """The writer's ``Comp`` (name, archetype, Rerun component type) of a schema component."""
    return Comp(c.name, c.archetype, c.component_type)


def to_arrow(c: Component, values: Sequence[Any]) -> pa.Array:
    """Plain values of component ``c`` as its Arrow type (``int64``, ``double`` or ``string``)."""
    if c.rerun is None and c.arrow == INT:
        return ints(values)
    if c.rerun is None and c.arrow == FLOAT:
        return floats(values)
    if c.rerun is None and c.arrow == STR:
        return strs(values)
    raise TypeError(f"{c.name}: not a plain int, float or str component")


class Rows:
    """Plain-value rows of one entity on their own steps: each row holds instances (``many``) or one value
    per component, as tuples in the entity's component order (``components``, default all of them)."""

    def __init__(self, entity: Entity, many: bool, components: Sequence[Component] | None = None) -> None:
        self.entity = entity
        self.many = many
        self.components = tuple(entity.components if components is None else components)
        self.steps: list[int] = []
        self.counts: list[int] = []
        self.values: list[tuple[Any, ...]] = []

    def add(self, step: int, instances: Sequence[tuple[Any, ...]]) -> None:
        self.steps.append(step)
        self.counts.append(len(instances))
        self.values.extend(instances)

    def columns(self, path: str) -> Columns | None:
        """The rows at entity ``path`` (a robot's entity has its name filled in), emptied; None if none."""
        if not self.steps:
            return None
        cols = Columns(self.steps)
        counts = cols.offsets(self.counts) if self.many else None
        by_component = list(zip(*self.values, strict=True)) or [() for _ in self.components]
        for c, values in zip(self.components, by_component, strict=True):
            cols.add(path, comp(c), to_arrow(c, values), counts)
        self.steps, self.counts, self.values = [], [], []
        return cols
