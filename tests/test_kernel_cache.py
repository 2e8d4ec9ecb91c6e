"""The compiled kernel's cache on a read-only install (issue 24, "Cold start"; mrd.kernel_cache).

The package is copied into a temporary folder laid out as a wheel installs it (``mrd/`` with ``recorders``,
``analysis`` and ``datasets`` inside), made read-only, and put first on ``PYTHONPATH``. As root, write
permission bits bind nobody, so the child then runs without the capabilities that override them
(``CAP_DAC_OVERRIDE``, ``CAP_DAC_READ_SEARCH``, ``CAP_FOWNER``, dropped from its bounding set before exec).
Two end-to-end runs compile the kernel (10-20 s of CPU each): into an empty user cache folder (then
populated; a second run loads it), and with no writable folder at all (compiled in the process, no
traceback). The decision's order is checked without numba.
"""

from __future__ import annotations

import ctypes
import json
import os
import pty
import shutil
import stat
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PR_CAPBSET_DROP = 24
DAC_CAPS = (1, 2, 3)  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, CAP_FOWNER


def _drop_dac_caps() -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in DAC_CAPS:
        if libc.prctl(PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def _read_only(root: Path) -> None:
    for path in [root, *root.rglob("*")]:
        mode = path.lstat().st_mode
        if not stat.S_ISLNK(mode):
            path.chmod(mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


def _writable_again(root: Path) -> None:
    for path in [root, *root.rglob("*")]:
        if not path.is_symlink():
            path.chmod(path.stat().st_mode | stat.S_IWUSR)


@pytest.fixture(scope="module")
def install(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A read-only copy of the package; the folder to put on PYTHONPATH."""
    site = tmp_path_factory.mktemp("readonly-install")
    skip = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(REPO / "mrd", site / "mrd", ignore=skip)
    for name in ("recorders", "analysis", "datasets"):
        shutil.copytree(REPO / name, site / "mrd" / name, ignore=skip)
    _read_only(site)
    probe = subprocess.run([sys.executable, "-c", f"open({str(site / 'mrd' / 'probe')!r}, 'w')"],
                           preexec_fn=_drop_dac_caps if os.geteuid() == 0 else None,
                           capture_output=True, check=False)  # fmt: skip
    if probe.returncode == 0:
        _writable_again(site)
        pytest.skip("a read-only folder cannot be made here (root with capabilities that cannot be dropped)")
    yield site
    _writable_again(site)


def _env(site: Path, home: Path, cache: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "MRD_KERNEL", "PYTHONPATH")}
    env.update(PYTHONPATH=str(site), HOME=str(home), XDG_CACHE_HOME=str(cache), PYTHONDONTWRITEBYTECODE="1")
    env.update(extra)
    return env


def _run(args: list[str], env: dict[str, str], cwd: Path, tty: bool = False) -> tuple[int, str, str]:
    """``python ARGS`` without the permission-overriding capabilities; stderr on a terminal if ``tty``."""
    master = slave = -1
    if tty:
        master, slave = pty.openpty()
    chunks: list[bytes] = []
    reader = None
    if tty:

        def read() -> None:
            while True:
                try:
                    data = os.read(master, 4096)
                except OSError:
                    return
                if not data:
                    return
                chunks.append(data)

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
    proc = subprocess.run([sys.executable, *args], env=env, cwd=cwd, stdout=subprocess.PIPE,
                          stderr=slave if tty else subprocess.PIPE, timeout=900, check=False,
                          preexec_fn=_drop_dac_caps if os.geteuid() == 0 else None)  # fmt: skip
    if tty:
        os.close(slave)
        assert reader is not None
        reader.join(timeout=30)
        os.close(master)
        err = b"".join(chunks).decode(errors="replace")
    else:
        err = proc.stderr.decode(errors="replace")
    return proc.returncode, proc.stdout.decode(errors="replace"), err


DECISION = (
    "import json; from mrd import kernel_cache as k; c = k.setup(); "
    "print(json.dumps([c.where, str(c.path)]))"
)


def test_the_cache_folder_is_the_first_writable_one(install: Path, tmp_path: Path) -> None:
    """Read-only package: NUMBA_CACHE_DIR when set and writable, else $XDG_CACHE_HOME/mrd/numba, else
    ~/.cache/mrd/numba, else none; numba itself is not imported for the decision."""
    home, cache, given = tmp_path / "home", tmp_path / "cache", tmp_path / "given"
    for folder in (home, cache, given):
        folder.mkdir()

    def decision(**extra: str) -> list[str]:
        code, out, err = _run(["-c", DECISION + "; import sys; assert 'numba' not in sys.modules"],
                              _env(install, home, cache, **extra), tmp_path)  # fmt: skip
        assert code == 0, err
        got: list[str] = json.loads(out)
        return got

    assert decision(NUMBA_CACHE_DIR=str(given)) == ["NUMBA_CACHE_DIR", str(given)]
    assert decision() == ["user", str(cache / "mrd" / "numba")]
    assert decision(XDG_CACHE_HOME="") == ["user", str(home / ".cache" / "mrd" / "numba")]
    _read_only(home)
    _read_only(cache)
    try:
        assert decision() == ["none", "None"]
        assert decision(NUMBA_CACHE_DIR=str(home / "x")) == ["none", "None"]
    finally:
        _writable_again(home)
        _writable_again(cache)


def test_a_read_only_install_caches_the_kernel_in_the_user_folder(install: Path, tmp_path: Path) -> None:
    home, cache = tmp_path / "home", tmp_path / "cache"
    home.mkdir()
    env = _env(install, home, cache)
    code, out, err = _run(["-m", "mrd", "run", "paper/demo"], env, tmp_path, tty=True)
    assert code == 0 and "solved" in out, err[-3000:]
    assert "Traceback" not in err
    folder = cache / "mrd" / "numba"
    assert [line for line in err.splitlines() if line.startswith("note:")] == [
        f"note: compiling the planning kernel once (10-20 s of CPU; cached in {folder})"
    ]
    assert list(folder.rglob("dstar_kernel.*.nbi")) and list(folder.rglob("*.nbc"))
    assert not list((install / "mrd").rglob("*.nbi"))
    code, out, err = _run(["-m", "mrd", "run", "paper/demo"], env, tmp_path, tty=True)  # warm: no note
    assert code == 0 and "solved" in out and "note:" not in err, err[-3000:]


def test_no_writable_cache_folder_compiles_in_the_process(install: Path, tmp_path: Path) -> None:
    home = tmp_path / "home"
    home.mkdir()
    _read_only(home)
    try:
        code, out, err = _run(["-m", "mrd", "run", "paper/demo"], _env(install, home, home), tmp_path)
    finally:
        _writable_again(home)
    assert code == 0 and "solved" in out, err[-3000:]
    assert "Traceback" not in err and err.strip() == ""  # stderr is no terminal: no note
    assert not list(home.rglob("*")) and not list((install / "mrd").rglob("*.nbi"))
