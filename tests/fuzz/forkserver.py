"""Run the fuzz cases of recording-reading commands as the product runs them: through ``mrd.crash_guard``.

``mrd analyze|compare|plot`` fork before Rerun is imported, because the Rerun SDK can abort the process on
a damaged file (a Rust panic). The fuzz harness cannot run those commands in-process (an abort would kill
the harness). This server is a separate process that has imported what those commands need; for each
case it forks a child that runs the real ``crash_guard.run_forked(cli_main)``, so a case costs a fork and
the command's own work (0.3 s of CPU per case instead of 1.0 s with a fresh import of Rerun).

A harness-only shortcut, unlike the product: the server has imported Rerun before it forks. Importing
Rerun starts threads, and a fork after that is safe only if the child needs none of them; the SDK's reader
starts its runtime on first use (checked: 20 of 20 forked analyses, and the fuzz's long runs). If that ever
changes, the cases hang and fail as ``hang``, never silently.

Bounds: the CPU limit is ``RLIMIT_CPU`` in the child (inherited by the guard's own child; SIGXCPU is a
"hang"), the wall backstop is a kill of the child's process group, and the memory bound is read from the
peak RSS of the command's process (``getrusage(RUSAGE_CHILDREN)``), so nothing has to run inside the case.

Protocol: one JSON request per line on stdin (``argv``, ``folder``, ``cpu``, ``wall``), one JSON reply per
line on stdout (``code``, ``stdout``, ``stderr``, ``peak``, ``timed_out``, ``seconds``).
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Reply:
    code: int
    stdout: str
    stderr: str
    peak: int
    timed_out: bool
    seconds: float


class ForkServer:
    """The client: starts the server on first use; ``run`` one case."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen[str] | None = None

    def _start(self) -> subprocess.Popen[str]:
        if self._proc is None or self._proc.poll() is not None:
            root = str(Path(__file__).resolve().parents[2])
            path = os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))
            cmd = [sys.executable, "-m", "tests.fuzz.forkserver"]
            self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                          env={**os.environ, "PYTHONPATH": path})  # fmt: skip
        return self._proc

    def run(self, argv: list[str], folder: Path, cpu: float, wall: float) -> Reply:
        proc = self._start()
        assert proc.stdin is not None and proc.stdout is not None
        proc.stdin.write(json.dumps({"argv": argv, "folder": str(folder), "cpu": cpu, "wall": wall}) + "\n")
        proc.stdin.flush()
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError("the fuzz fork server died")
        return Reply(**json.loads(line))

    def close(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            assert self._proc.stdin is not None
            self._proc.stdin.close()
            self._proc.wait(timeout=60)
        self._proc = None


def _serve() -> None:
    import warnings

    warnings.simplefilter("ignore")
    # what analyze, compare and plot import (see the module docstring on Rerun)
    import matplotlib
    import rerun  # noqa: F401

    matplotlib.use("Agg")
    import mrd.analysis.plot
    import mrd.analysis.report  # noqa: F401

    from mrd import crash_guard, parent_death
    from mrd.cli import main as cli_main

    base_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss << 10
    for line in sys.stdin:
        req: dict[str, Any] = json.loads(line)
        folder = Path(req["folder"])
        out, err = folder / ".fuzz-stdout", folder / ".fuzz-stderr"
        t0 = time.perf_counter()
        pid = os.fork()
        if pid == 0:  # the case: the product's own guarded path
            os.setpgid(0, 0)
            parent_death.die_with_parent(signal.SIGKILL)
            os.chdir(folder)
            cpu = max(1, int(req["cpu"] + 0.999))
            resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
            flags = os.O_WRONLY | os.O_CREAT
            fo, fe = os.open(out, flags, 0o600), os.open(err, flags, 0o600)
            argv = list(req["argv"])
            code = crash_guard.run_forked(lambda: cli_main(argv), out_fd=fo, err_fd=fe)  # noqa: B023 (runs now)
            peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss << 10
            (folder / ".fuzz-peak").write_text(str(peak))
            os._exit(code)
        timed_out, status = _wait(pid, float(req["wall"]))
        seconds = time.perf_counter() - t0
        code = os.waitstatus_to_exitcode(status) if status is not None else -9
        peak_file = folder / ".fuzz-peak"
        peak = int(peak_file.read_text()) if peak_file.exists() else 0
        reply = {"code": code, "stdout": _read(out), "stderr": _read(err), "peak": max(0, peak - base_rss),
                 "timed_out": timed_out, "seconds": seconds}  # fmt: skip
        for f in (out, err, peak_file):
            f.unlink(missing_ok=True)
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


def _wait(pid: int, wall: float) -> tuple[bool, int | None]:
    deadline = time.monotonic() + wall
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return False, status
        if time.monotonic() > deadline:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pid, signal.SIGKILL)
            return True, os.waitpid(pid, 0)[1]
        time.sleep(0.01)


def _read(path: Path) -> str:
    try:
        return path.read_bytes().decode(errors="replace")
    except OSError:
        return ""


if __name__ == "__main__":
    _serve()
