"""How mrdstar's CPU time grows with the number of agents, this checkout against a baseline checkout.

Run: ``python benchmarks/bench_scaling.py --base /tmp/base-checkout [--new CHECKOUT] [--maps ...]
[--agents 10 50 100 200 400] [--repeats 3]``. The baseline is another checkout of the repository (e.g.
``git worktree add /tmp/base c639d5e``), imported through ``PYTHONPATH``; both run with this
interpreter. MovingAI files are read from ../shared/benchmarks/movingai next to the repository.

Each measurement is one child process: it builds the MovingAI scenario (first N agents of
``<map>-random-1.scen``, all obstacles known, unit costs, no corner cutting), warms the compiled kernels
on a tiny run, then times ``mrd.simulate.run(sc, "mrdstar", plans=False)`` (what ``mrd run`` does) with
``time.process_time`` (CPU time). It also sums the CPU time spent in the escape layer
(``EscapeLayer.decide``, wrapped in the child only). In each of ``--repeats`` rounds both variants run
once, in turn, the first alternating (interleaved). The table gives the median over rounds and, in
brackets, the spread (min-max); the ratio is new / base of the medians. A child past ``--timeout``
wall-clock seconds is reported as a timeout, never as a number. The exponent is the slope of a
least-squares fit of log(CPU per step) against log(N) over the agent counts.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT.parent / "shared" / "benchmarks" / "movingai"

CHILD = r"""
import json, sys, time
from mrd.scenario_files import movingai_scenario
from mrd.simulate import run
from mrd import escape

spent = [0.0]
decide = escape.EscapeLayer.decide
def timed(self, *a, **k):
    t = time.process_time()
    try:
        return decide(self, *a, **k)
    finally:
        spent[0] += time.process_time() - t
escape.EscapeLayer.decide = timed
bench, name, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
warm = movingai_scenario(f"{bench}/maps/empty-8-8.map", f"{bench}/scen/empty-8-8-random-1.scen", 4)
run(warm, "mrdstar", plans=False)
import numpy as np
from mrd import joint_bfs
ptr, idx = np.array([0, 1, 2], dtype=np.int64), np.array([1, 0], dtype=np.int64)
if hasattr(joint_bfs, "bfs"):  # older checkouts
    joint_bfs.bfs(0, ptr, idx, 99)
if hasattr(joint_bfs, "DistTable"):
    joint_bfs.DistTable(0, ptr, idx, 99)[1]
sc = movingai_scenario(f"{bench}/maps/{name}.map", f"{bench}/scen/{name}-random-1.scen", n)
spent[0] = 0.0
t = time.process_time()
res = run(sc, "mrdstar", plans=False)
cpu = time.process_time() - t
print(json.dumps({"cpu": cpu, "escape": spent[0], "steps": res.end.steps, "status": res.end.status,
                  "where": escape.__file__}))
"""


def measure(root: Path, name: str, n: int, timeout: float) -> dict[str, object] | None:
    env = dict(os.environ, PYTHONPATH=str(root))
    try:
        out = subprocess.run(
            [sys.executable, "-c", CHILD, str(BENCH), name, str(n)],
            env=env, capture_output=True, text=True, timeout=timeout, check=True, cwd=root,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return None
    result: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    if not str(result["where"]).startswith(str(root)):
        raise SystemExit(f"{root}: the child imported {result['where']}")
    return result


def fmt(values: list[float]) -> str:
    if not values:
        return "timeout"
    return f"{statistics.median(values):.2f} [{min(values):.2f}-{max(values):.2f}]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="a checkout of the baseline commit")
    ap.add_argument("--new", type=Path, default=ROOT, help="the checkout to measure (default: this one)")
    ap.add_argument("--maps", nargs="+", default=["random-32-32-10", "den312d"], help="MovingAI map names")
    ap.add_argument("--agents", nargs="+", type=int, default=[10, 50, 100, 200, 400], help="agent counts")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved rounds per point")
    ap.add_argument("--timeout", type=float, default=900.0, help="wall-clock seconds per child")
    args = ap.parse_args()
    roots = {"base": args.base.resolve(), "new": args.new.resolve()}
    print("| map | N | steps | base CPU s | new CPU s | new/base | escape share base | escape share new |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    per_step: dict[tuple[str, str], list[tuple[int, float]]] = {}
    for name in args.maps:
        for n in args.agents:
            cpu: dict[str, list[float]] = {"base": [], "new": []}
            esc: dict[str, list[float]] = {"base": [], "new": []}
            steps: dict[str, set[str]] = {"base": set(), "new": set()}
            for k in range(args.repeats):
                order = ("base", "new") if k % 2 == 0 else ("new", "base")
                for v in order:
                    r = measure(roots[v], name, n, args.timeout)
                    if r is None:
                        continue
                    cpu[v].append(float(str(r["cpu"])))
                    esc[v].append(float(str(r["escape"])) / max(float(str(r["cpu"])), 1e-9))
                    steps[v].add(f"{r['steps']} {r['status']}")
            ratio = (
                f"{statistics.median(cpu['new']) / statistics.median(cpu['base']):.2f}"
                if cpu["new"] and cpu["base"]
                else "-"
            )
            shares = [f"{100 * statistics.median(esc[v]):.0f}%" if esc[v] else "-" for v in ("base", "new")]
            print(
                f"| {name} | {n} | {'/'.join(sorted(steps['base'] | steps['new']))} | {fmt(cpu['base'])} | "
                f"{fmt(cpu['new'])} | {ratio} | {shares[0]} | {shares[1]} |",
                flush=True,
            )
            for v in ("base", "new"):
                if cpu[v] and steps[v]:
                    t = int(next(iter(steps[v])).split()[0])
                    per_step.setdefault((name, v), []).append((n, statistics.median(cpu[v]) / max(t, 1)))
    print("\n| map | variant | exponent of CPU per step in N |")
    print("| --- | --- | --- |")
    for (name, v), pts in per_step.items():
        if len(pts) >= 2:
            x = np.log([p[0] for p in pts])
            y = np.log([p[1] for p in pts])
            slope = float(np.polyfit(x, y, 1)[0])
            print(f"| {name} | {v} | N^{slope:.2f} (N = {pts[0][0]}-{pts[-1][0]}) |")


if __name__ == "__main__":
    main()
