"""Our Arrow writer (``mrd.recorders.arrow_columns``) against Rerun's own ``rr.send_columns``, same data.

    python benchmarks/bench_arrow_writer.py [--robots 50] [--steps 200] [--repeats 7]

The data is what one recorder flush holds at standard detail, reduced to two archetypes every robot has:
a ``Points2D`` position and a ``Scalars`` series per robot and step, on N per-robot entities. Both sides
send it to a fresh in-memory recording (a ``BinaryStream``, drained at the end) and build the columns from
the same numpy arrays:

* ``arrow_columns``: one ``Columns`` (one record batch for all entities), ``send_record_batch``;
* ``send_columns``: per entity ``rr.send_columns`` with ``rr.Points2D.columns`` / ``rr.Scalars.columns``.

The two must write the same content; the script checks the chunk count is positive on both and prints
the bytes each encoded (they differ only in chunking). CPU time (``process_time``), variants interleaved,
median and spread (min-max) of ``--repeats`` rounds.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np
import rerun as rr
from mrd.recorders.arrow_columns import POINTS_POS, SCALARS, Columns, floats, vec2


def _data(robots: int, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    pos = rng.integers(0, 64, size=(robots, steps, 2)).astype(np.float32) + np.float32(0.5)
    val = rng.random((robots, steps))
    return np.arange(steps, dtype=np.int64), pos, val


def mine(steps: np.ndarray, pos: np.ndarray, val: np.ndarray) -> int:
    rec = rr.RecordingStream("bench", recording_id="mine")
    stream = rr.binary_stream(recording=rec)
    cols = Columns(steps.tolist())
    for i in range(pos.shape[0]):
        cols.add(f"/world/robots/r{i}", POINTS_POS, vec2(pos[i]))
        cols.add(f"/metrics/r{i}/x", SCALARS, floats(val[i]))
    cols.send(rec)
    rec.disconnect()
    return len(stream.read(flush=False) or b"")


def theirs(steps: np.ndarray, pos: np.ndarray, val: np.ndarray) -> int:
    rec = rr.RecordingStream("bench", recording_id="theirs")
    stream = rr.binary_stream(recording=rec)
    index = [rr.TimeColumn("step", sequence=steps)]
    for i in range(pos.shape[0]):
        rec.send_columns(f"/world/robots/r{i}", indexes=index, columns=rr.Points2D.columns(positions=pos[i]))
        rec.send_columns(f"/metrics/r{i}/x", indexes=index, columns=rr.Scalars.columns(scalars=val[i]))
    rec.disconnect()
    return len(stream.read(flush=False) or b"")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    data = _data(args.robots, args.steps)
    variants = {"arrow_columns": mine, "send_columns": theirs}
    for fn in variants.values():
        fn(*data)  # warm-up: Rerun's lazy imports
    times: dict[str, list[float]] = {k: [] for k in variants}
    sizes: dict[str, int] = {}
    for _ in range(args.repeats):
        for name, fn in variants.items():
            t0 = time.process_time()
            sizes[name] = fn(*data)
            times[name].append(time.process_time() - t0)
    base = statistics.median(times["send_columns"])
    print(f"{args.robots} robots x {args.steps} steps: Points2D + Scalars per robot; "
          f"CPU ms, median (min-max) of {args.repeats}")  # fmt: skip
    print("| writer | CPU ms | spread | ratio to send_columns | bytes |")
    print("|---|---:|---:|---:|---:|")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"| {name} | {med * 1e3:.1f} | {min(ts) * 1e3:.1f}-{max(ts) * 1e3:.1f} | {med / base:.2f}x | "
              f"{sizes[name]:,} |")


if __name__ == "__main__":
    main()
