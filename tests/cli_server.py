"""A warm ``mrd`` for the tests: the real command line, without paying its imports on every call.

Most of the suite's CPU went into starting ``mrd`` again and again: each ``python -c "from mrd.cli import
main; main()"`` imports typer, numba (and loads the compiled kernel), Rerun, pandas and pyarrow before the
command's own work, 1-2.5 s of CPU, and the replay, plugin, connectivity and docs tests make hundreds of
such calls. This server is a process that has imported all of that once; for each call it forks a child
that runs the product's own entry point (``mrd.__main__.main``) with the caller's arguments, working
folder, environment and standard streams (passed as file descriptors over a Unix socket), so a call costs
a fork and the command's own work.

A test-only shortcut, used only where it cannot change what a test checks:

* the child's streams are the caller's own (files or pipes, never a terminal), its exit status is the
  command's (a signal shows as ``-N``, as ``subprocess`` reports it);
* a call whose environment differs from the server's in anything read at import time (``MRD_KERNEL``,
  ``NUMBA_*``, ``PYTHON*``) runs the cold way, as do calls with ``MRD_TEST_COLD_CLI=1`` in the test
  process's environment (the whole suite then runs as before);
* tests about start-up, signals or process trees use real processes (``subprocess``), not this.

Forking after imports: importing Rerun (0.47) starts its runtime's threads (two ``tokio-rt-worker``) and
pyarrow's allocator one; a forked child has none of them, which is safe only while the commands need none:
the SDK's file sink and reader start what they need in the process that uses them (every recording and
reading test of the suite runs this way), and the compiled kernel is plain machine code. The fuzz fork
server relies on the same (``tests/fuzz/forkserver.py``). If that ever changes, calls hang and fail on their
timeout, never silently.

Process tree: when the test process exits it closes the server's standard input; the server then reaps
every call and exits, so the calls' CPU time counts for the test run as a fresh process's would. The
server dies with the test process (``PR_SET_PDEATHSIG``), each call's waiter with the server, and each
command with its waiter; a call that times out has its command's process group killed.

``run_python()`` runs a Python script (``python SCRIPT``, as the docs' examples are run) the same way, and
``run_code()`` a ``python -c`` under a CPU-time limit (the tests that bound a run's CPU).

``shim_dir()`` writes an executable ``mrd`` that lets shell examples call the warm ``mrd``: a
small script that sends its own argv, folder, environment and streams to the server and exits with the
command's status (or runs the real ``mrd`` if the server is not reachable).
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import resource
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
COLD_CLI = [sys.executable, "-c", "from mrd.cli import main; main()"]
SOCKET_ENV = "MRD_TEST_CLI_SOCKET"
IMPORT_TIME_KEYS = ("MRD_KERNEL",)
IMPORT_TIME_PREFIXES = ("NUMBA_", "PYTHON")
MAX_MESSAGE = 4 << 20

_server: subprocess.Popen[bytes] | None = None
_server_env: dict[str, str] = {}
_socket_path = ""


def import_time_settings(env: Mapping[str, str]) -> dict[str, str]:
    """The entries of ``env`` that a process reads when it starts or imports (a call differing in them runs
    cold)."""
    return {k: v for k, v in env.items() if k in IMPORT_TIME_KEYS or k.startswith(IMPORT_TIME_PREFIXES)}


def _start() -> str:
    """The server's socket path, starting the server on first use (one per test process)."""
    global _server, _server_env, _socket_path
    if _server is not None and _server.poll() is None:
        return _socket_path
    folder = tempfile.mkdtemp(prefix="mrd-cli-")
    _socket_path = os.path.join(folder, "s")
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    _server = subprocess.Popen([sys.executable, "-m", "tests.cli_server", _socket_path], env=env,
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE)  # fmt: skip
    assert _server.stdout is not None
    line = _server.stdout.readline()  # "ready" once it listens (or EOF if it died)
    if line.strip() != b"ready":
        raise RuntimeError("the test CLI server did not start")
    _server_env = import_time_settings(env)
    atexit.register(_stop)
    return _socket_path


def _stop() -> None:
    """End of input tells the server to reap what it started and exit (so their CPU time is counted)."""
    if _server is not None and _server.poll() is None:
        assert _server.stdin is not None
        _server.stdin.close()
        try:
            _server.wait(timeout=120)
        except subprocess.TimeoutExpired:
            _server.kill()
            _server.wait()


APPLIED_IN_CHILD = ("PYTHONPATH", "PYTHONDONTWRITEBYTECODE")
"""Import-time settings the command child applies itself (``sys.path``, ``sys.dont_write_bytecode``)."""


def warm(env: dict[str, str] | None) -> bool:
    """Whether a call with this environment may run on the warm server."""
    if os.environ.get("MRD_TEST_COLD_CLI") == "1" or not hasattr(os, "fork"):
        return False
    _start()

    def key(e: dict[str, str]) -> dict[str, str]:
        return {k: v for k, v in import_time_settings(e).items() if k not in APPLIED_IN_CHILD}

    return key(_server_env) == key(dict(os.environ if env is None else env))


def _request(
    req: dict[str, Any], fds: tuple[int, int, int], timeout: float | None, close: tuple[int, ...] = ()
) -> int:
    """Run one call on the server with these stdin/stdout/stderr descriptors; its exit status. ``close``:
    descriptors to close here once they are sent (the write ends of the caller's pipes)."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET) as s:
        try:
            s.connect(_start())
            socket.send_fds(s, [json.dumps(req).encode()], list(fds))
        finally:
            for fd in close:
                os.close(fd)
        s.settimeout(timeout)
        pid = 0
        try:
            pid = json.loads(s.recv(1024))["pid"]
            return int(json.loads(s.recv(1024))["code"])
        except TimeoutError:
            if pid:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(pid, signal.SIGKILL)
            raise


def run(
    args: list[str],
    *,
    cwd: Path | str | None = None,
    env: dict[str, str] | None = None,
    timeout: float | None = 600,
    input: str | None = None,
    fsize: int | None = None,
) -> subprocess.CompletedProcess[str]:
    """``subprocess.run([*COLD_CLI, *args], capture_output=True, text=True, ...)``, on the warm server
    when that cannot change the result. ``fsize``: a file-size limit (``RLIMIT_FSIZE``, SIGXFSZ ignored,
    so a write past it fails with EFBIG) for the command."""
    if input is not None or not warm(env):

        def limit() -> None:
            if fsize is not None:
                signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
                resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

        return subprocess.run([*COLD_CLI, *args], cwd=cwd, env=env, capture_output=True, text=True,
                              timeout=timeout, input=input, preexec_fn=limit)  # fmt: skip
    return _warm_call({"argv": list(args), "fsize": fsize}, cwd, env, timeout, ["mrd", *args])


def run_python(
    script: Path | str, *, cwd: Path | str | None = None, env: dict[str, str] | None = None,
    timeout: float | None = 600,
) -> subprocess.CompletedProcess[str]:
    """``subprocess.run([sys.executable, script], capture_output=True, text=True, ...)``, on the warm
    server (the script runs as ``__main__`` with mrd and its dependencies already imported) when that
    cannot change the result."""
    if not warm(env):
        return subprocess.run([sys.executable, str(script)], cwd=cwd, env=env, capture_output=True,
                              text=True, timeout=timeout)  # fmt: skip
    req = {"argv": [], "script": str(Path(script).resolve()), "fsize": None}
    return _warm_call(req, cwd, env, timeout, [sys.executable, str(script)])


def run_code(
    code: str, args: list[str], *, cpu: int, env: dict[str, str] | None = None, timeout: float | None = 600,
) -> subprocess.CompletedProcess[str]:
    """``python -c CODE ARGS`` under ``RLIMIT_CPU`` (soft ``cpu`` s, hard ``cpu + 5``: SIGXCPU ends it, as
    it would a fresh process; a forked child's CPU time starts at zero), on the warm server when that
    cannot change the result: for tests that bound a run's CPU time."""
    if not warm(env):

        def limit() -> None:
            resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))

        return subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True,
                              timeout=timeout, preexec_fn=limit)  # fmt: skip
    req = {"argv": list(args), "code": code, "fsize": None, "cpu": cpu}
    return _warm_call(req, None, env, timeout, [sys.executable, "-c", code, *args])


def _warm_call(
    req: dict[str, Any], cwd: Path | str | None, env: dict[str, str] | None, timeout: float | None,
    shown: list[str],
) -> subprocess.CompletedProcess[str]:
    """One call on the warm server, its streams captured as ``subprocess.run`` captures them."""
    env = dict(os.environ if env is None else env)
    req = {**req, "cwd": str(cwd or os.getcwd()), "env": env}
    (out_r, out_w), (err_r, err_w) = os.pipe(), os.pipe()  # pipes, as subprocess: no file-size limit on them
    chunks: dict[int, list[bytes]] = {out_r: [], err_r: []}
    readers = [threading.Thread(target=_drain, args=(fd, chunks[fd]), daemon=True) for fd in (out_r, err_r)]
    for t in readers:
        t.start()
    try:
        with open(os.devnull, "rb") as null:
            code = _request(req, (null.fileno(), out_w, err_w), timeout, close=(out_w, err_w))
    except TimeoutError:
        raise subprocess.TimeoutExpired(shown, timeout or 0) from None
    finally:
        for t in readers:
            t.join()
    stdout, stderr = (b"".join(chunks[fd]).decode(errors="replace") for fd in (out_r, err_r))
    return subprocess.CompletedProcess(shown, code, stdout, stderr)


def _drain(fd: int, into: list[bytes]) -> None:
    with open(fd, "rb", buffering=0) as f:
        while data := f.read(65536):
            into.append(data)


SHIM = """\
#!{python} -I
import json, os, socket, sys
path = os.environ.get({socket_env!r}, "")
try:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    s.connect(path)
except OSError:
    os.execv({python!r}, [{python!r}, "-c", "from mrd.cli import main; main()", *sys.argv[1:]])
msg = json.dumps({{"argv": sys.argv[1:], "cwd": os.getcwd(), "env": dict(os.environ)}}).encode()
socket.send_fds(s, [msg], [0, 1, 2])
json.loads(s.recv(1024))
code = json.loads(s.recv(1024))["code"]
if code < 0:  # the command died by a signal: so does the shim, as the command's own process would
    import signal
    signal.signal(-code, signal.SIG_DFL)
    os.kill(os.getpid(), -code)
sys.exit(code)
"""


def shim_dir(folder: Path) -> tuple[Path, dict[str, str]]:
    """A folder holding an executable ``mrd`` that calls the warm server, and the environment entries that
    point it there (prepend the folder to ``PATH``). Without a warm server the shim runs the real ``mrd``."""
    folder.mkdir(parents=True, exist_ok=True)
    shim = folder / "mrd"
    shim.write_text(SHIM.format(python=sys.executable, socket_env=SOCKET_ENV))
    shim.chmod(0o755)
    return folder, ({SOCKET_ENV: _start()} if warm(None) else {})


# ---- the server ------------------------------------------------------------------------------------
def _serve(path: str) -> None:
    import warnings

    warnings.simplefilter("ignore")
    from mrd import parent_death

    parent_death.die_with_parent(signal.SIGKILL)
    import matplotlib

    matplotlib.use("Agg")
    import mrd.analysis.plot
    import mrd.analysis.report  # noqa: F401
    import pandas  # noqa: F401
    import pyarrow  # noqa: F401
    import rerun  # noqa: F401

    from mrd import dstar_fast
    from mrd.cli import _register

    _register()
    if dstar_fast.kernel_available():
        dstar_fast.warm_up()
        _warm_joint_bfs()
    warnings.resetwarnings()
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    listener.bind(path)
    listener.listen(64)
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    events = selectors.DefaultSelector()
    events.register(listener, selectors.EVENT_READ)
    events.register(sys.stdin, selectors.EVENT_READ)  # end of input: the test process is done
    while True:
        ready = {key.fileobj for key, _ in events.select(timeout=1.0)}
        _reap(block=False)  # so that the commands' CPU time is counted for the test process
        if sys.stdin in ready:
            break
        if listener not in ready:
            continue
        conn, _ = listener.accept()
        data, fds, _, _ = socket.recv_fds(conn, MAX_MESSAGE, 3)
        if os.fork() == 0:
            listener.close()
            _wait_for(conn, json.loads(data), fds)
        for fd in fds:
            os.close(fd)
        conn.close()
    listener.close()
    os.unlink(path)
    os.rmdir(os.path.dirname(path))
    _reap(block=True)


def _reap(block: bool) -> None:
    while True:
        try:
            pid, _ = os.waitpid(-1, 0 if block else os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def _warm_joint_bfs() -> None:
    """Load the escape layer's compiled search too (numba compiles or loads it on its first call)."""
    import numpy as np

    from mrd import joint_bfs

    csr = (np.zeros(2, dtype=np.int64), np.zeros(0, dtype=np.int64))  # one cell, no moves
    with contextlib.suppress(Exception):  # a changed signature only costs the children a load
        joint_bfs.distances(0, [[]], -1, lambda: csr)


def _wait_for(conn: socket.socket, req: dict[str, Any], fds: list[int]) -> None:
    """The waiter: fork the command, tell the caller its pid, then its exit status."""
    from mrd import parent_death

    parent_death.die_with_parent(signal.SIGKILL)
    pid = os.fork()
    if pid == 0:
        conn.close()
        _command(req, fds)
    conn.send(json.dumps({"pid": pid}).encode())
    status = os.waitpid(pid, 0)[1]
    with contextlib.suppress(OSError):
        conn.send(json.dumps({"code": os.waitstatus_to_exitcode(status)}).encode())
    os._exit(0)


def _command(req: dict[str, Any], fds: list[int]) -> None:
    """The command: the product's entry point, as a fresh process would run it."""
    from mrd import parent_death

    os.setpgid(0, 0)
    parent_death.die_with_parent(signal.SIGKILL)
    signal.signal(
        signal.SIGINT, signal.default_int_handler
    )  # SIGPIPE and SIGXFSZ stay ignored, as Python has them
    for sig in (signal.SIGTERM, signal.SIGCHLD):
        signal.signal(sig, signal.SIG_DFL)
    for target, fd in enumerate(fds):
        os.dup2(fd, target)
        os.close(fd)
    os.environ.clear()
    os.environ.update(req["env"])
    extra = [p for p in req["env"].get("PYTHONPATH", "").split(os.pathsep) if p and p not in sys.path]
    sys.path[:0] = extra  # as a fresh interpreter would put them first
    sys.dont_write_bytecode = bool(req["env"].get("PYTHONDONTWRITEBYTECODE"))
    if req.get("fsize") is not None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (req["fsize"], req["fsize"]))
    if req.get("cpu") is not None:
        resource.setrlimit(resource.RLIMIT_CPU, (req["cpu"], req["cpu"] + 5))
    os.chdir(req["cwd"])
    script, source = req.get("script"), req.get("code")
    sys.argv = [script or ("-c" if source else "mrd"), *req["argv"]]
    if script:
        sys.path[0] = str(Path(script).resolve().parent)  # as ``python SCRIPT`` has it, not ``-m``'s folder
    elif source:
        sys.path[0] = ""  # as ``python -c`` has it
    code = 0
    try:
        if script:
            import runpy

            runpy.run_path(script, run_name="__main__")
        elif source:
            exec(compile(source, "<string>", "exec"), {"__name__": "__main__", "__builtins__": __builtins__})
        else:
            from mrd.__main__ import main

            main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if not isinstance(exc.code, int) and exc.code is not None:
            sys.stderr.write(f"{exc.code}\n")
    except BaseException:  # what an uncaught exception does in a fresh process
        import traceback

        traceback.print_exc()
        code = 1
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


if __name__ == "__main__":
    _serve(sys.argv[1])
