"""Sending a recording's default blueprint with Rerun's public API, without its per-call leak (issues 14, 22).

Rerun's documented way to reuse a blueprint (docs: "Re-use blueprints across sessions and SDKs"):
``Blueprint.save(application_id, path)`` writes it as an ``.rbl`` stream, and ``log_file_from_contents``
imports those bytes into a recording (Rerun's ``.rrd``/``.rbl`` importer passes the messages on as they
are: the blueprint store, its chunks, its activation command). The file then holds the recording and one
blueprint store, as with ``send_blueprint``; nothing else in the file changes.

Why not ``send_blueprint``: in rerun-sdk 0.47 every call that takes a ``BlueprintLike``
(``RecordingStream.send_blueprint``, ``rr.send_blueprint``, ``save(default_blueprint=)``,
``set_sinks(default_blueprint=)``, ``connect_grpc``/``serve_grpc``/``spawn`` with one) goes through
``rerun.blueprint.api.create_in_memory_blueprint``: a fresh blueprint ``RecordingStream`` with a memory
sink whose storage holds a strong reference to its own stream, so the stream, its 2 batcher threads and
its buffers are never freed (not even by the cleanup of orphaned recordings ``rr.init`` does): ~1,440 KiB per
recording in a long-lived worker (300 recordings of paper/cst3-n after 30; tests/test_recording_memory.py,
``benchmarks/bench_memory.py``'s ``public-blueprint`` variant). ``Blueprint.save`` makes the same kind of
stream with a file sink instead, no cycle: when ``save`` returns the stream has been disconnected (its
``__del__``), the stream is complete, and the recorder's cleanup frees the stream.

``save`` writes into a pipe (``/dev/fd/<n>``), read by a thread while Rerun writes, never into a file:
Rerun's file sink only logs a failed write and then hangs the next flush (a full disk, a file-size limit;
see ``rerun_recorder._write_whole``). Where there is no ``/dev/fd`` the public ``send_blueprint`` is used.

One difference: ``save``'s activation command says ``make_active=True, make_default=True`` where the
former code sent ``make_active=False``: a viewer switches to a newly opened recording's layout even when
the user had edited the one shown.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import rerun as rr

from mrd import schema
from mrd.errors import WriteError

LAYOUT_FILE = "layout.rbl"
"""The name the layout is imported under: its ``.rbl`` suffix picks Rerun's importer; nothing is read."""
FD_DIR = Path("/dev/fd")
"""Where an open file descriptor has a path (Linux, macOS)."""
SAVE_BACKSTOP_S = 300.0
"""Wall-time backstop for Rerun to finish writing the layout (it takes milliseconds)."""


def _drain(fd: int, parts: list[bytes]) -> None:
    try:
        while chunk := os.read(fd, 1 << 16):
            parts.append(chunk)
    finally:
        os.close(fd)


def saved_blueprint(blueprint: rr.blueprint.Blueprint) -> bytes:
    """What ``blueprint.save`` writes (an ``.rbl`` stream, its footer last), read from a pipe."""
    r, w = os.pipe()
    parts: list[bytes] = []
    reader = threading.Thread(target=_drain, args=(r, parts), name="mrd-layout", daemon=True)
    reader.start()
    try:
        blueprint.save(schema.APPLICATION_ID, FD_DIR / str(w))
    finally:
        os.close(w)  # Rerun opened its own descriptor; the reader ends when Rerun closes it
    reader.join(SAVE_BACKSTOP_S)
    data = b"".join(parts)
    if reader.is_alive() or data[-12:-4] != schema.RRD_FOOTER_MAGIC:
        raise WriteError(f"Rerun did not finish the recording's layout ({len(data)} bytes)")
    return data


def send_default_blueprint(rec: rr.RecordingStream, blueprint: rr.blueprint.Blueprint) -> None:
    """Give ``rec`` ``blueprint`` as its default (and active) layout: ``saved_blueprint``, imported."""
    if not FD_DIR.is_dir():
        rec.send_blueprint(blueprint, make_active=False, make_default=True)  # leaks a stream (above)
        return
    rec.log_file_from_contents(LAYOUT_FILE, saved_blueprint(blueprint))
