"""Run one fuzz case through the real ``mrd`` entry point, in-process, under a time and memory bound.

In-process keeps a case at milliseconds (a subprocess would pay ~1 s of imports each). The bounds:

* time: ``SIGALRM`` after ``time_limit`` seconds raises :class:`CaseTimeout` in the case (a blocking
  ``open`` of a FIFO is interrupted too);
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


@contextlib.contextmanager
def _bounds(time_limit: float) -> Iterator[None]:
    def on_alarm(signum: int, frame: object) -> None:
        raise CaseTimeout

    def on_memory(signum: int, frame: object) -> None:
        raise CaseMemory

    old_alarm = signal.signal(signal.SIGALRM, on_alarm)
    old_usr1 = signal.signal(signal.SIGUSR1, on_memory)
    signal.setitimer(signal.ITIMER_REAL, time_limit)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_alarm)
        signal.signal(signal.SIGUSR1, old_usr1)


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


def run_case(case: Case, folder: Path, time_limit: float = 20.0, memory_limit: int = 1 << 30) -> Outcome:
    """Run ``mrd <argv>`` in-process with ``folder`` as the working directory."""
    from mrd.cli import main

    argv = materialize(case, folder)
    out, err = io.StringIO(), io.StringIO()
    code: object = None
    escaped: BaseException | None = None
    cwd = os.getcwd()
    t0 = time.perf_counter()
    watch = _MemoryWatch(memory_limit)
    try:
        os.chdir(folder)
        with watch, _bounds(time_limit), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main(list(argv))
            except SystemExit as exc:
                code = exc.code
    except CaseTimeout:
        return Outcome("hang", None, err.getvalue(), f"over {time_limit} s", time.perf_counter() - t0)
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
