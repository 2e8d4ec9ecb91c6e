"""Render a recording with the real Rerun viewer, headless, to PNG files at chosen steps.

    python tools/viewer_screenshot.py RUN.rrd --steps 0,5,end --out shots/ [--view Grid] [--select R1]

Needs a Vulkan driver; on a machine without a GPU, Mesa's software one (Debian/Ubuntu:
``apt-get install -y mesa-vulkan-drivers``, which CI installs). The viewer is spawned headless on loopback
on a free port (``rerun --headless --bind 127.0.0.1``, driven through ``rr.Viewer``;
it dies with this process), the recording opened, the time cursor set and paused at each step, and once
the picture is stable the named view (default ``Grid``; ``all`` for the whole window) saved as
``<stem>-step<k>.png``.
With ``--select R1`` the same steps are shot again with that robot selected (``<stem>-step<k>-R1.png``),
through the viewer's intra-recording link ``recording://world/robots/R1``, the link a click makes. It takes
the robot's entity name (``/world/robots/<name>``: the id, with characters unsafe in a path as ``_``).
Used by ``tests/test_viewer.py`` and for looking at layouts by hand.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

STABLE_SHOTS = 2
"""A shot is taken once this many consecutive captures are identical: the software renderer needs a few
frames after the time cursor moves, and how many depends on the machine's load, so no fixed wait is
right. Each capture blocks until the viewer has painted it."""
MAX_SHOTS = 40
START_BACKSTOP_SECONDS = 180.0
"""How long the viewer may take to listen: a generous wall backstop for a loaded machine, not a wait."""


def free_loopback_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    with contextlib.suppress(OSError):
        for fd in os.listdir(f"/proc/{pid}/fd"):
            with contextlib.suppress(OSError):
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
    return inodes


def listening_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of each listening TCP socket process ``pid`` holds (Linux: /proc/net/tcp*); an
    IPv4-mapped IPv6 address is shown as its IPv4 one, another IPv6 address as ``[hex]``."""
    inodes = _socket_inodes(pid)
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError), open(table) as fh:
            for line in fh.readlines()[1:]:
                fields = line.split()
                if fields[3] != "0A" or fields[9] not in inodes:
                    continue
                raw, port = fields[1].rsplit(":", 1)
                if len(raw) == 8:
                    address = socket.inet_ntoa(struct.pack("<I", int(raw, 16)))
                elif raw.startswith("0000000000000000FFFF0000"):
                    address = socket.inet_ntoa(struct.pack("<I", int(raw[24:], 16)))
                else:
                    address = f"[{raw}]"
                found.append((address, int(port, 16)))
    return found


def listens_on(pid: int, port: int) -> bool:
    """Process ``pid`` itself listens on ``port``: another viewer that happens to answer does not count."""
    return any(p == port for _, p in listening_sockets(pid))


def spawn_headless(port: int, log: Any) -> subprocess.Popen[bytes]:
    """``rerun --headless`` on 127.0.0.1:``port``, in this process group (a killed test run takes it
    along) and, on Linux, with a death signal: it never outlives this process, even after a SIGKILL."""
    from mrd.cli.record import _die_with_parent, _rerun_binary

    cmd = [_rerun_binary(), "--headless", "--hide-welcome-screen", "--bind", "127.0.0.1", "--port", str(port)]
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                            env={**os.environ, "RERUN_APP_ONLY": "true"},
                            preexec_fn=_die_with_parent if sys.platform == "linux" else None)  # fmt: skip


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def headless_viewer(port: int | None = None) -> Iterator[Any]:
    """A headless viewer of our own, connected: on a free loopback port unless ``port`` is given, and
    ready only once that very process listens on it (never another viewer that holds the port)."""
    import rerun as rr

    for _attempt in range(3):  # a free port can be taken by someone else before the viewer binds it
        chosen = port or free_loopback_port()
        with tempfile.TemporaryFile() as log:
            proc = spawn_headless(chosen, log)
            deadline = time.monotonic() + START_BACKSTOP_SECONDS
            while proc.poll() is None and not listens_on(proc.pid, chosen) and time.monotonic() < deadline:
                time.sleep(0.05)  # polling for readiness, not a settle time
            if proc.poll() is not None or not listens_on(proc.pid, chosen):
                _stop(proc)
                log.seek(0)
                why = log.read().decode(errors="replace")[-2000:]
                if port is not None:
                    raise RuntimeError(f"the headless viewer did not listen on 127.0.0.1:{chosen}: {why}")
                continue
            try:
                yield rr.Viewer.connect(f"rerun+http://127.0.0.1:{chosen}/relay")
            finally:
                _stop(proc)
            return
    raise RuntimeError("the headless viewer could not start on a free loopback port (3 tries)")


def stable_screenshot(viewer: Any, view_id: Any) -> bytes:
    """The view's picture once the renderer has settled: ``STABLE_SHOTS`` identical captures in a row."""
    shots: list[bytes] = []
    for _ in range(MAX_SHOTS):
        try:
            png = viewer.take_screenshot(view_id) if view_id is not None else viewer.take_screenshot()
        except TimeoutError:  # the SDK waits 15 s for a paint; a loaded machine may need longer: ask again
            continue
        shots.append(png)
        if len(shots) >= STABLE_SHOTS and len(set(shots[-STABLE_SHOTS:])) == 1:
            return png
    raise RuntimeError(f"the viewer's picture did not settle in {MAX_SHOTS} captures")


def _loaded(viewer: Any) -> tuple[Any, int]:
    """The viewer's state once the opened recording's ``step`` timeline is there, and its last step (a
    large file is still loading right after ``open``: readiness, with a generous wall backstop)."""
    deadline = time.monotonic() + START_BACKSTOP_SECONDS
    while True:
        state = viewer.get_state()
        ends = [t.end for r in state.recordings for t in r.timelines if t.name == "step"]
        if ends and state.views:
            return state, max(ends)
        if time.monotonic() > deadline:
            raise RuntimeError("the viewer did not load the recording's step timeline")
        time.sleep(0.1)  # polling for readiness, not a settle time


def render(
    rrd: Path,
    steps: Sequence[int | str],
    out: Path,
    view: str = "Grid",
    port: int | None = None,
    select: str | None = None,
) -> list[Path]:
    """PNG files of ``view`` at each step (an int, or ``"end"`` for the last step); with ``select`` (a
    robot's entity name), then the same steps again with that robot's entity selected."""
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    with headless_viewer(port) as viewer:
        viewer.open(str(rrd.resolve()))
        state, last = _loaded(viewer)
        view_id = None
        if view != "all":
            matches = [v.view_id for v in state.views if v.name == view]
            if not matches:
                names = ", ".join(v.name for v in state.views)
                raise SystemExit(f"error: no view named {view!r} (views: {names})")
            view_id = matches[0]
        rounds = [""] if select is None else ["", select]
        for selected in rounds:
            if selected:
                viewer.open(f"recording://world/robots/{selected}")
            for step in steps:
                t = last if step == "end" else int(step)
                viewer.set_time("step", sequence=t, play_state="paused")
                png = stable_screenshot(viewer, view_id)
                path = out / f"{rrd.stem}-step{t}{'-' + selected if selected else ''}.png"
                path.write_bytes(png)
                written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rrd", type=Path)
    ap.add_argument("--steps", default="0,end", help="comma-separated steps; 'end' = the last one")
    ap.add_argument("--out", type=Path, default=Path("shots"))
    ap.add_argument("--view", default="Grid", help="a view name of the layout, or 'all'")
    ap.add_argument("--port", type=int, default=None, help="its port on 127.0.0.1 (default: a free one)")
    ap.add_argument("--select", metavar="NAME", help="also shoot the steps with this robot selected")
    args = ap.parse_args(argv)
    steps: list[int | str] = [s if s == "end" else int(s) for s in args.steps.split(",")]
    for p in render(args.rrd, steps, args.out, args.view, args.port, args.select):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
