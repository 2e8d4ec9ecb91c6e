"""Batch throughput: runs/minute of ``mrd batch`` on the paper suite at 1 and 2 workers (median of 3).

Run: ``python benchmarks/bench_batch.py [--workers 1 2] [--repeats 3] [--detail summary] [--spec paper]``.

Each repeat runs the whole built-in ``paper`` batch (43 scenes x mrdstar, naive = 86 runs) into a fresh
temporary folder, so it times exactly what ``mrd batch paper --out DIR`` does: worker start-up (spawn +
imports), the runs, their recordings, the metrics of every row and one Parquet part per run. The paper
scenes are tiny (most runs take a few milliseconds to plan), so this measures the batch machinery far
more than the planners; the ratio says how much of it parallelises. A markdown table goes to stdout.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from mrd.batch.runner import run_batch
from mrd.batch.spec import load_spec


def one(spec_name: str, workers: int, detail: str) -> tuple[float, int]:
    spec = load_spec(spec_name)
    spec = replace(spec, detail=detail)  # type: ignore[arg-type]
    with tempfile.TemporaryDirectory(prefix="mrd-bench-batch-") as tmp:
        t0 = time.perf_counter()
        report = run_batch(spec, Path(tmp) / "out", workers=workers)
        elapsed = time.perf_counter() - t0
    if report.exit_code != 0:
        raise SystemExit(f"benchmark batch failed: {report.counts}")
    return elapsed, report.ran


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--detail", default="summary", choices=["none", "summary", "standard", "full"])
    ap.add_argument("--spec", default="paper", help="a batch spec file or built-in batch name")
    args = ap.parse_args()

    rows = []
    for w in args.workers:
        times = []
        runs = 0
        for _ in range(args.repeats):
            elapsed, runs = one(args.spec, w, args.detail)
            times.append(elapsed)
            print(f"  workers={w}: {runs} runs in {elapsed:.2f} s", file=sys.stderr)
        med = statistics.median(times)
        rows.append((w, runs, med, 60.0 * runs / med))

    base = rows[0][3]
    print(f"`mrd batch {args.spec}` (detail {args.detail}), median of {args.repeats}; "
          f"{platform.python_version()}, {os.cpu_count()} CPUs\n")  # fmt: skip
    print("| workers | runs | median wall s | runs/min | ratio |")
    print("|---:|---:|---:|---:|---:|")
    for w, runs, med, rpm in rows:
        print(f"| {w} | {runs} | {med:.2f} | {rpm:.0f} | {rpm / base:.2f} |")


if __name__ == "__main__":
    main()
