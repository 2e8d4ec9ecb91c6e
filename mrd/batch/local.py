"""Local execution: each worker is its own single-process ``ProcessPoolExecutor`` (a "slot") with one run at
a time. When a worker dies only its slot breaks, so the run that killed it is known (``crashed``); a
hung worker is killed (the hard guard: time limit + grace) without touching the rest; workers exit by
themselves when the driver is gone."""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from mrd.batch.plan import RunTask
from mrd.batch.results import CRASHED, DEFAULT_HARD_GRACE, ERROR, POLL_SECONDS, TIMEOUT
from mrd.batch.worker import execute, failed_row, warm_up
from mrd.errors import MrdError, WriteError


# ---- local execution -----------------------------------------------------------------------------------
def _context() -> Any:
    # spawn: workers start from a clean interpreter (no inherited threads from rich, Arrow or Rerun)
    return mp.get_context("spawn")


ORPHANPOLL_SECONDS_SECONDS = 0.5
"""How often a worker checks that its driver still exists."""


def _exit_when_orphaned(driver: int) -> None:
    """Exit at once when the driver is gone: a SIGKILLed driver cannot stop its workers, and orphans
    would keep running (and hold the driver's stdout/stderr open) for minutes."""
    while True:
        time.sleep(ORPHANPOLL_SECONDS_SECONDS)
        if os.getppid() != driver:  # re-parented: the driver died
            os._exit(1)


def _worker_init(driver: int) -> None:
    """Ctrl-C goes to the whole process group: only the driver handles it (and stops the workers).

    A daemon thread watches the driver and ends the worker when the driver is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_when_orphaned, args=(driver,), daemon=True).start()


class _Slot:
    """One worker process (a single-process pool) running at most one task."""

    def __init__(self, plugins: tuple[str, ...]) -> None:
        self.plugins = plugins
        self.pool: ProcessPoolExecutor | None = None
        self.future: Future[Any] | None = None
        self.procs: list[Any] = []
        self.task: RunTask | None = None
        self.started = 0.0
        self.warming = False

    def _procs(self) -> list[Any]:
        # the pool's process handles (private, but the only way to know an exit code or kill a hung worker)
        live = list(getattr(self.pool, "_processes", None) or {}) if self.pool is not None else []
        if live:
            self.procs = list(self.pool._processes.values())  # type: ignore[union-attr]
        return self.procs

    def start(self) -> None:
        """Start a fresh process and let it import everything (``warming`` until done)."""
        self.pool = ProcessPoolExecutor(
            max_workers=1, mp_context=_context(), initializer=_worker_init, initargs=(os.getpid(),)
        )
        self.future = self.pool.submit(warm_up, self.plugins)
        self.procs = []
        self._procs()
        self.task, self.warming, self.started = None, True, time.monotonic()

    def submit(self, task: RunTask) -> None:
        assert self.pool is not None
        self.future = self.pool.submit(execute, task)
        self.task, self.warming, self.started = task, False, time.monotonic()

    def exit_code(self) -> int | None:
        for p in self._procs():
            with contextlib.suppress(Exception):
                p.join(timeout=1.0)
                return p.exitcode  # type: ignore[no-any-return]
        return None

    def kill(self) -> None:
        for p in self._procs():
            with contextlib.suppress(Exception):
                p.kill()
        if self.pool is not None:
            with contextlib.suppress(Exception):
                self.pool.shutdown(wait=False, cancel_futures=True)
        self.pool, self.future, self.task, self.warming = None, None, None, False

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True)
        self.pool, self.future, self.task = None, None, None


def run_local(
    tasks: list[RunTask],
    workers: int,
    emit: Callable[[dict[str, Any]], None],
    hard_grace: float = DEFAULT_HARD_GRACE,
) -> None:
    """Run tasks on ``workers`` worker processes, calling ``emit(row)`` in the driver for each."""
    if not tasks:
        return
    queue = deque(tasks)
    plugins = tasks[0].plugins
    slots = [_Slot(plugins) for _ in range(max(1, min(workers, len(tasks))))]
    startup_failures = 0
    try:
        for s in slots:
            s.start()
        while queue or any(s.task is not None for s in slots):
            for s in slots:
                if s.pool is None:
                    s.start()
                elif not s.warming and s.task is None and queue:
                    s.submit(queue.popleft())
            futures = [s.future for s in slots if s.future is not None]
            wait(futures, timeout=POLL_SECONDS, return_when=FIRST_COMPLETED)
            now = time.monotonic()
            for s in slots:
                f = s.future
                if f is None:
                    continue
                if f.done():
                    if s.warming:
                        try:
                            f.result()
                            s.warming, s.future = False, None
                            startup_failures = 0
                        except BaseException as exc:
                            s.kill()
                            startup_failures += 1
                            if startup_failures >= 3:
                                raise MrdError(
                                    f"worker processes fail to start: {type(exc).__name__}: {exc}"
                                ) from exc
                        continue
                    task = s.task
                    assert task is not None
                    try:
                        row = f.result()
                    except WriteError:
                        raise
                    except BrokenProcessPool:
                        code = s.exit_code()
                        s.kill()
                        row = failed_row(
                            task, CRASHED, f"the worker process died (exit code {code}) during the run"
                        )
                    except Exception as exc:  # e.g. the task or its result could not be pickled
                        s.kill()
                        row = failed_row(task, ERROR, f"{type(exc).__name__}: {exc}".splitlines()[0][:500])
                    else:
                        s.task, s.future = None, None
                    emit(row)
                elif s.task is not None and now - s.started > s.task.time_limit + hard_grace:
                    task = s.task
                    s.kill()
                    emit(
                        failed_row(
                            task,
                            TIMEOUT,
                            f"no answer within the time limit of {task.time_limit:g} s + "
                            f"{hard_grace:g} s grace: the worker was killed",
                            wall_time_s=now - s.started,
                        )
                    )
                elif s.warming and now - s.started > 120 + hard_grace:
                    s.kill()
                    raise MrdError("a worker process did not start within 2 minutes")
    except BaseException:
        for s in slots:
            s.kill()
        raise
    for s in slots:
        s.close()


