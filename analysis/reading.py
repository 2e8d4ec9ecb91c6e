"""Which recording is being read now, told to a supervising process (``mrd.crash_guard``).

The Rerun SDK can abort the whole process on a damaged file (a Rust panic): the parent process that
survives it can only name the file if the loader said which one it was opening. Off by default (no file
descriptor set): then :func:`now_reading` does nothing. Imports nothing, so that the forked child can set
it up before anything heavy is loaded.
"""

from __future__ import annotations

import contextlib
import os

_fd: int | None = None


def report_to(fd: int | None) -> None:
    """Write each path opened from now on, one per line, to file descriptor ``fd`` (None: stop)."""
    global _fd
    _fd = fd


def now_reading(path: object) -> None:
    """Tell the supervisor that ``path`` is being opened (best effort: a closed pipe is ignored)."""
    if _fd is None:
        return
    with contextlib.suppress(OSError):
        os.write(_fd, (str(path).replace("\n", "\\n") + "\n").encode(errors="replace"))
