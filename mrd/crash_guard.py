"""Run a command that decodes recordings in a forked child, so that a crash of the Rerun SDK is one line.

The Rerun SDK is built with ``panic = "abort"``: when its Arrow decoder panics on a damaged file (seen in
the fuzz, on a recording with bytes deleted: arrow-buffer's "the offset of the new Buffer cannot exceed
the existing length"), the whole process dies with SIGABRT and a Rust backtrace, and no ``except`` can
stop it. ``mrd analyze``, ``compare`` and ``plot`` therefore run in a child process forked before anything
heavy is imported (importing Rerun starts threads, after which a fork is unsafe); the parent only waits.
If the child dies of a crash signal, the parent prints one ``error:`` line naming the recording being read
(the loader reports each file it opens through :mod:`mrd.analysis.reading`) and exits 2.

Everything else passes through unchanged: the child inherits the terminal (progress bars, colours), its
exit status is the parent's, Ctrl-C reaches both (the parent ignores it and returns the child's 130),
and SIGTERM or SIGHUP sent to the parent are forwarded. ``MRD_NO_FORK=1`` runs in one process.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import sys
from collections.abc import Callable
from types import FrameType
from typing import Any

from mrd import parent_death

Handler = Callable[[int, FrameType | None], Any] | int | signal.Handlers | None

READS_RECORDINGS = frozenset({"analyze", "compare", "plot"})
"""The commands whose work is decoding recordings (``mrd view`` starts Rerun's own viewer instead)."""
CRASH_SIGNALS = frozenset({signal.SIGABRT, signal.SIGSEGV, signal.SIGBUS, signal.SIGILL, signal.SIGFPE})


def wanted(argv: list[str]) -> bool:
    """Fork for this command line: a recording-reading command, on a platform with ``fork``, not disabled."""
    command = next((a for a in argv if not a.startswith("-")), None)
    return command in READS_RECORDINGS and hasattr(os, "fork") and os.environ.get("MRD_NO_FORK") != "1"


def run_forked(
    run: Callable[[], object],
    out_fd: int | None = None,
    err_fd: int | None = None,
    in_child: Callable[[], object] | None = None,
) -> int:
    """Run ``run()`` in a forked child and return its exit status (a crash becomes 2 and one line).

    For tests and the fuzz harness: ``out_fd``/``err_fd`` replace the child's stdout and stderr, and
    ``in_child`` runs first in the child (e.g. to set resource limits)."""
    sys.stdout.flush()
    sys.stderr.flush()
    report_r, report_w = os.pipe()  # the child writes the path of each recording it opens
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - runs in the child; its outcomes are checked from the parent
        os.close(report_r)
        parent_death.die_with_parent(signal.SIGTERM, parent=parent)
        if in_child is not None:
            in_child()
        os._exit(_child(run, report_w, out_fd, err_fd))
    os.close(report_w)
    forward = _forward_signals(pid)
    try:
        reading = _last_line(report_r)
        status = _wait(pid)
    except BaseException:  # e.g. a test's time bound fired in the parent: the child must not outlive it
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
        _wait(pid)
        raise
    finally:
        os.close(report_r)
        for sig, old in forward.items():
            signal.signal(sig, old)
    if os.WIFEXITED(status):
        return os.WEXITSTATUS(status)
    sig = signal.Signals(os.WTERMSIG(status))
    if sig in CRASH_SIGNALS:
        from mrd.errors import quote

        where = f" reading {quote(reading)}" if reading else ""
        message = (f"error: the Rerun SDK crashed ({sig.name}){where}: the recording is damaged, or was"
                   " written by a Rerun this one cannot read\n")  # fmt: skip
        os.write(err_fd if err_fd is not None else 2, message.encode())
        return 2
    return 128 + int(sig)  # SIGKILL (e.g. the OOM killer), SIGTERM...: the shell's convention


def _child(run: Callable[[], object], report_w: int, out_fd: int | None, err_fd: int | None) -> int:
    """The command, in the child; its exit status."""
    from mrd.analysis import reading  # tiny, no imports: the loader reports the files it opens here

    if out_fd is not None:
        os.dup2(out_fd, 1)
        sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), line_buffering=True)
    if err_fd is not None:
        os.dup2(err_fd, 2)
        sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), line_buffering=True)
    reading.report_to(report_w)
    code = 0
    try:
        run()
    except SystemExit as exc:
        code = _exit_code(exc.code)
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        code = 130
    except BaseException:
        import traceback

        traceback.print_exc()
        code = 1
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing more can be said
                stream.flush()
    return code


def _exit_code(code: object) -> int:
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    sys.stderr.write(f"{code}\n")
    return 1


def _last_line(fd: int) -> str:
    """Read the child's reports until it exits (the pipe's end closes with it); the last path reported."""
    tail = b""
    while True:
        try:
            data = os.read(fd, 65536)
        except InterruptedError:  # pragma: no cover - PEP 475 retries; kept for clarity
            continue
        if not data:
            break
        tail = (tail + data)[-8192:]
    lines = [line for line in tail.decode(errors="replace").split("\n") if line]
    return lines[-1] if lines else ""


def _wait(pid: int) -> int:
    while True:
        try:
            return os.waitpid(pid, 0)[1]
        except ChildProcessError:  # pragma: no cover - reaped elsewhere
            return 0
        except InterruptedError:  # pragma: no cover
            continue


def _forward_signals(pid: int) -> dict[int, Handler]:
    """Ctrl-C goes to the whole process group, so the child gets it itself: the parent ignores it. SIGTERM
    and SIGHUP are sent to the parent alone: it passes them on."""

    def forward(signum: int, frame: FrameType | None) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signum)

    old: dict[int, Handler] = {}
    old[signal.SIGINT] = signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        old[sig] = signal.signal(sig, forward)
    return old
