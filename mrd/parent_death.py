"""A child process that dies with its parent: the one place mrd asks Linux for a parent-death signal.

A process mrd starts (a batch worker, the viewer, the forked reader of ``mrd analyze``) must not outlive
mrd, even when mrd is killed outright (SIGKILL runs no cleanup). ``prctl(PR_SET_PDEATHSIG)`` makes the
kernel send a signal to the child when its parent exits; it needs no thread and no GIL in the child.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal this process gets when its parent exits (Linux)."""


def die_with_parent(sig: int = signal.SIGKILL, parent: int | None = None) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent exits (Linux; False elsewhere or
    when prctl is unavailable). With ``parent``, exit at once if that parent is already gone: it may have
    died before prctl took effect."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        ok = ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False
    if parent is not None and os.getppid() != parent:
        os._exit(0)
    return bool(ok)
