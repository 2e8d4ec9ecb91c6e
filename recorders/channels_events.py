"""Channels of the run's events: conflicts and escapes (every detail level: they are small, and half of
what analysis reports) and the human-readable text log (from standard detail on)."""

from __future__ import annotations

from mrd import schema
from mrd.events import ConflictEvent, EscapeEvent, RunEnd, RunStart, StepRecord

from .arrow_columns import Columns, strs
from .channels import Rows, RunInfo, comp


def conflict_row(ev: ConflictEvent, ids: list[str]) -> tuple[object, ...]:
    """One conflict in ``CONFLICTS_ENTITY``'s component order."""
    return (ev.kind, ids[ev.higher], ids[ev.lower], ids[ev.target], ev.template, len(ev.cells), ev.new_cells)


def escape_row(ev: EscapeEvent, ids: list[str]) -> tuple[object, ...]:
    """One escape event in ``ESCAPES_ENTITY``'s component order (robots as ids: the trigger or ``""``, the
    wait-for chain joined by ``>``, the group by ``,``)."""
    trigger = ids[ev.trigger] if ev.trigger >= 0 else ""
    chain = ">".join(ids[i] for i in ev.chain)
    group = ",".join(ids[i] for i in ev.group)
    return (ev.action, trigger, ev.cause, chain, group, ev.method, ev.plan_steps, ev.lower_bound)


class Conflicts:
    """``/events/conflicts``: one row per step with conflicts, instance j = ``StepRecord.conflicts[j]``."""

    entity = schema.CONFLICTS_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.rows = Rows(self.entity, many=True)

    def add(self, step: int, record: StepRecord) -> None:
        if record.conflicts:
            self.rows.add(step, [conflict_row(ev, self.info.ids) for ev in record.conflicts])

    def end(self, end: RunEnd) -> None:
        pass

    def columns(self) -> list[Columns]:
        cols = self.rows.columns(self.entity.path)
        return [] if cols is None else [cols]


class Escapes:
    """``/events/escapes``: one row per step with escape events, instance j = ``StepRecord.escapes[j]``."""

    entity = schema.ESCAPES_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.rows = Rows(self.entity, many=True)

    def add(self, step: int, record: StepRecord) -> None:
        if record.escapes:
            self.rows.add(step, [escape_row(ev, self.info.ids) for ev in record.escapes])

    def end(self, end: RunEnd) -> None:
        pass

    def columns(self) -> list[Columns]:
        cols = self.rows.columns(self.entity.path)
        return [] if cols is None else [cols]


def _conflict_text(t: int, ev: ConflictEvent, ids: list[str]) -> str:
    n = len(ev.cells)
    hi, lo, tg = ids[ev.higher], ids[ev.lower], ids[ev.target]
    text = f"step {t}: {ev.kind} {hi} > {lo}: {ev.template} for {tg}, {n} cell{'s' * (n != 1)}"
    return text + (f" ({ev.new_cells} new)" if ev.new_cells != n else "")


def _escape_text(t: int, ev: EscapeEvent, ids: list[str]) -> str:
    action, trigger, cause, waits, _, method, plan_steps, lower_bound = escape_row(ev, ids)
    what = f"escape {action}" + (f" ({trigger})" if trigger else "") + f": {cause}"
    if waits:
        what += f" [{waits}]"
    if ev.action in ("start", "replan"):
        what += f"; {len(ev.group)} robots follow a joint plan of {plan_steps} steps"
        what += f" ({method}, at least {lower_bound})"
    return f"step {t}: {what}"


class Log:
    """``/events/log``: a line per conflict (WARN), per escape event (INFO; failed and guard WARN), per
    robot the first time it is stopped (WARN), and the run's start and end (INFO)."""

    entity = schema.LOG_ENTITY

    def __init__(self, info: RunInfo, start: RunStart) -> None:
        self.info = info
        self.stopped: set[int] = set()
        self.steps: list[int] = []
        self.texts: list[str] = []
        self.levels: list[str] = []
        self.line(0, f"run start: {start.scenario}, {info.n} robots, planner {start.planner}", "INFO")

    def line(self, t: int, text: str, level: str) -> None:
        self.steps.append(t)
        self.texts.append(text)
        self.levels.append(level)

    def add(self, step: int, record: StepRecord) -> None:
        ids = self.info.ids
        for rs in record.robots:
            if rs.action == "stopped" and rs.robot not in self.stopped:
                self.stopped.add(rs.robot)
                self.line(step, f"step {step}: {ids[rs.robot]} stopped: no path", "WARN")
        for c in record.conflicts:
            self.line(step, _conflict_text(step, c, ids), "WARN")
        for e in record.escapes:
            self.line(step, _escape_text(step, e, ids), "WARN" if e.action in ("failed", "guard") else "INFO")

    def end(self, end: RunEnd) -> None:
        self.line(end.steps, f"run end: {end.status} after {end.steps} steps, "
                  f"{sum(end.reached)}/{self.info.n} robots at their goals", "INFO")  # fmt: skip

    def columns(self) -> list[Columns]:
        if not self.steps:
            return []
        cols = Columns(self.steps)
        cols.add(self.entity.path, comp(self.entity["TextLog:text"]), strs(self.texts))
        cols.add(self.entity.path, comp(self.entity["TextLog:level"]), strs(self.levels))
        self.steps, self.texts, self.levels = [], [], []
        return [cols]
