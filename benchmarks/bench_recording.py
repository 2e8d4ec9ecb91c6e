"""What recording costs: a 20-robot MovingAI run with each recorder, against the no-op recorder.

Run: ``python benchmarks/bench_recording.py [--repeats 7] [--agents 20]``. Needs the MovingAI files in
../shared/benchmarks/movingai next to the repository (random-32-32-10 with random-1, unit cost).
Prints a markdown table.

Each measurement is one whole ``record_run(iter_run(scenario), recorder)``, the planner set up as ``mrd
record`` sets it up for that detail (planned paths only where they are recorded; the null recorder's run
builds none, as ``mrd run``): planning plus, for Rerun,
creating the stream, writing the file, closing it (footer) and renaming it into place. The recorders take
turns within each repetition so that drift on a busy machine hits them alike; the table shows medians.
Both wall time and the process's CPU time (all its threads) are reported: on a shared machine the CPU
ratio is the steadier of the two. One warm-up round runs first and is reported separately: the first
``RerunRecorder`` in a process pays a one-off cost (Rerun's lazy imports and native start-up) that a long
batch does not pay again.

``full`` detail makes the planner capture its g/rhs fields too (that cost belongs to the detail level), so
its row is compared with the null recorder on the same capturing planner as well.

The SDK's floor (second table): the chunks of each detail's file, read back and sent again by plain
``rr.send_columns`` (one call per chunk, the same entities, components and rows) into a fresh in-memory
stream: what Rerun alone costs to encode the same bytes (stream set-up, ingestion, encoding, footer).
Timed in the same rounds, after each recording. mrd's share is the recording overhead (CPU above the null
recorder's run) minus that floor: buffering, Arrow conversion, the blueprint, properties, the write.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
from mrd.recorders import NullRecorder, Recorder, RerunRecorder, record_run
from mrd.recorders.rerun_recorder import records_plans

from mrd.scenario import Scenario
from mrd.scenario_files import movingai_scenario
from mrd.simulate import iter_run

DETAILS = ("summary", "standard", "full")
MOVINGAI = Path(__file__).resolve().parents[1].parent / "shared" / "benchmarks" / "movingai"
MAP = MOVINGAI / "maps" / "random-32-32-10.map"
SCEN = MOVINGAI / "scen" / "random-32-32-10-random-1.scen"


def timed(sc: Scenario, recorder: Recorder, capture: bool, plans: bool) -> tuple[float, float, int]:
    """Wall time and CPU time of the whole process (all threads: Rerun encodes and writes in its own)."""
    gc.collect()
    c0, t0 = time.process_time(), time.perf_counter()
    end = record_run(iter_run(sc, capture_fields=capture, plans=plans), recorder)
    return time.perf_counter() - t0, time.process_time() - c0, end.steps


class _Batch:
    """An Arrow array with its component descriptor (``rr.ComponentColumn`` takes any such batch)."""

    def __init__(self, descriptor: rr.ComponentDescriptor, array: pa.Array) -> None:
        self.descriptor, self.array = descriptor, array

    def component_descriptor(self) -> rr.ComponentDescriptor:
        return self.descriptor

    def as_arrow_array(self) -> pa.Array:
        return self.array


def plain_calls(path: Path) -> list[tuple[str, list[rr.TimeColumn], list[rr.ComponentColumn]]]:
    """Every data chunk of ``path`` as the arguments of one plain ``rr.send_columns`` call."""
    calls = []
    for chunk in rr.chunk.RrdReader(str(path)).stream().to_chunks():
        rb = chunk.to_record_batch()
        cols = []
        for f in rb.schema:
            md = f.metadata or {}
            if md.get(b"rerun:kind") != b"data":
                continue
            name, arch, ctype = (md[k].decode() if k in md else None for k in (
                b"rerun:component", b"rerun:archetype", b"rerun:component_type"))  # fmt: skip
            desc = rr.ComponentDescriptor(name or f.name, archetype=arch, component_type=ctype)
            arr = rb.column(f.name)
            off = arr.offsets.to_numpy()
            values = arr.values.slice(int(off[0]), int(off[-1] - off[0]))
            cols.append(rr.ComponentColumn(desc, _Batch(desc, values), lengths=np.diff(off)))
        index = [] if chunk.is_static else [rr.TimeColumn("step", sequence=rb.column("step").to_numpy())]
        calls.append((chunk.entity_path, index, cols))
    return calls


def floor(calls: list[tuple[str, list[rr.TimeColumn], list[rr.ComponentColumn]]]) -> float:
    """CPU seconds of plain ``rr.send_columns`` encoding ``calls`` into a fresh in-memory recording."""
    gc.collect()
    c0 = time.process_time()
    rec = rr.RecordingStream("mrd", recording_id="floor")
    rec.set_log_time_enabled(False)
    stream = rr.binary_stream(recording=rec)
    for entity, index, cols in calls:
        rr.send_columns(entity, indexes=index, columns=cols, recording=rec)
    rec.disconnect()
    stream.read(flush=False)
    return time.process_time() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="measurements per recorder (median taken)")
    ap.add_argument("--agents", type=int, default=20)
    args = ap.parse_args()
    if not MAP.is_file() or not SCEN.is_file():
        print(f"error: MovingAI files not found under {MOVINGAI}", file=sys.stderr)
        return 2
    sc = movingai_scenario(MAP, SCEN, args.agents, cost="unit")

    with tempfile.TemporaryDirectory(prefix="mrd-bench-") as tmp:
        out = Path(tmp)
        sizes: dict[str, int] = {}

        def rerun_case(detail: str) -> Callable[[], Recorder]:
            return lambda: RerunRecorder(out / f"{detail}.rrd", detail=detail)

        # (recorder, capture g/rhs fields, build planned paths): as `mrd record --detail` sets the planner
        # up; the null recorder runs the planner as `mrd run` does (no paths)
        cases: dict[str, tuple[Callable[[], Recorder], bool, bool]] = {
            "null": (NullRecorder, False, False),
            "summary": (rerun_case("summary"), False, records_plans("summary")),
            "standard": (rerun_case("standard"), False, records_plans("standard")),
            "full": (rerun_case("full"), True, records_plans("full")),
            "null + fields": (NullRecorder, True, False),
        }
        warm: dict[str, float] = {}
        for name, (make, capture, plans) in cases.items():
            warm[name], _, steps = timed(sc, make(), capture, plans)
        times: dict[str, list[float]] = {name: [] for name in cases}
        cpu: dict[str, list[float]] = {name: [] for name in cases}
        floors: dict[str, list[float]] = {name: [] for name in DETAILS}
        chunks: dict[str, int] = {}
        for _ in range(args.repeats):
            for name, (make, capture, plans) in cases.items():
                dt, dc, steps = timed(sc, make(), capture, plans)
                times[name].append(dt)
                cpu[name].append(dc)
                if name in DETAILS:
                    sizes[name] = (out / f"{name}.rrd").stat().st_size
                    calls = plain_calls(out / f"{name}.rrd")
                    chunks[name] = len(calls)
                    floors[name].append(floor(calls))

    med = {name: statistics.median(v) for name, v in times.items()}
    med_cpu = {name: statistics.median(v) for name, v in cpu.items()}
    robot_steps = args.agents * steps
    print(f"Recording overhead: {SCEN.name} x {args.agents} agents, unit cost, {steps} steps "
          f"({robot_steps} robot-steps); median of {args.repeats} runs")  # fmt: skip
    print(f"Python {platform.python_version()}, rerun-sdk {rr.__version__}, {platform.machine()}; "
          f"first RerunRecorder in the process (warm-up, not in the table): {warm['summary']:.3f} s "
          f"vs {warm['null']:.3f} s null\n")  # fmt: skip
    print("| recorder | wall s (median) | ratio to null | CPU s (median) | CPU ratio | file bytes "
          "| bytes / robot-step |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name in cases:
        base = "null + fields" if name == "null + fields" else "null"
        ratio, cpu_ratio = med[name] / med[base], med_cpu[name] / med_cpu[base]
        if name == "full":  # also against a planner that captures the fields too
            ratio_s = f"{ratio:.2f}x ({med[name] / med['null + fields']:.2f}x)"
            cpu_s = f"{cpu_ratio:.2f}x ({med_cpu[name] / med_cpu['null + fields']:.2f}x)"
        else:
            ratio_s, cpu_s = f"{ratio:.2f}x", f"{cpu_ratio:.2f}x"
        size = sizes.get(name)
        size_cols = f"{size:,} | {size / robot_steps:,.0f}" if size else "- | -"
        print(f"| {name} | {med[name]:.3f} | {ratio_s} | {med_cpu[name]:.3f} | {cpu_s} | {size_cols} |")
    print("\nThe SDK's floor: the same chunks sent by plain `rr.send_columns` (CPU s, median)\n")
    print("| detail | chunks | recording overhead (CPU above null) | SDK floor | mrd's share above it |")
    print("|---|---:|---:|---:|---:|")
    for name in DETAILS:
        base = "null + fields" if name == "full" else "null"
        over, fl = med_cpu[name] - med_cpu[base], statistics.median(floors[name])
        print(f"| {name} | {chunks[name]} | {over:.3f} | {fl:.3f} | {over - fl:.3f} |")
    print(
        f"\nload average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())} "
        f"(other processes inflate wall times; CPU time counts this process only)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
