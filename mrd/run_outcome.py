"""What a run's escape layer was doing when the run ended (``mrd run``'s summary; docs/decisions.md).

A run that hits ``max_steps`` says why it did not finish: which robots were still following a joint
escape plan at the end, and how many escapes had failed. Derived from the ``EscapeEvent``s alone:
``start`` and ``replan`` put their ``group`` into an escape, ``done`` and ``failed`` take theirs out.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from mrd.events import StepRecord


@dataclass(frozen=True)
class EscapeState:
    in_escape: tuple[int, ...]
    """Robots (indices, ascending) in a joint escape plan after the last step."""
    failed: int
    """Escapes that ended ``failed`` during the run (no joint plan: budget or unsolvable)."""
    started: int
    """Escapes started during the run."""

    def as_dict(self, robot_ids: Sequence[str]) -> dict[str, object]:
        """The JSON shape of ``mrd run --json``'s ``escape_state``: robot ids, not indices."""
        return {"in_escape": [robot_ids[i] for i in self.in_escape], "failed": self.failed,
                "started": self.started}  # fmt: skip

    def describe(self, robot_ids: Sequence[str], shown: int = 10) -> str:
        """``3 robots in an escape (R1, R4, R9), 2 failed escapes`` (at most ``shown`` ids)."""
        ids = [robot_ids[i] for i in self.in_escape]
        more = f", +{len(ids) - shown} more" if len(ids) > shown else ""
        robots = f"{len(ids)} robot{'s' if len(ids) != 1 else ''} in an escape"
        if ids:
            robots += f" ({', '.join(ids[:shown])}{more})"
        return f"{robots}, {self.failed} failed escape{'s' if self.failed != 1 else ''}"


def escape_state(steps: Iterable[StepRecord]) -> EscapeState:
    """The escape state after the last of ``steps`` (see the module docstring)."""
    active: set[int] = set()
    failed = started = 0
    for rec in steps:
        for e in rec.escapes:
            if e.action in ("start", "replan"):
                active.update(e.group)
                started += e.action == "start"
            elif e.action in ("done", "failed"):
                active.difference_update(e.group)
                failed += e.action == "failed"
    return EscapeState(tuple(sorted(active)), failed, started)
