"""The vocabulary of ``mrd.schema``'s tables: a ``Component``, an ``Entity`` and a ``Property`` of an mrd
recording, and the Arrow type names they use (strings as pyarrow prints them: the core imports no Arrow)."""

from __future__ import annotations

from dataclasses import dataclass

_TYPE_NAMES = {"int64": "int", "double": "float", "string": "str", "bool": "bool"}


@dataclass(frozen=True, eq=False)  # identity: hashed per column written (functools.cache)
class Component:
    """One component of an entity, named as it is written: ``from_x`` (a plain value, like ``AnyValues``)
    or ``Points2D:positions`` (of Rerun's archetype ``Points2D``, Rerun component type ``rerun`` =
    ``Position2D``). ``arrow`` is the Arrow type of one instance as pyarrow prints it (every column is a
    list of them); ``column`` is the analysis table column it feeds (``steps.x``), ``None`` when analysis
    does not read it; ``static`` components are logged once, without a step."""

    name: str
    arrow: str
    rerun: str | None = None
    column: str | None = None
    note: str = ""
    static: bool = False
    levels: tuple[str, ...] | None = None
    """Detail levels that write it, when not the entity's."""

    @property
    def archetype(self) -> str | None:
        """``rerun.archetypes.<Archetype>`` of an archetype component, ``None`` for a plain value."""
        return f"rerun.archetypes.{self.name.split(':')[0]}" if self.rerun else None

    @property
    def component_type(self) -> str | None:
        return f"rerun.components.{self.rerun}" if self.rerun else None

    def markdown(self) -> str:
        kind = [] if self.rerun else [_TYPE_NAMES.get(self.arrow, self.arrow)]
        inner = ", ".join([*kind, self.note] if self.note else kind)
        return f"`{self.name}`" + (f" ({inner})" if inner else "")


@dataclass(frozen=True)
class Entity:
    """One entity path (``<id>`` stands for a robot's entity-safe id), the detail levels that write it, its
    components in the order the writer sends them, and what the docs say about its rows."""

    path: str
    levels: tuple[str, ...]
    components: tuple[Component, ...]
    rows: str = ""
    note: str = ""
    static_note: str = ""

    def at(self, name: str) -> str:
        """The path of robot ``name``'s entity (``name`` = the robot's entity-safe id)."""
        return self.path.replace("<id>", name)

    def __getitem__(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(f"{self.path} has no component {name!r}")

    def temporal(self) -> tuple[Component, ...]:
        return tuple(c for c in self.components if not c.static)

    def static(self) -> tuple[Component, ...]:
        return tuple(c for c in self.components if c.static)

    def read(self) -> tuple[str, ...]:
        """The names of the components analysis reads, in the entity's order."""
        return tuple(c.name for c in self.components if c.column is not None)

    def levels_of(self, c: Component) -> tuple[str, ...]:
        return c.levels if c.levels is not None else self.levels


@dataclass(frozen=True)
class Property:
    """One recording property (a field of the static ``PROPERTIES`` entity). ``kind``: ``str``, ``int``,
    ``bool`` (one instance), ``str[]``, ``bool[]`` (one per robot) or ``cells`` (``[x0, y0, x1, y1, ...]``).
    ``when``: ``start`` (sent at ``begin``) or ``end`` (at the end of a successful run). ``source``:
    ``run`` = the attribute of that name of ``RunStart`` / ``RunEnd``, ``recorder`` = computed by the
    writer. Adding a ``RunStart`` field to every recording is one ``Property`` line (then
    ``python tools/schema_docs.py``); a ``column`` makes the loader read it."""

    name: str
    kind: str
    when: str
    meaning: str
    column: str | None = None
    source: str = "run"
    attr: str | None = None
    """The event's attribute when it is not ``name`` (dotted for a nested one: ``settings.cost``)."""

    def markdown(self) -> str:
        kind = {"str[]": "str, N instances", "bool[]": "bool, N instances", "cells": "int, 2N instances"}
        return f"| `{self.name}` | {kind.get(self.kind, self.kind)} | {self.meaning} |"


INT, FLOAT, STR, BOOL = "int64", "double", "string", "bool"
VEC2 = "fixed_size_list<item: float not null>[2]"
STRIP = "list<item: fixed_size_list<item: float not null>[2] not null>"
COLOR, F32, CLASS_ID = "uint32", "float", "uint16"
RERUN = ""
"""The Arrow type is Rerun's own (a struct or union it defines), not restated here."""


def plain(name: str, arrow: str, column: str | None = None, note: str = "") -> Component:
    """A plain-value component (no archetype)."""
    return Component(name, arrow, None, column, note)


def comp(
    name: str,
    rerun: str,
    arrow: str,
    note: str = "",
    *,
    static: bool = False,
    levels: tuple[str, ...] | None = None,
    column: str | None = None,
) -> Component:
    """A component of a Rerun archetype: ``comp("Points2D:positions", "Position2D", VEC2)``."""
    return Component(name, arrow, rerun, column, note, static, levels)


