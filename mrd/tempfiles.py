"""Names of the hidden temp files that every writer renames into place (whole files or none).

A temp name never contains the user's file name (a 300-character name would make it too long, a NUL or a
slash would break it): ``.mrd-<pid>-<hash of the destination name>-<random>.tmp`` beside the destination.
The pid lets a later run remove the temps of a process that was killed (``stale``) and nothing else: not
the temps of a writer that is still running, not files mrd did not create.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

PREFIX = ".mrd-"
SUFFIX = ".tmp"


def _tag(name: str) -> str:
    return hashlib.sha256(name.encode("utf-8", "surrogateescape")).hexdigest()[:10]


def temp_for(dest: Path) -> Path:
    """A fresh temp path beside ``dest`` for this process."""
    return dest.with_name(f"{PREFIX}{os.getpid()}-{_tag(dest.name)}-{uuid.uuid4().hex[:8]}{SUFFIX}")


@contextlib.contextmanager
def atomic_file(dest: Path) -> Iterator[BinaryIO]:
    """A binary file that appears as ``dest`` only when everything written reached the disk.

    The data goes to a temp file beside ``dest``; on leaving the block it is flushed, fsynced and closed
    (each of which raises on a full disk), then renamed over ``dest``. On any error the temp file is
    removed and the error propagates: ``dest`` is either the old file, absent, or whole.
    """
    tmp = temp_for(dest)
    try:
        with open(tmp, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _alive(pid: int) -> bool:
    """Whether a process runs; a zombie (killed, not yet reaped: common when its parent died too) is dead."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True  # no /proc (macOS...): the signal check is all there is
    return stat.rsplit(")", 1)[-1].split()[0] != "Z"  # the state follows the command name in parentheses


def stale(folder: Path, dest: Path | None = None) -> list[Path]:
    """mrd temps in ``folder`` (for ``dest`` only, if given) whose writing process no longer exists."""
    if not folder.is_dir():
        return []
    out = []
    for p in folder.glob(f"{PREFIX}*{SUFFIX}"):
        parts = p.name[len(PREFIX) : -len(SUFFIX)].split("-")
        if len(parts) != 3 or not parts[0].isdigit():
            continue
        if dest is not None and parts[1] != _tag(dest.name):
            continue
        if not _alive(int(parts[0])):
            out.append(p)
    return sorted(out)


def remove_stale(folder: Path, dest: Path | None = None) -> int:
    """Delete ``stale(folder, dest)``; returns how many went."""
    n = 0
    for p in stale(folder, dest):
        try:
            p.unlink()
            n += 1
        except OSError:
            pass
    return n
