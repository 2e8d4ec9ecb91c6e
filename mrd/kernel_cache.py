"""Where numba keeps the compiled kernels (``mrd.dstar_kernel``, ``mrd.joint_bfs``), decided once per process
before the first kernel is compiled: ``njit`` here is numba's, with ``cache`` set by that decision.

The first folder that can be written, in this order (docs/decisions.md, "Kernel cache"):

1. ``$NUMBA_CACHE_DIR``, when the user set it;
2. the package's own ``mrd/__pycache__`` (numba's default: an editable or user install);
3. the user cache folder ``$XDG_CACHE_HOME/mrd/numba`` (default ``~/.cache/mrd/numba``): a read-only
   install (site-packages owned by root, a container image). It is handed to numba as ``NUMBA_CACHE_DIR``,
   which child processes (batch workers) inherit, so they share it;
4. none: every process compiles the kernels again (10-20 s of CPU), and runs the same, with no error.

Nothing is imported here at module level but the standard library: ``mrd --version`` and the commands that
do not plan never load numba (it is imported by the first ``njit`` call, i.e. the first planning search).

The first compilation takes 10-20 s of CPU. ``first_use`` wraps the warm-up of the kernels: when the cache
looks cold (no index file of ``mrd.dstar_kernel`` newer than its source) it calls ``on_cold`` (the CLI sets
one that prints a single ``note:`` line when stderr is a terminal), and it holds a lock in the cache folder
so that processes starting together (a batch's workers) compile once: the first compiles, the others wait
and then load the result.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

PACKAGE_CACHE = Path(__file__).resolve().parent / "__pycache__"
KERNEL_SOURCE = Path(__file__).resolve().parent / "dstar_kernel.py"
LOCK_NAME = "mrd-kernel.lock"

on_cold: Callable[[KernelCache], None] | None = None
"""Called once, before a compilation on a cold cache (the CLI's one-line note); None: silent."""


@dataclass(frozen=True)
class KernelCache:
    """The decision: which folder (``where``) and its path; ``path`` is None when nothing is writable."""

    where: Literal["NUMBA_CACHE_DIR", "package", "user", "none"]
    path: Path | None

    @property
    def enabled(self) -> bool:
        return self.path is not None

    def cold(self) -> bool:
        """No index file of the D* Lite kernel newer than its source in the folder (best effort: numba also
        recompiles for another CPU or numba version, which this does not see)."""
        if self.path is None:
            return True
        try:
            source = KERNEL_SOURCE.stat().st_mtime
            return not any(p.stat().st_mtime >= source for p in self.path.rglob("dstar_kernel.*.nbi"))
        except OSError:
            return True


def user_folder() -> Path | None:
    """``$XDG_CACHE_HOME/mrd/numba``, else ``~/.cache/mrd/numba`` (None: no home folder is known)."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    if base and os.path.isabs(base):
        return Path(base) / "mrd" / "numba"
    try:
        return Path.home() / ".cache" / "mrd" / "numba"
    except RuntimeError:
        return None


def writable(folder: Path) -> bool:
    """The folder exists (made if needed) and a file can be created in it (numba's own test)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


@functools.cache
def setup() -> KernelCache:
    """Decide where the kernels are cached (the module docstring's order) and tell numba; once per process."""
    given = os.environ.get("NUMBA_CACHE_DIR", "")
    if given and writable(Path(given)):
        return KernelCache("NUMBA_CACHE_DIR", Path(given))
    if writable(PACKAGE_CACHE):
        if given:  # set but unusable: numba would try it first; the package folder it is
            _tell_numba("")
        return KernelCache("package", PACKAGE_CACHE)
    user = user_folder()
    if user is not None and writable(user):
        _tell_numba(str(user))
        return KernelCache("user", user)
    return KernelCache("none", None)


def _tell_numba(folder: str) -> None:
    """Numba reads ``NUMBA_CACHE_DIR`` when it is imported (and children inherit it); when something imported
    numba already, its ``numba.config.CACHE_DIR`` is set too (read when a kernel is decorated)."""
    if folder:
        os.environ["NUMBA_CACHE_DIR"] = folder
    else:
        os.environ.pop("NUMBA_CACHE_DIR", None)
    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = folder


def njit(**options: Any) -> Callable[[Callable[..., Any]], Any]:
    """numba's ``njit(cache=..., **options)``, the cache on when ``setup`` found a folder."""
    cache = setup().enabled
    from numba import njit as numba_njit

    decorate: Callable[[Callable[..., Any]], Any] = numba_njit(cache=cache, **options)
    return decorate


@contextlib.contextmanager
def first_use() -> Iterator[KernelCache]:
    """Around a process's first call of the kernels (``mrd.dstar_fast.warm_up``): the cold-cache note, and
    the folder's lock (``fcntl.flock``, where there is one) while compiling."""
    cache = setup()
    if not cache.cold():
        yield cache
        return
    if on_cold is not None:
        on_cold(cache)
    with _locked(cache.path):
        yield cache


@contextlib.contextmanager
def _locked(folder: Path | None) -> Iterator[None]:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on POSIX: each process compiles
        yield
        return
    if folder is None:
        yield
        return
    try:
        fh = open(folder / LOCK_NAME, "a")  # noqa: SIM115 - held across the yield
    except OSError:
        yield
        return
    with fh:
        fcntl.flock(fh, fcntl.LOCK_EX)  # released when the file is closed
        yield


def note(cache: KernelCache) -> str:
    """The CLI's one line before a first compilation."""
    if cache.path is None:
        return (
            "note: compiling the planning kernel (10-20 s of CPU); no writable cache folder, so every run "
            "compiles it (set NUMBA_CACHE_DIR to a writable folder)"
        )
    return f"note: compiling the planning kernel once (10-20 s of CPU; cached in {cache.path})"
