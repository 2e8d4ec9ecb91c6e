"""Sending a recording's default blueprint without Rerun's per-call leak (issue 14; issue 22 item 9).

The one place in mrd that uses non-public Rerun names, kept for a measured reason (below), with the public
call as the fallback when the SDK lacks them. Checked at each Rerun upgrade by tests/test_recording_memory.py
(RSS per recording in a long-lived process) and benchmarks/bench_memory.py (its ``public-blueprint``
variant).

Why no public call will do, in rerun-sdk 0.47: every public way to give a recording a blueprint
(``RecordingStream.send_blueprint``, ``rr.send_blueprint``, ``save(default_blueprint=)``,
``set_sinks(default_blueprint=)``, ``connect_grpc``/``serve_grpc``/``spawn`` with one) goes through
``rerun.blueprint.api.create_in_memory_blueprint``, which makes a fresh blueprint ``RecordingStream`` with
a memory sink and returns only the sink's storage; the storage holds a strong reference to its stream, only
that stream's ``disconnect()`` breaks the cycle, and the public calls never hand the stream out. A blueprint
stream cannot be reused across recordings either (each call makes a new one, and the plots' y ranges make
each run's blueprint different); ``Blueprint.save`` writes a separate ``.rbl`` file, not the default
blueprint inside the ``.rrd``. Measured on 0.47.0 (300 recordings of paper/cst3-n after 30): the public
call grows a worker by 1,370 KiB per recording, this function by 12 KiB.
"""

from __future__ import annotations

import rerun as rr
import rerun_bindings

from mrd import schema


def send_default_blueprint(rec: rr.RecordingStream, blueprint: rr.blueprint.Blueprint) -> None:
    """``rec.send_blueprint(blueprint, make_active=False, make_default=True)``, without its leak.

    In Rerun 0.41, and still in 0.47, every blueprint sent to a recording (``save(default_blueprint=)``,
    ``set_sinks``, ``send_blueprint``) is first logged into a throw-away blueprint ``RecordingStream`` with a
    memory sink (``rerun.blueprint.api.create_in_memory_blueprint``). That sink's storage holds a strong
    reference to its own stream, so the stream, its 2 batcher threads and its buffers are never freed, not
    even by ``flush_and_cleanup_orphaned_recordings``: 1.2-1.6 MiB per recording in a long-lived batch
    worker (measured on 0.41: 1,628 KiB/recording with the public call, 7 KiB with this; on 0.47: 1,240 KiB
    and 12 KiB; again on 0.47.0 for issue 22, 300 recordings of paper/cst3-n after 30: 1,370 KiB and 12 KiB,
    so the workaround stays; ``benchmarks/bench_memory.py``). The same steps
    are done here while keeping the stream, and its ``disconnect()`` swaps the memory sink out, which
    breaks the cycle; ``_close``'s cleanup then frees it. This needs four non-public names
    (``rerun_bindings.new_blueprint`` and ``send_blueprint``, ``RecordingStream._from_native``,
    ``Blueprint._log_to_stream``); without them (another SDK) the public call is used, and the leak test
    (tests/test_recording_memory.py) says whether that SDK still leaks. Revisit at each Rerun upgrade.
    """
    new_blueprint = getattr(rerun_bindings, "new_blueprint", None)
    send = getattr(rerun_bindings, "send_blueprint", None)
    if new_blueprint is None or send is None or not hasattr(blueprint, "_log_to_stream"):
        rec.send_blueprint(blueprint, make_active=False, make_default=True)
        return
    stream = rr.RecordingStream._from_native(
        new_blueprint(
            application_id=schema.APPLICATION_ID,
            make_default=False,
            make_thread_default=False,
            default_enabled=True,
        )
    )
    try:
        stream.set_time("blueprint", sequence=0)
        blueprint._log_to_stream(stream)
        storage = stream.memory_recording().storage
        send(storage, make_active=False, make_default=True, recording=rec.to_native())
    finally:
        stream.disconnect()
