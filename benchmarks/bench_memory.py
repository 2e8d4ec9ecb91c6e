"""Memory per recording in one long-lived process (issue 14): MiB of RSS growth per 1,000 recordings.

    python benchmarks/bench_memory.py [--runs 400] [--warmup 30] [--scenario paper/demo]

Each variant runs in its own fresh process (RSS is per process), recording ``--runs`` runs of the
scenario at standard detail through ``record_run(iter_run(...), RerunRecorder(...))``, the code path of
``mrd record`` and of a batch worker. The growth is measured after a warm-up and scaled to 1,000 runs.

* ``recorder``: the recorder as shipped;
* ``public-blueprint``: the same, but sending the blueprint with Rerun's ``send_blueprint`` (the code
  before the fix: that call leaks a stream per recording in Rerun 0.41 and 0.47, recorders/blueprint_send.py);
* ``planning-only``: the same runs without a recorder (the floor).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

VARIANTS = ("recorder", "public-blueprint", "planning-only")


def _rss() -> int:
    with open("/proc/self/statm", "rb") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def child(variant: str, runs: int, warmup: int, scenario: str) -> dict[str, float]:
    import warnings

    warnings.simplefilter("ignore")
    import mrd.recorders.rerun_recorder as rrmod
    from mrd.recorders.base import NullRecorder, record_run
    from mrd.recorders.rerun_recorder import RerunRecorder

    from mrd.scenario_files import load_scenario
    from mrd.simulate import iter_run

    if variant == "public-blueprint":
        rrmod._send_default_blueprint = lambda rec, bp: rec.send_blueprint(bp, make_active=False,  # type: ignore[assignment]
                                                                           make_default=True)
    sc = load_scenario(scenario)
    rss0 = 0
    t0 = 0.0
    with tempfile.TemporaryDirectory() as d:
        for i in range(warmup + runs):
            if i == warmup:
                rss0, t0 = _rss(), time.process_time()
            rec = NullRecorder() if variant == "planning-only" else RerunRecorder(Path(d) / "r.rrd")
            record_run(iter_run(sc, "mrdstar"), rec)
        cpu = time.process_time() - t0
    growth = _rss() - rss0
    return {"mib_per_1000": growth / 2**20 * 1000 / runs, "kib_per_run": growth / 1024 / runs,
            "rss_start_mib": rss0 / 2**20, "rss_end_mib": (rss0 + growth) / 2**20,
            "ms_per_run": cpu / runs * 1000}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=400)
    ap.add_argument("--warmup", type=int, default=30)
    ap.add_argument("--scenario", default="paper/demo")
    ap.add_argument("--variant", choices=VARIANTS, help=argparse.SUPPRESS)  # the child process
    args = ap.parse_args()
    if args.variant:
        print(json.dumps(child(args.variant, args.runs, args.warmup, args.scenario)))
        return
    rows = {}
    for v in VARIANTS:
        r = subprocess.run([sys.executable, __file__, "--variant", v, "--runs", str(args.runs), "--warmup",
                            str(args.warmup), "--scenario", args.scenario],
                           capture_output=True, text=True, check=True)  # fmt: skip
        rows[v] = json.loads(r.stdout.strip().splitlines()[-1])
    print(f"{args.runs} recordings of {args.scenario} (standard detail) after {args.warmup} warm-up runs")
    print("| variant | RSS start MiB | RSS end MiB | KiB per run | MiB per 1,000 runs | CPU ms per run |")
    print("|---|---|---|---|---|---|")
    for v, r in rows.items():
        print(f"| {v} | {r['rss_start_mib']:.0f} | {r['rss_end_mib']:.0f} | {r['kib_per_run']:.1f} | "
              f"{r['mib_per_1000']:.1f} | {r['ms_per_run']:.1f} |")
    base = rows["public-blueprint"]["mib_per_1000"]
    print(f"recorder / public-blueprint growth: {rows['recorder']['mib_per_1000'] / base:.3f}x")


if __name__ == "__main__":
    main()
