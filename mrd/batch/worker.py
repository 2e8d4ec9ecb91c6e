"""The worker side of a batch: run one task (with its deadline checked between steps) into a result row;
exceptions become ``error`` rows, a write failure (a full disk) stops the batch."""

from __future__ import annotations

import contextlib
import os
import socket
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mrd import __version__
from mrd.batch.plan import RunTask
from mrd.batch.results import ERROR, METRIC_COLUMNS, OK, TIMEOUT
from mrd.batch.spec import load_plugins
from mrd.errors import MrdError, WriteError


# ---- the worker side -----------------------------------------------------------------------------------
class RunTimeout(Exception):
    """The run went past its time limit (checked between steps)."""


def _deadline(events: Iterable[Any], limit: float, counter: Callable[[], int]) -> Iterator[Any]:
    end = time.monotonic() + limit
    for ev in events:
        if time.monotonic() > end:
            raise RunTimeout(f"exceeded the time limit of {limit:g} s after {counter()} steps")
        yield ev


def _base_row(task: RunTask) -> dict[str, Any]:
    from mrd.analysis.metrics import family

    sc = task.scenario
    name = sc.name if sc is not None else task.label
    return {
        "run_id": task.run_id,
        "scenario": name,
        "family": family(name),
        "source": task.source,
        "map": task.map_name,
        "width": sc.width if sc is not None else None,
        "height": sc.height if sc is not None else None,
        "robots": len(sc.robots) if sc is not None else None,
        "planner": task.planner,
        **(sc.settings.as_dict() if sc is not None else {}),
        "detail": task.detail,
        "mrd_version": __version__,
        "host": socket.gethostname(),
    }


def _stamp(row: dict[str, Any], t0: float) -> dict[str, Any]:
    row["wall_time_s"] = time.perf_counter() - t0
    row["finished_at"] = datetime.now(UTC)
    return row


def hard_timeout_row(task: RunTask, grace: float, seconds: float, action: str) -> dict[str, Any]:
    """The row of a run the driver's hard guard stopped (time limit + grace passed with no answer);
    ``action`` says what was done to its worker ("killed", "restarted")."""
    message = (
        f"no answer within the time limit of {task.time_limit:g} s + {grace:g} s grace: "
        f"the worker was {action}"
    )
    return failed_row(task, TIMEOUT, message, wall_time_s=seconds)


def failed_row(
    task: RunTask,
    status: str,
    message: str,
    tb: str | None = None,
    steps: int | None = None,
    wall_time_s: float | None = None,
) -> dict[str, Any]:
    """The row of a run that did not finish (written by the worker, or by the driver for crashes)."""
    row = _base_row(task)
    row.update(
        status=status,
        error=message,
        traceback=tb,
        steps=steps,
        wall_time_s=wall_time_s,
        finished_at=datetime.now(UTC),
    )
    return row


def discard_recording(task: RunTask) -> None:
    """Remove the run's finished ``.rrd`` if there is one: a failed run leaves no recording."""
    if task.rrd is not None:
        with contextlib.suppress(OSError):
            Path(task.rrd).unlink(missing_ok=True)


def warm_up(plugins: tuple[str, ...]) -> int:
    """Import what runs need (and the plugins) before the driver starts timing this worker."""
    import mrd.analysis.deadlocks
    import mrd.analysis.from_events
    import mrd.analysis.metrics
    import mrd.batch.frames
    import mrd.recorders.rerun_recorder
    import mrd.simulate  # noqa: F401
    from mrd.dstar_fast import kernel_available, warm_up

    if kernel_available():  # load the compiled kernel (numba's cache) now, not in the first run's limit
        warm_up()
    load_plugins(plugins)
    return os.getpid()


def _events(task: RunTask, sc: Any, capture: bool, plans: bool) -> Iterator[Any]:
    """The run's events: its planner's, or the replay of its plan (``task.paths``)."""
    from mrd.simulate import iter_planner, iter_run

    if task.paths is None:
        return iter_run(sc, task.planner, capture_fields=capture, plans=plans)
    from mrd.replay import PathReplayer

    replayer = PathReplayer(sc, task.paths, extra=dict(task.extra))
    return iter_planner(sc, replayer, task.planner, plans=plans)


def execute(task: RunTask) -> dict[str, Any]:
    """Run one task in a worker; never raises for a failing run (its row says what happened)."""
    t0 = time.perf_counter()
    from mrd.analysis.from_events import RunCollector
    from mrd.batch.frames import run_metrics_row

    collector = RunCollector()
    try:
        load_plugins(task.plugins)
        if task.version != __version__:
            raise MrdError(
                f"this worker runs mrd {__version__} but the batch was planned with {task.version}"
            )
        from mrd.memory import check_scenario
        from mrd.recorders.base import NullRecorder, record_run

        sc = task.scenario
        if sc is None:  # a plan file that cannot run (mrd.batch.plan_sources): its row says why
            return failed_row(task, ERROR, task.failure, None, 0, time.perf_counter() - t0)
        check_scenario(sc)  # the memory estimate (mrd.memory; MRD_MAX_MEMORY): an error row, not an OOM
        capture = plans = False
        recorder: Any = NullRecorder()
        if task.rrd is not None:
            from mrd.recorders.rerun_recorder import FIELD_CELL_LIMIT, RerunRecorder, records_plans

            capture = task.detail == "full" and sc.width * sc.height <= FIELD_CELL_LIMIT
            plans = records_plans(task.detail)
            recorder = RerunRecorder(task.rrd, detail=task.detail, recording_id=task.run_id)
        events = _events(task, sc, capture, plans)
        record_run(
            collector.observe(_deadline(events, task.time_limit, lambda: collector.steps_done)), recorder
        )
        metrics = run_metrics_row(collector.tables(task.run_id, sc.connectivity, task.rrd_rel or ""))
    except RunTimeout as exc:
        discard_recording(task)
        return failed_row(task, TIMEOUT, str(exc), None, collector.steps_done, time.perf_counter() - t0)
    except WriteError:  # the output's fault (a full disk), not the run's: the whole batch stops
        discard_recording(task)
        raise
    except (Exception, SystemExit) as exc:  # SystemExit: a planner calling sys.exit must not stop the batch
        # the metrics run after record_run renamed the recording into place: a failed run keeps none
        discard_recording(task)
        tb = "".join(traceback.format_exception(exc)[-8:])
        message = f"{type(exc).__name__}: {exc}".splitlines()[0][:500]
        return failed_row(task, ERROR, message, tb, collector.steps_done, time.perf_counter() - t0)
    row = _base_row(task)
    assert collector.end is not None
    row.update(status=OK, outcome=collector.end.status, rrd=task.rrd_rel)
    for c in METRIC_COLUMNS:
        row[c] = metrics.get(c)
    row["deadlocks"] = sum(int(row[c] or 0) for c in ("stalls", "livelocks", "revisits"))
    return _stamp(row, t0)


