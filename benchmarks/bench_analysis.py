"""Analysis throughput: load + analyse 1,000 small recorded runs, reported as runs/s (median of 3).

Run: ``python benchmarks/bench_analysis.py [--files 1000] [--scenes 20] [--repeats 3] [--workers N]``.

~20 distinct small paper scenes are recorded once (mrdstar, standard detail), then copied round-robin into
``--files`` files in a temporary folder, so the timing covers exactly what ``mrd analyze DIR`` does:
decode every .rrd (RrdReader), compute every metric, run the validator and the three deadlock detectors.
With ``--workers N`` each repeat starts a fresh process pool, so worker start-up (spawn + imports) is
included; by default ``analyze_files`` decides (for this size: one process). Besides wall
time it prints the CPU time per run (this process plus its reaped workers, from getrusage), which does not
depend on what else shares the machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from mrd.analysis.report import analyze_files
from mrd.recorders.base import record_run
from mrd.recorders.rerun_recorder import RerunRecorder

from mrd.scenario_files import list_scenarios, load_scenario
from mrd.simulate import iter_run


def small_scenes(limit: int) -> list[str]:
    """Paper scenes on maps of at most 32 x 32 cells, in name order."""
    out = []
    for name in list_scenarios("paper"):
        sc = load_scenario(name)
        if sc.width * sc.height <= 32 * 32:
            out.append(name)
        if len(out) == limit:
            break
    return out


def _cpu() -> float:
    """User + system seconds of this process and of its terminated children (the pool's workers)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--files", type=int, default=1000)
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=None, help="worker processes (default: automatic)")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory(prefix="mrd-bench-analysis-") as tmp:
        root = Path(tmp)
        src = root / "src"
        runs = root / "runs"
        src.mkdir()
        runs.mkdir()
        scenes = small_scenes(args.scenes)
        t0 = time.perf_counter()
        originals = []
        for name in scenes:
            path = src / f"{name.replace('/', '_')}.rrd"
            record_run(iter_run(load_scenario(name), "mrdstar"), RerunRecorder(path))
            originals.append(path)
        t_record = time.perf_counter() - t0
        for i in range(args.files):
            f = originals[i % len(originals)]
            shutil.copy(f, runs / f"{i:05d}-{f.name}")
        files = sorted(runs.glob("*.rrd"))
        size = sum(f.stat().st_size for f in files)

        times, cpus = [], []
        for _ in range(args.repeats):
            c0 = _cpu()
            t0 = time.perf_counter()
            a = analyze_files(files, workers=args.workers)
            times.append(time.perf_counter() - t0)
            cpus.append(_cpu() - c0)
            assert len(a.run_table) == len(files) and not a.skipped
        med = statistics.median(times)
        print(f"python {platform.python_version()}, {os.cpu_count()} CPUs, {platform.machine()}")
        print(f"recorded {len(scenes)} scenes in {t_record:.1f} s; {len(files)} files, {size / 1e6:.1f} MB")
        print("analyse times (s): " + ", ".join(f"{t:.2f}" for t in times))
        print(f"median {med:.2f} s -> {len(files) / med:.0f} runs/s")
        cpu = statistics.median(cpus)
        print(f"CPU time {cpu:.2f} s (median) = {1000 * cpu / len(files):.1f} ms per run, all processes")


if __name__ == "__main__":
    sys.exit(main())
