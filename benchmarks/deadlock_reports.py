"""Issue 11's deadlock check on a MovingAI sweep: false reports on solved runs, recall on failed ones.

Run: ``python benchmarks/deadlock_reports.py [--movingai DIR] [--agents 10 20 40] [--planners ...]
[--out DIR] [--workers 2]``. Writes a batch spec over the six maps of ``movingai-unit`` (random-1
scenarios, unit cost, corner cutting off, summary recordings), runs it with ``mrd batch`` and reads the
recordings back with ``mrd.analysis`` (the detectors' defaults), as a user would. Printed per planner:

* solved runs (every robot home, no validator collision) and the unresolved deadlock episodes reported on
  them: these are false reports, and must be 0;
* failed runs, their robots left short of their goals, and how many of those robots are inside an
  unresolved episode (recall: every one should be);
* resolved episodes (temporary waits) on all runs, shown as such by ``mrd analyze``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO.parent / "shared" / "benchmarks" / "movingai"
sys.path.insert(0, str(Path(__file__).resolve().parent))
from sweep_deadlock import MAPS, PLANNERS  # noqa: E402  (the same six maps and planners as that sweep)


def spec_text(movingai: Path, agents: list[int], planners: list[str]) -> str:
    rows = ",\n".join(
        f'  {{ map = "{movingai}/maps/{m}.map", scen = "{movingai}/scen/{m}-random-1.scen", '
        f"agents = {agents} }}"
        for m in MAPS
    )
    names = ", ".join(f'"{p}"' for p in planners)
    return (
        'name = "deadlock-reports"\n'
        f"planners = [{names}]\n"
        'cost = "unit"\ncorner_cutting = false\nmax_steps = 500\ndetail = "summary"\ntime_limit = 600\n'
        f"scenarios = [\n{rows},\n]\n"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--movingai", type=Path, default=BENCH)
    ap.add_argument("--agents", type=int, nargs="+", default=[10, 20, 40])
    ap.add_argument("--planners", nargs="+", default=list(PLANNERS))
    ap.add_argument("--out", type=Path, help="keep the batch here (default: a temporary folder)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    if not (args.movingai / "maps").is_dir():
        print(f"error: no MovingAI maps under {args.movingai}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="mrd-deadlocks-") as tmp:
        out = args.out or Path(tmp) / "batch"
        spec = Path(tmp) / "spec.toml"
        spec.write_text(spec_text(args.movingai.resolve(), args.agents, args.planners))
        cli = [sys.executable, "-c", "from mrd.cli import main; main()"]
        cmd = [*cli, "batch", str(spec), "--out", str(out), "-j", str(args.workers)]
        r = subprocess.run(cmd, env={**os.environ, "PYTHONPATH": str(REPO)})
        if r.returncode not in (0, 1):  # 1: some run failed to solve, which is what this looks at
            return r.returncode
        from mrd.analysis import names as n
        from mrd.analysis.report import analyze_files

        a = analyze_files(sorted((out / "runs").glob("*.rrd")))
    runs = a.run_table.set_index(n.RUN)
    dead = a.deadlocks
    unresolved = dead[~dead[n.RESOLVED].astype(bool)]
    in_open: set[tuple[str, int]] = {
        (str(run), int(r))
        for run, robots in zip(unresolved[n.RUN], unresolved[n.ROBOTS_INVOLVED], strict=True)
        for r in robots
    }
    stats: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for run, row in runs.iterrows():
        s = stats[str(row[n.PLANNER])]
        s["runs"] += 1
        ok = bool(row[n.SUCCESS])
        s["solved"] += ok
        here = dead[dead[n.RUN] == run]
        s["resolved episodes"] += int(here[n.RESOLVED].astype(bool).sum())
        if ok:
            s["unresolved on solved"] += int((~here[n.RESOLVED].astype(bool)).sum())
        else:
            s["failed"] += 1
    robots = a.robot_table
    for run, robot, reached in zip(robots[n.RUN], robots[n.ROBOT], robots[n.REACHED], strict=True):
        if reached:
            continue
        s = stats[str(runs.loc[run, n.PLANNER])]
        s["unreached robots"] += 1
        s["in an unresolved episode"] += (str(run), int(robot)) in in_open
    cols = ["runs", "solved", "unresolved on solved", "failed", "unreached robots",
            "in an unresolved episode", "resolved episodes"]  # fmt: skip
    print(f"MovingAI random-1, {', '.join(MAPS)}; agents {args.agents}; unit cost, no corner cutting")
    print("| planner | " + " | ".join(cols) + " | recall |")
    print("|---" * (len(cols) + 2) + "|")
    total: dict[str, int] = defaultdict(int)
    for planner in args.planners:
        s = stats[planner]
        for c in cols:
            total[c] += s[c]
        rec = f"{s['in an unresolved episode']}/{s['unreached robots']}" if s["unreached robots"] else "-"
        print(f"| {planner} | " + " | ".join(str(s[c]) for c in cols) + f" | {rec} |")
    rec = f"{total['in an unresolved episode']}/{total['unreached robots']}"
    print("| all | " + " | ".join(str(total[c]) for c in cols) + f" | {rec} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
