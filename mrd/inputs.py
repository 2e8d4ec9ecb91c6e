"""Reading a user's input file with a size limit, refusing special files.

Every text input (``.map``, ``.scen``, scenario TOML, batch specs) is read through :func:`read_input`:
``--map /dev/zero`` would otherwise read until the process is killed and a FIFO would block forever.
Only regular files are read, and at most :data:`MAX_INPUT_BYTES` of them, checked before the bytes are
held in memory.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from mrd.errors import MapFormatError
from mrd.grid import MAX_MAP_CELLS

MAX_INPUT_BYTES = 4 * MAX_MAP_CELLS
"""256 MiB: room for the largest map :mod:`mrd.grid` accepts, one cell per row with CRLF endings
(3 bytes per cell) plus its header. No shipped or MovingAI file comes within 1% of it."""


def read_input(path: str | os.PathLike[str], limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; anything else is a MapFormatError.

    The file is opened with ``O_NONBLOCK`` so that a FIFO swapped in after the check cannot block the
    open, and read with a bound, so a file that grows after the check cannot exceed ``limit`` in memory.
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise MapFormatError("no such file", str(p)) from None
    except OSError as exc:
        raise MapFormatError(f"cannot read: {exc.strerror or exc}", str(p)) from None
    if stat.S_ISDIR(st.st_mode):
        raise MapFormatError("is a directory, not a file", str(p))
    if not stat.S_ISREG(st.st_mode):
        raise MapFormatError("is not a regular file (a device, FIFO or socket cannot be read)", str(p))
    if st.st_size > limit:
        raise MapFormatError(
            f"is {st.st_size:,} bytes, more than the {limit:,} bytes an input may have", str(p)
        )
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise MapFormatError(f"cannot read: {exc.strerror or exc}", str(p)) from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise MapFormatError("is not a regular file (a device, FIFO or socket cannot be read)", str(p))
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise MapFormatError(f"cannot read: {exc.strerror or exc}", str(p)) from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise MapFormatError(f"is more than the {limit:,} bytes an input may have", str(p))
    return data


def read_input_text(path: str | os.PathLike[str], limit: int = MAX_INPUT_BYTES) -> str:
    """:func:`read_input` decoded as UTF-8; a non-UTF-8 file is a MapFormatError naming the byte."""
    data = read_input(path, limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapFormatError(f"not a text file (byte {exc.start} is not UTF-8)", str(path)) from None
