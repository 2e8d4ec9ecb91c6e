"""Recorders: consumers of the per-step events a planner yields (``mrd.events``).

The planner core never imports Rerun; only ``RerunRecorder`` does, and it is imported lazily here so that
``from mrd.recorders import NullRecorder`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from mrd.recorders.base import NullRecorder, Recorder, record_run

from mrd.events import Event

if TYPE_CHECKING:
    from mrd.recorders.rerun_recorder import RerunRecorder

__all__ = ["Event", "NullRecorder", "Recorder", "RerunRecorder", "record_run"]


def __getattr__(name: str) -> Any:
    if name == "RerunRecorder":
        from mrd.recorders.rerun_recorder import RerunRecorder

        return RerunRecorder
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
