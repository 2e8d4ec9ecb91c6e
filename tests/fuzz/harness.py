"""Run one fuzz case through the real ``mrd`` entry point, in-process, under a time and memory bound.

In-process keeps a case at milliseconds (a subprocess would pay ~1 s of imports each). The bounds:

* time: ``SIGPROF`` after ``time_limit`` seconds of the process's CPU time raises :class:`CaseTimeout`
  in the case, so a busy machine cannot turn a slow case into a "hang"; a wall-clock backstop
  (``SIGALRM`` after ``wall_limit``, by default 10x the CPU bound and at least 120 s) catches a case
  that blocks without using CPU (a blocking ``open`` of a FIFO is interrupted too);
* memory: a thread samples the process RSS every 5 ms; a case whose RSS rises more than ``memory_limit``
  bytes above its start is over the bound (it is stopped the same way as a timeout).

Outcome classes (``Outcome.kind``):

* ``success``: exit 0, or exit 1 (a run that ended without solving is a result, not an error);
* ``clean-error``: exit 2 with exactly one stderr line, starting ``error:``;
* anything else fails: ``traceback`` (an exception other than SystemExit left ``main``, or a traceback
  was printed), ``bad-exit`` (another exit status, or an exit-2 message that is not one ``error:``
  line), ``hang`` and ``memory``.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import signal
import threading
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from tests.fuzz.forkserver import ForkServer

OK_KINDS = ("success", "clean-error")


class CaseTimeout(BaseException):
    """Raised in the case by the alarm (a BaseException, so that ``except Exception`` cannot eat it)."""


class CaseMemory(BaseException):
    """Raised in the case when its RSS grew past the bound."""


@dataclass(frozen=True)
class Case:
    """One input: ``files`` are written into a fresh folder, ``{dir}`` in ``argv`` names that folder."""

    surface: str
    argv: tuple[str, ...]
    files: dict[str, bytes] = field(default_factory=dict)
    seed: int = 0


@dataclass(frozen=True)
class Outcome:
    kind: str
    code: int | None
    stderr: str
    detail: str = ""
    seconds: float = 0.0
    peak_rss_growth: int = 0


def _rss() -> int:
    with open("/proc/self/statm", "rb") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


class _MemoryWatch:
    """Samples RSS in a thread; over the bound it interrupts the main thread (SIGUSR1 -> CaseMemory)."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.start = _rss()
        self.peak = self.start
        self.over = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(0.005):
            r = _rss()
            self.peak = max(self.peak, r)
            if r - self.start > self.limit and not self.over:
                self.over = True
                os.kill(os.getpid(), signal.SIGUSR1)

    def __enter__(self) -> _MemoryWatch:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def default_wall_limit(cpu_limit: float) -> float:
    """The wall-clock backstop for a CPU bound: generous, since other work may hold both cores."""
    return max(120.0, 10.0 * cpu_limit)


@contextlib.contextmanager
def _bounds(cpu_limit: float, wall_limit: float) -> Iterator[None]:
    def on_timer(signum: int, frame: object) -> None:
        raise CaseTimeout

    def on_memory(signum: int, frame: object) -> None:
        raise CaseMemory

    old = {sig: signal.signal(sig, h) for sig, h in
           ((signal.SIGPROF, on_timer), (signal.SIGALRM, on_timer), (signal.SIGUSR1, on_memory))}  # fmt: skip
    signal.setitimer(signal.ITIMER_PROF, cpu_limit)
    signal.setitimer(signal.ITIMER_REAL, wall_limit)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.setitimer(signal.ITIMER_REAL, 0)
        for sig, handler in old.items():
            signal.signal(sig, handler)


def materialize(case: Case, folder: Path) -> list[str]:
    """Write the case's files into ``folder``; the argv with ``{dir}`` filled in."""
    for name, data in case.files.items():
        (folder / name).write_bytes(data)
    return [a.replace("{dir}", str(folder)) for a in case.argv]


def classify(code: object, stderr: str, escaped: BaseException | None) -> tuple[str, str]:
    if escaped is not None:
        return "traceback", "".join(traceback.format_exception(escaped))[-3000:]
    if "Traceback (most recent call last)" in stderr:
        return "traceback", stderr[-3000:]
    if code in (0, 1, None):
        return "success", ""
    lines = [line for line in stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error:")]
    if code == 2 and len(errors) == 1 and errors == lines[-1:]:
        # Rerun may warn (e.g. about a damaged file) on stderr before mrd's own verdict
        return "clean-error", ""
    return "bad-exit", f"exit {code!r}: {stderr[-2000:]}"


_SERVER = ForkServer()
atexit.register(_SERVER.close)
XCPU_EXIT = 128 + signal.SIGXCPU


def run_case(
    case: Case, folder: Path, time_limit: float = 20.0, memory_limit: int = 1 << 30,
    wall_limit: float | None = None,
) -> Outcome:  # fmt: skip
    """Run ``mrd <argv>`` in ``folder``; ``time_limit`` is in CPU seconds. In-process, except the commands
    the product runs in a forked child (``mrd.crash_guard``): those go through the fork server, as the
    product runs them."""
    from mrd import crash_guard
    from mrd.cli import main

    argv = materialize(case, folder)
    wall = default_wall_limit(time_limit) if wall_limit is None else wall_limit
    if crash_guard.wanted(argv):
        return _run_guarded(argv, folder, time_limit, memory_limit, wall)
    out, err = io.StringIO(), io.StringIO()
    code: object = None
    escaped: BaseException | None = None
    cwd = os.getcwd()
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    watch = _MemoryWatch(memory_limit)
    try:
        os.chdir(folder)
        bounds = _bounds(time_limit, wall)
        with watch, bounds, contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main(list(argv))
            except SystemExit as exc:
                code = exc.code
    except CaseTimeout:
        cpu, seconds = time.process_time() - cpu0, time.perf_counter() - t0
        detail = f"over {time_limit} CPU s or {wall} wall s (used {cpu:.1f} CPU s, {seconds:.1f} s)"
        return Outcome("hang", None, err.getvalue(), detail, seconds)
    except CaseMemory:
        return Outcome("memory", None, err.getvalue(), f"RSS grew over {memory_limit >> 20} MiB")
    except BaseException as exc:
        escaped = exc
    finally:
        os.chdir(cwd)
    seconds = time.perf_counter() - t0
    growth = watch.peak - watch.start
    if watch.over:
        return Outcome("memory", None, err.getvalue(), f"RSS grew {growth >> 20} MiB", seconds, growth)
    kind, detail = classify(code, err.getvalue(), escaped)
    return Outcome(kind, code if isinstance(code, int) else None, err.getvalue(), detail, seconds, growth)


def _run_guarded(argv: list[str], folder: Path, time_limit: float, memory_limit: int, wall: float) -> Outcome:
    """One case through ``crash_guard.run_forked`` in the fork server (tests/fuzz/forkserver.py)."""
    r = _SERVER.run(argv, folder, time_limit, wall)
    if r.timed_out or r.code == XCPU_EXIT:
        detail = f"over {time_limit} CPU s or {wall} wall s ({r.seconds:.1f} s)"
        return Outcome("hang", None, r.stderr, detail, r.seconds, r.peak)
    if r.peak > memory_limit:
        return Outcome("memory", None, r.stderr, f"peak RSS grew {r.peak >> 20} MiB", r.seconds, r.peak)
    if r.code < 0:
        return Outcome("bad-exit", None, r.stderr, f"killed by signal {-r.code}", r.seconds, r.peak)
    kind, detail = classify(r.code, r.stderr, None)
    return Outcome(kind, r.code, r.stderr, detail, r.seconds, r.peak)


def warm_up(folder: Path) -> None:
    """Pay the one-time costs (imports, numba's compile or cache load) before the first bounded case.

    On a fresh venv the kernel compiles in the first search, 13-18 s of CPU that would otherwise be
    charged to whichever case came first and make it look like a hang."""
    from mrd.dstar_fast import warm_up as warm_kernel

    warm_kernel()
    out = run_case(Case("warm-up", ("run", "paper/worked-example")), folder, time_limit=600.0)
    if out.kind != "success":
        raise RuntimeError(f"the fuzz warm-up run failed: {out.kind}: {out.stderr}{out.detail}")
