"""The recorder protocol: what consumes the events a planner yields.

A planner run is a stream ``RunStart, StepRecord*, RunEnd`` (``mrd.events``). A recorder turns that
stream into something durable. Keeping this protocol tiny lets the planner stay free of I/O (and of
Rerun), and lets ``record_run`` own the one rule every recorder needs: a run that does not finish must
not leave a result behind that looks finished.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable
from typing import Protocol, runtime_checkable

from mrd.events import Event, RunEnd, RunStart, StepRecord


@runtime_checkable
class Recorder(Protocol):
    """Consumes one run. ``begin`` once, ``step`` per step, then ``end`` on success or ``abort`` otherwise."""

    def begin(self, start: RunStart) -> None: ...

    def step(self, record: StepRecord) -> None: ...

    def end(self, end: RunEnd) -> None: ...

    def abort(self) -> None:
        """Discard everything: called instead of ``end`` when the run fails or is interrupted."""
        ...


class NullRecorder:
    """Records nothing: the baseline for measuring what recording costs."""

    def begin(self, start: RunStart) -> None:
        pass

    def step(self, record: StepRecord) -> None:
        pass

    def end(self, end: RunEnd) -> None:
        pass

    def abort(self) -> None:
        pass


def record_run(events: Iterable[Event], recorder: Recorder) -> RunEnd:
    """Feed a planner's event stream to ``recorder`` and return the ``RunEnd``.

    Any exception (``KeyboardInterrupt`` too: it is a ``BaseException``) raised by the planner or by the
    recorder calls ``recorder.abort()`` and is re-raised, so nothing half-written survives. A stream that
    is not ``RunStart, StepRecord*, RunEnd`` is a programming error and raises ``ValueError``.
    """
    started = False
    finished: RunEnd | None = None
    try:
        for event in events:
            if isinstance(event, RunStart):
                if started:
                    raise ValueError("event stream has a second RunStart")
                started = True
                recorder.begin(event)
            elif not started:
                raise ValueError(f"event stream must begin with RunStart, got {type(event).__name__}")
            elif finished is not None:
                raise ValueError(f"event after RunEnd: {type(event).__name__}")
            elif isinstance(event, StepRecord):
                recorder.step(event)
            elif isinstance(event, RunEnd):
                finished = event
            else:
                raise ValueError(f"unknown event type {type(event).__name__}")
        if finished is None:
            raise ValueError("event stream ended without RunEnd")
        recorder.end(finished)
    except BaseException:
        # the original error matters more than a failure to clean up after it
        with contextlib.suppress(Exception):
            recorder.abort()
        raise
    return finished
