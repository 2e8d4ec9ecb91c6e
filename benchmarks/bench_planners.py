"""Planner CPU time: mrdstar against LaCAM3 and pymapf's PIBT, LaCAM and prioritized planning, same instances.

Run: ``nice -n 10 python benchmarks/bench_planners.py [--agents 10 50 100 200] [--repeats 3] [--maps ...]
[--planners ...] [--cpu-limit S]``. Needs the ``peers`` extra for pymapf and LaCAM3 sources for
``benchmarks/lacam3.py`` (it says how to get them; without them its column says ``unavailable``).

* Instances: the first N rows of ``<map>-random-1.scen`` of the real MovingAI files in
  ``../shared/benchmarks/movingai`` (``--movingai DIR``); maps that are not there are skipped. Unit costs,
  corner cutting off, 8-connected (LaCAM3 in the 8-connected variant ``benchmarks/lacam3.py`` builds),
  MovingAI's scaled ``max_steps``. (An earlier version generated a ``random-64-64-10`` here; it was not
  the MovingAI map and its numbers did not carry over, so it is gone.)
* Work: mrdstar: one whole ``mrd.simulate.run`` (online, step by step, escape layer included, planned
  paths not built); pymapf: its offline solve (``solve_with_pymapf``) with **no time limit of its own**
  (the adapter's default is 10 s of wall clock, which turned slow solves into ratios); LaCAM3: its solve
  to the first solution, single-threaded (``--no-star --no-multi-thread``), by its own clock.
  LaCAM3 and pymapf solve the full-knowledge problem offline; mrdstar the online one.
* Timing: each sample is a child process bounded by ``RLIMIT_CPU`` (``--cpu-limit``); ``time.process_time``
  inside it around the solve. A sample that hits the bound is ``timeout`` and no ratio is made from it.
  Planners interleaved within each repeat; median and spread (min-max) over ``--repeats`` rounds.
* Columns: CPU s median [min-max]; ratio = mrdstar / peer (below 1: mrdstar is faster); mrdstar's time
  per step and its growth exponent over the agent counts of each map (least squares on log-log).
  ``status`` is the last repeat's (``timeout``, a solver failure, or ``N coll`` if the plan collides).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import scale_sweep as sw


def sample(planner: str, name: str, agents: int, cpu_limit: int) -> dict[str, Any]:
    if planner == "lacam3":
        return sw.run_lacam3(name, agents, 8, cpu_limit, 0)
    return sw.spawn(planner, name, agents, 8, cpu_limit)


def status(r: dict[str, Any]) -> str:
    if r.get("status") not in ("solved",):
        return str(r.get("status"))
    if r.get("collisions"):
        return f"{r['collisions']} coll"
    return "solved" if r.get("home") == r.get("agents") else f"{r.get('home')}/{r.get('agents')} home"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", type=int, nargs="+", default=[10, 50, 100, 200])
    ap.add_argument("--maps", nargs="+", default=["random-32-32-10", "den312d"])
    ap.add_argument("--planners", nargs="+", default=["mrdstar", "lacam3", "pymapf-pibt", "pymapf-lacam"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cpu-limit", type=int, default=120, help="RLIMIT_CPU per sample, seconds")
    ap.add_argument("--movingai", type=Path, default=sw.SHARED)
    args = ap.parse_args()
    sw.SHARED = args.movingai
    cases = [(m, a) for m in args.maps for a in args.agents if all(p.is_file() for p in sw.paths_of(m))]
    times: dict[tuple[str, int, str], list[float | None]] = {}
    last: dict[tuple[str, int, str], dict[str, Any]] = {}
    sw.spawn("mrdstar", "random-32-32-10", 5, 8, args.cpu_limit)  # the kernel cache warm
    for _ in range(args.repeats):
        for m, a in cases:
            for p in args.planners:
                r = sample(p, m, a, args.cpu_limit)
                ok = r.get("status") == "solved"
                times.setdefault((m, a, p), []).append(r.get("cpu_s") if ok else None)
                last[(m, a, p)] = r
    base = args.planners[0]
    print(f"CPU s per solve, median [min-max] of {args.repeats}, interleaved; RLIMIT_CPU {args.cpu_limit} s")
    print("LaCAM3 and pymapf: offline, full knowledge; mrdstar: online, step by step.\n")
    head = ["map", "agents", *args.planners, *(f"{base}/{p}" for p in args.planners[1:])]
    print("| " + " | ".join([*head, f"{base} ms/step", "status"]) + " |")
    print("|" + "---|" * (len(head) + 2))
    med: dict[tuple[str, int, str], float | None] = {}
    for m, a in cases:
        cells = []
        for p in args.planners:
            ts = times[(m, a, p)]
            done = [t for t in ts if t is not None]
            med[(m, a, p)] = statistics.median(done) if len(done) == len(ts) else None
            cells.append(
                f"{statistics.median(done):.3f} [{min(done):.3f}-{max(done):.3f}]"
                if len(done) == len(ts)
                else status(last[(m, a, p)])
            )
        b = med[(m, a, base)]
        peers = [med[(m, a, p)] for p in args.planners[1:]]
        ratios = [f"{b / v:.2f}" if b is not None and v else "-" for v in peers]
        steps = last[(m, a, base)].get("steps")
        per = f"{1000 * b / steps:.2f}" if b is not None and steps else "-"
        statuses = ", ".join(f"{p}: {status(last[(m, a, p)])}" for p in args.planners)
        print(f"| {m} | {a} | " + " | ".join(cells + ratios) + f" | {per} | {statuses} |")
    print()
    for m in args.maps:
        pts = [(math.log(a), math.log(v / last[(mm, a, base)]["steps"])) for mm, a in cases
               if mm == m and (v := med[(mm, a, base)]) is not None and last[(mm, a, base)].get("steps")]
        if len(pts) >= 2:
            xs, ys = zip(*pts, strict=True)
            mx, my = statistics.fmean(xs), statistics.fmean(ys)
            slope = sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x in xs)
            ns = ", ".join(str(round(math.exp(x))) for x in xs)
            print(f"{m}: {base} time per step grows as N^{slope:.2f} over N = {ns}")


if __name__ == "__main__":
    main()
