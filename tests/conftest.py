"""Every process a test starts dies with the test run, also when the run itself is killed (a CI timeout).

Processes that tests start through ``subprocess`` stay in the test run's process group (so a signal to
the group reaches them) unless a test asks for a session of its own, and on Linux each also gets a
death signal: SIGKILL the moment the test process dies, however it dies. A headless viewer left behind
by a killed run was once found serving on 0.0.0.0 46 minutes later. ``multiprocessing`` and Dask
workers are the product's own business: mrd gives them their own death handling.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from typing import Any

import pytest

PR_SET_PDEATHSIG = 1

# Bytecode caching for the test run: with PYTHONDONTWRITEBYTECODE set (as in some CI images and this
# project's own sandboxes), every process the suite starts compiles mrd's modules from source again and
# pytest rewrites every test module again in each xdist worker (7.5 s of CPU a worker, half of it that).
# Caching changes no behaviour; tests that are about the variable set it themselves.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

# A test run started in the background by a non-interactive shell (`cmd &`, nohup, some CI runners)
# inherits SIGINT ignored, and so would every process it starts: the Ctrl-C tests would then see their
# SIGINT ignored and the command run to the end. Handled here (a caught signal is reset to the default on
# exec), every child starts as under an interactive shell.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _death_signal() -> None:
    """In the child, before exec: SIGKILL when the parent (the test process) dies."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def _with_death_signal(preexec: Callable[[], object] | None) -> Callable[[], None]:
    def run() -> None:
        _death_signal()
        if preexec is not None:
            preexec()

    return run


if sys.platform == "linux":
    _popen_init = subprocess.Popen.__init__

    def _popen_init_dying_with_the_tests(self: subprocess.Popen[Any], *args: Any, **kwargs: Any) -> None:
        kwargs["preexec_fn"] = _with_death_signal(kwargs.get("preexec_fn"))
        _popen_init(self, *args, **kwargs)

    subprocess.Popen.__init__ = _popen_init_dying_with_the_tests  # type: ignore[method-assign]


# ---- how pytest-xdist shares the tests out (README: `-n auto`; `--dist loadgroup` in pyproject.toml) ----
SHARED_SCOPES = ("module", "session")


def _shared_fixtures(path: Any) -> frozenset[str]:
    """The module- and session-scoped fixtures this test file defines (one worker should build each once);
    ``request`` too when the file fetches fixtures by name (``getfixturevalue``)."""
    import ast

    try:
        text = path.read_text()
        tree = ast.parse(text)
    except (OSError, SyntaxError):
        return frozenset()
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            for dec in node.decorator_list:
                scope = [k.value for k in getattr(dec, "keywords", []) if k.arg == "scope"]
                if any(isinstance(v, ast.Constant) and v.value in SHARED_SCOPES for v in scope):
                    names.add(node.name)
    if "getfixturevalue" in text:  # fetched by name at run time: any test with `request`
        names.add("request")
    return frozenset(names)


def pytest_collection_modifyitems(config: Any, items: list[Any]) -> None:
    """The tests of a file that use one of its shared fixtures run on one worker (an ``xdist_group``), so
    the fixture is built once; every other test is handed out one by one, which keeps both workers busy to
    the end. A file whose shared fixture is cheap beside its tests says ``SPREAD_OVER_WORKERS = True``
    (each worker then builds it once)."""
    shared: dict[Any, frozenset[str]] = {}
    for item in items:
        path = item.path
        if path not in shared:
            shared[path] = _shared_fixtures(path)
        if getattr(getattr(item, "module", None), "SPREAD_OVER_WORKERS", False):
            continue
        used = set(getattr(item, "fixturenames", ()))
        if shared[path] & used:
            item.add_marker(pytest.mark.xdist_group(path.stem))


# ---- the warm test CLI stays warm ------------------------------------------------------------------------
@pytest.fixture(autouse=True)
def import_time_settings_restored() -> Iterator[None]:
    """A test that leaves a setting read at start-up changed (``PYTHON*``, ``NUMBA_*``, ``MRD_KERNEL``) fails:
    every later call of its worker would differ from the warm server's and run cold (Dask's nannies once set
    PYTHONHASHSEED so, and two tests of the server failed far from the cause)."""
    from tests.cli_server import import_time_settings

    before = import_time_settings(os.environ)
    yield
    after = import_time_settings(os.environ)
    changed = sorted(k for k in before.keys() | after.keys() if before.get(k) != after.get(k))
    assert not changed, f"the test left {changed} changed in the environment: restore them (monkeypatch)"
