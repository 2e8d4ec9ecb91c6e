"""What the filled AUVs (``/world/auv_fill``, issue 21) cost: a MovingAI run recorded at standard and full
detail with the fill and without it, against the null recorder.

Run: ``python benchmarks/bench_auv_fill.py [--repeats 7] [--agents 50] [--map random-32-32-10]``. Needs
the MovingAI files in ../shared/benchmarks/movingai next to the repository (the map with its random-1
scenario, unit cost, as benchmarks/bench_recording.py). Prints a markdown table.

Each measurement is one whole ``record_run(iter_run(scenario), recorder)`` (planning included, set up as
``mrd record`` sets it up for that detail), CPU time of the process (all threads). "without" is the same
recorder with the fill's rows and static entity left out (its class swapped for one that keeps nothing):
the recording as it was before the fill. The variants take turns within each repetition (interleaved);
the table shows medians, the spread (min-max) and the ratios to the null recorder's run of the same
repetition. File sizes are of the last repetition (identical every time: recording is deterministic).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from mrd.recorders import NullRecorder, Recorder, RerunRecorder, channels_robot, record_run, static_entities
from mrd.recorders.rerun_recorder import records_plans

from mrd.scenario import Scenario
from mrd.scenario_files import movingai_scenario
from mrd.simulate import iter_run

MOVINGAI = Path(__file__).resolve().parents[1].parent / "shared" / "benchmarks" / "movingai"


class _NoFill:
    """The fill's rows left out: what the recorder wrote before ``/world/auv_fill``."""

    def __init__(self, info: Any) -> None:
        pass

    def row(self, step: int, robots: Sequence[int], xs: Sequence[int], ys: Sequence[int]) -> None:
        pass

    def columns(self) -> list[Any]:
        return []


@contextlib.contextmanager
def without_fill() -> Iterator[None]:
    swaps = [(channels_robot, "AuvFill", _NoFill), (static_entities, "log_auv_fill", lambda rec, info: None)]
    saved = [(module, name, getattr(module, name)) for module, name, _ in swaps]
    try:
        for module, name, value in swaps:
            setattr(module, name, value)
        yield
    finally:
        for module, name, value in saved:
            setattr(module, name, value)


def cpu(sc: Scenario, recorder: Recorder, detail: str | None) -> float:
    gc.collect()
    c0 = time.process_time()
    plans = detail is not None and records_plans(detail)
    record_run(iter_run(sc, capture_fields=detail == "full", plans=plans), recorder)
    return time.process_time() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="measurements per variant (median taken)")
    ap.add_argument("--agents", type=int, default=50)
    ap.add_argument("--map", default="random-32-32-10", help="a MovingAI map name (its random-1 scenario)")
    args = ap.parse_args()
    map_file = MOVINGAI / "maps" / f"{args.map}.map"
    if not map_file.exists():
        print(f"error: {map_file} not found", file=sys.stderr)
        return 2
    sc = movingai_scenario(map_file, MOVINGAI / "scen" / f"{args.map}-random-1.scen", args.agents)
    variants = [(d, f) for d in ("standard", "full") for f in (True, False)]
    times: dict[Any, list[float]] = {v: [] for v in [*variants, "null", "null-capture"]}
    ratios: dict[Any, list[float]] = {v: [] for v in variants}
    sizes: dict[Any, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeats + 1):  # round 0: warm-up, not counted
            null = cpu(sc, NullRecorder(), None)
            null_capture = cpu(sc, NullRecorder(), "full")
            got = {}
            for detail, fill in variants:
                out = Path(tmp) / f"{detail}-{fill}.rrd"
                with contextlib.nullcontext() if fill else without_fill():
                    got[(detail, fill)] = cpu(sc, RerunRecorder(out, detail), detail)
                sizes[(detail, fill)] = out.stat().st_size
            if rep == 0:
                continue
            times["null"].append(null)
            times["null-capture"].append(null_capture)
            for (detail, fill), t in got.items():
                times[(detail, fill)].append(t)
                ratios[(detail, fill)].append(t / (null_capture if detail == "full" else null))
    print(f"{args.map}, {args.agents} agents, {args.repeats} repeats, CPU seconds (median, min-max)\n")
    print("| variant | CPU s | x null | file KB |\n|---|---|---|---|")
    for key in ("null", "null-capture"):
        t = times[key]
        print(f"| {key} | {statistics.median(t):.3f} ({min(t):.3f}-{max(t):.3f}) | 1.00 | |")
    for detail, fill in variants:
        t, r = times[(detail, fill)], ratios[(detail, fill)]
        name = f"{detail} {'with fill' if fill else 'without fill'}"
        print(
            f"| {name} | {statistics.median(t):.3f} ({min(t):.3f}-{max(t):.3f}) | "
            f"{statistics.median(r):.2f} ({min(r):.2f}-{max(r):.2f}) | {sizes[(detail, fill)] / 1024:.1f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
