"""Local execution: worker processes that the driver owns (``multiprocessing``, spawned), one run at a time
each (a "slot"). When a worker dies only its slot breaks, so the run that killed it is known
(``crashed``, with the process's exit code); a hung worker is killed (the hard guard: time limit +
grace) without touching the rest; workers die with the driver (below).

Driver and worker talk over a pipe: the worker sends ``("ready", None)`` after its warm-up, then one
message per task it is sent: ``("row", row)``, ``("error", message)`` (the row could not be sent) or
``("write_error", message)`` (the output cannot be written: the batch stops). ``None`` tells it to exit.

A worker dies with its driver at once, whatever the driver died of (SIGKILL included): on Linux the
kernel sends it SIGKILL when the driver exits (``PR_SET_PDEATHSIG``, set first thing in the worker; it needs
no Python thread, so a compiled search holding the GIL cannot delay it), elsewhere a watchdog thread
notices within ``ORPHAN_POLL_SECONDS`` (the kernel's loops release the GIL). A worker whose pipe to the
driver breaks exits quietly (status 0, no traceback), and a run it finished meanwhile loses its recording:
nobody will write its row.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any

from mrd import parent_death
from mrd.batch.plan import RunTask
from mrd.batch.results import CRASHED, DEFAULT_HARD_GRACE, ERROR, POLL_SECONDS
from mrd.batch.worker import discard_recording, execute, failed_row, hard_timeout_row, warm_up
from mrd.errors import MrdError, WriteError

ORPHAN_POLL_SECONDS = 0.5
"""How often a worker checks that its driver still exists."""
STARTUP_SECONDS = 120.0
"""A worker that has not finished its warm-up (imports, the kernel's cache) by then is given up."""


def _context() -> Any:
    # spawn: workers start from a clean interpreter (no inherited threads from rich, Arrow or Rerun)
    return mp.get_context("spawn")


def die_with_parent(driver: int) -> bool:
    """SIGKILL this worker when its parent exits (exit now if the parent ``driver`` is already gone).
    False where prctl is unavailable (then only the watchdog works)."""
    return parent_death.die_with_parent(signal.SIGKILL, parent=driver)


def _exit_when_orphaned(driver: int) -> None:
    """Exit at once when the driver is gone: a SIGKILLed driver cannot stop its workers, and orphans
    would keep running (and hold the driver's stdout/stderr open) for minutes."""
    while True:
        time.sleep(ORPHAN_POLL_SECONDS)
        if os.getppid() != driver:  # re-parented: the driver died
            os._exit(0)


PIPE_BROKEN = (EOFError, BrokenPipeError, ConnectionResetError)
"""What a read or write on the pipe raises once the driver is gone."""


def _worker_main(conn: Connection, driver: int, plugins: tuple[str, ...]) -> None:
    """A worker process: warm up, then run each task the driver sends until it sends ``None``.

    Ctrl-C goes to the whole process group: only the driver handles it (and stops the workers)."""
    die_with_parent(driver)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_when_orphaned, args=(driver,), daemon=True).start()
    try:
        _serve(conn, driver, plugins)
    except PIPE_BROKEN:  # the driver is gone: nobody to tell
        os._exit(0)


def _serve(conn: Connection, driver: int, plugins: tuple[str, ...]) -> None:
    try:
        warm_up(plugins)
    except BaseException as exc:
        conn.send(("failed", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", None))
    while True:
        task = conn.recv()
        if task is None:
            return
        try:
            row = execute(task)
        except WriteError as exc:
            conn.send(("write_error", str(exc)))
            continue
        if os.getppid() != driver:  # the driver died during the run: no row will be written for it
            discard_recording(task)
            os._exit(0)
        try:
            conn.send(("row", row))
        except PIPE_BROKEN:
            discard_recording(task)
            raise
        except Exception as exc:  # a row that cannot be pickled (pickling fails before anything is sent)
            conn.send(("error", f"{type(exc).__name__}: {exc}".splitlines()[0][:500]))


class _Slot:
    """One worker process running at most one task."""

    def __init__(self, plugins: tuple[str, ...]) -> None:
        self.plugins = plugins
        self.proc: BaseProcess | None = None
        self.conn: Connection | None = None
        self.task: RunTask | None = None
        self.started = 0.0
        self.warming = False

    def start(self) -> None:
        """Start a fresh process and let it import everything (``warming`` until it says ready)."""
        ctx = _context()
        parent, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, os.getpid(), self.plugins), daemon=True)
        self.proc.start()
        child.close()
        self.conn = parent
        self.task, self.warming, self.started = None, True, time.monotonic()

    def submit(self, task: RunTask) -> None:
        assert self.conn is not None
        self.conn.send(task)
        self.task, self.warming, self.started = task, False, time.monotonic()

    def exit_code(self) -> int | None:
        if self.proc is None:
            return None
        self.proc.join(timeout=1.0)
        return self.proc.exitcode

    def kill(self) -> None:
        if self.proc is not None:
            with contextlib.suppress(Exception):
                self.proc.kill()
                self.proc.join(timeout=1.0)
        if self.conn is not None:
            self.conn.close()
        self.proc, self.conn, self.task, self.warming = None, None, None, False

    def close(self) -> None:
        """Let the worker exit on its own (then make sure it has)."""
        if self.conn is not None:
            with contextlib.suppress(OSError):
                self.conn.send(None)
        if self.proc is not None:
            self.proc.join(timeout=10.0)
        self.kill()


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

    def start_failed(why: str) -> None:
        nonlocal startup_failures
        startup_failures += 1
        if startup_failures >= 3:
            raise MrdError(f"worker processes fail to start: {why}")

    try:
        while queue or any(s.task is not None for s in slots):
            for s in slots:
                if s.proc is None:
                    s.start()
                elif not s.warming and s.task is None and queue:
                    s.submit(queue.popleft())
            ready = wait([s.conn for s in slots if s.conn is not None], timeout=POLL_SECONDS)
            now = time.monotonic()
            for s in slots:
                if s.conn is None:
                    continue
                if s.conn in ready:
                    task, warming = s.task, s.warming
                    try:
                        kind, payload = s.conn.recv()
                    except (EOFError, OSError):  # the process died
                        code = s.exit_code()
                        s.kill()
                        if warming:
                            start_failed(f"a worker exited with code {code} during its warm-up")
                        elif task is not None:
                            why = f"the worker process died (exit code {code}) during the run"
                            emit(failed_row(task, CRASHED, why))
                        continue
                    if kind == "ready":
                        s.warming, startup_failures = False, 0
                    elif kind == "failed":
                        s.kill()
                        start_failed(str(payload))
                    elif kind == "write_error":
                        raise WriteError(str(payload))
                    elif kind == "row":
                        s.task = None
                        emit(payload)
                    else:  # "error": the row could not be sent
                        assert task is not None
                        s.kill()
                        emit(failed_row(task, ERROR, str(payload)))
                elif s.task is not None and now - s.started > s.task.time_limit + hard_grace:
                    task = s.task
                    s.kill()
                    emit(hard_timeout_row(task, hard_grace, now - s.started, "killed"))
                elif s.warming and now - s.started > STARTUP_SECONDS + hard_grace:
                    s.kill()
                    raise MrdError("a worker process did not start within 2 minutes")
    except BaseException:
        for s in slots:
            s.kill()
        raise
    for s in slots:
        s.close()
