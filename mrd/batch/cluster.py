"""Execution on a Dask cluster (``--scheduler``): tasks submitted to ``distributed``, the same hard guard
as locally, a worker's death reported as ``crashed``."""

from __future__ import annotations

import contextlib
import importlib
import time
import uuid
from collections.abc import Callable
from typing import Any

from mrd.batch.plan import RunTask
from mrd.batch.results import CRASHED, DEFAULT_HARD_GRACE, ERROR, POLL_SECONDS
from mrd.batch.worker import execute, failed_row, hard_timeout_row
from mrd.errors import MrdError, WriteError


# ---- Dask ----------------------------------------------------------------------------------------------
def run_dask(
    tasks: list[RunTask],
    address: str,
    emit: Callable[[dict[str, Any]], None],
    hard_grace: float = DEFAULT_HARD_GRACE,
) -> None:
    """Run tasks on a Dask cluster (``distributed``); workers must see the output folder at the same path."""
    try:
        # imported by name: the optional dependency is Any to mypy whether or not it is installed
        Client = importlib.import_module("distributed").Client
    except ImportError:
        raise MrdError("--scheduler needs Dask: pip install 'mrd[cluster]'") from None
    if not tasks:
        return
    try:
        client = Client(address, timeout="20s", set_as_default=False)
    except Exception as exc:
        raise MrdError(f"cannot connect to the Dask scheduler at {address}: {exc}") from None
    token = uuid.uuid4().hex[:8]
    pending: dict[Any, RunTask] = {}
    try:
        for t in tasks:
            fut = client.submit(execute, t, key=f"mrd-run-{t.run_id}-{token}", pure=False, retries=0)
            pending[fut] = t
        seen_executing: dict[str, float] = {}
        last_check = 0.0
        while pending:
            # poll client-side states: a finished result can still be lost with its worker (then Dask
            # recomputes it), so nothing here blocks on a future that is not finished right now
            for f in [f for f in pending if f.status in ("finished", "error", "cancelled")]:
                task = pending[f]
                if f.status == "finished":
                    try:
                        row = f.result(timeout=30)
                    except Exception:
                        continue  # lost on the way: Dask recomputes it, look again later
                    pending.pop(f)
                    f.release()
                    emit(row)
                    continue
                pending.pop(f)
                err = f.exception() if f.status == "error" else None
                if isinstance(err, WriteError):
                    raise err
                # execute() raises only WriteError, so an error is the cluster's: KilledWorker means the
                # workers running this task died, distributed.scheduler.allowed-failures + 1 times
                killed = type(err).__name__ == "KilledWorker"
                message = (
                    f"the worker process died during the run ({err})"
                    if killed
                    else f"{type(err).__name__}: {err}"
                    if err is not None
                    else "the task was cancelled on the cluster"
                ).splitlines()[0][:500]
                f.release()
                emit(failed_row(task, CRASHED if killed else ERROR, message))
            now = time.monotonic()
            if pending and now - last_check > 2.0:
                last_check = now
                _dask_hard_guard(client, pending, seen_executing, now, hard_grace, emit)
            if pending:
                time.sleep(POLL_SECONDS)
    finally:
        for f in pending:
            with contextlib.suppress(Exception):
                f.cancel()
        client.close()


def _executing_keys(dask_worker: Any) -> list[str]:
    """Run on each Dask worker: keys of the tasks executing right now (not merely queued there)."""
    state = getattr(dask_worker, "state", None)
    executing = getattr(state, "executing", None) if state is not None else None
    if executing is None:
        executing = getattr(dask_worker, "executing", None) or ()
    return [str(getattr(ts, "key", ts)) for ts in executing]


def _dask_hard_guard(
    client: Any,
    pending: dict[Any, RunTask],
    seen: dict[str, float],
    now: float,
    grace: float,
    emit: Callable[[dict[str, Any]], None],
) -> None:
    """Tasks executing past time limit + grace (give or take a poll): ``timeout``, restart the worker."""
    try:
        executing: dict[str, list[str]] = client.run(_executing_keys)
    except Exception:
        return
    by_key = {str(f.key): f for f in pending}
    for worker, keys in executing.items():
        for key in keys:
            if key not in by_key:
                continue
            first = seen.setdefault(key, now)
            fut = by_key[key]
            task = pending[fut]
            if now - first > task.time_limit + grace:
                pending.pop(fut)
                with contextlib.suppress(Exception):
                    fut.cancel()
                with contextlib.suppress(Exception):
                    client.restart_workers([worker])
                emit(hard_timeout_row(task, grace, now - first, "restarted"))


