"""Issue 9's acceptance sweep: MovingAI instances with corner cutting off, every planner, outcome table.

Run: ``python benchmarks/sweep_deadlock.py [--movingai DIR] [--agents 10 20 40 80] [--cost unit octile]
[--planners ...] [--workers 2] [--max-steps 500]``. The same runs as the built-in batch specs
``movingai-unit`` / ``movingai-octile`` (``MRD_MOVINGAI=DIR mrd batch movingai-unit --out D``), without
recordings, printing one markdown table: per map and planner the instances solved (every robot at its
goal and zero validator violations, the MAPF convention), instances where every robot arrived (whatever
the collisions), robots reached, collisions by kind (from the validator on positions alone), escape starts
(mrdstar), and sum of costs / makespan summed over the instances where *every* planner brought every
robot home (so the sums compare the same instances). ``--json FILE`` also writes the raw rows.
Sum of costs: per robot the last step at which it was not yet at its goal for good, plus one.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

MAPS = (
    "random-32-32-10",
    "random-32-32-20",
    "room-32-32-4",
    "maze-32-32-2",
    "den312d",
    "warehouse-10-20-10-2-1",
)
PLANNERS = ("mrdstar", "mrdstar-no-escape", "mrdstar-paper", "naive", "pymapf-pibt", "pymapf-lacam")


def one(job: tuple[str, str, int, str, str, int]) -> dict[str, Any]:
    from mrd.scenario_files import movingai_scenario
    from mrd.simulate import run
    from mrd.validate import validate

    root, name, agents, cost, planner, max_steps = job
    sc = movingai_scenario(
        Path(root) / "maps" / f"{name}.map", Path(root) / "scen" / f"{name}-random-1.scen", agents,
        cost=cost, max_steps=max_steps,
    )  # fmt: skip
    t0 = time.process_time()
    res = run(sc, planner)
    cpu = time.process_time() - t0
    trajs = res.trajectories
    rep = validate(trajs, sc.obstacles(), sc.model)
    reached = [t[-1] == r.goal for t, r in zip(trajs, sc.robots, strict=True)]
    soc = 0
    for t, r in zip(trajs, sc.robots, strict=True):
        last = max((k for k, c in enumerate(t) if c != r.goal), default=-1)
        soc += last + 1
    escapes = defaultdict(int)
    for rec in res.steps:
        for e in rec.escapes:
            escapes[e.action] += 1
    return {
        "map": name, "agents": agents, "cost": cost, "planner": planner, "cpu": cpu,
        "solved": all(reached) and rep.ok, "reached": sum(reached), "robots": len(reached),
        "counts": rep.counts(), "soc": soc, "makespan": res.end.steps, "escapes": dict(escapes),
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--movingai", default=str(Path(__file__).resolve().parents[2] / "shared/benchmarks/movingai")
    )
    ap.add_argument("--agents", type=int, nargs="+", default=[10, 20, 40, 80])
    ap.add_argument("--cost", nargs="+", default=["unit", "octile"])
    ap.add_argument("--maps", nargs="+", default=list(MAPS))
    ap.add_argument("--planners", nargs="+", default=list(PLANNERS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-steps", type=int, default=500)
    ap.add_argument("--json", type=Path, help="also write the raw rows here")
    args = ap.parse_args()
    jobs = [
        (args.movingai, m, a, c, p, args.max_steps)
        for m in args.maps for a in args.agents for c in args.cost for p in args.planners
    ]  # fmt: skip
    with mp.get_context("spawn").Pool(args.workers) as pool:
        rows = list(pool.imap_unordered(one, jobs))
    if args.json:
        import json

        args.json.write_text(json.dumps(rows, indent=1))
    home_by = defaultdict(set)
    for r in rows:
        if r["reached"] == r["robots"]:
            home_by[(r["map"], r["agents"], r["cost"])].add(r["planner"])
    common = {k for k, v in home_by.items() if set(args.planners) <= v}
    print(f"{len(rows)} runs; instances where every planner brought every robot home: {len(common)}\n")
    print(
        "| map | planner | solved | all home | reached | vertex | swap | diag. crossing | escapes "
        "| SOC (common) | makespan (common) | CPU s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for m in args.maps:
        for p in args.planners:
            sel = [r for r in rows if r["map"] == m and r["planner"] == p]
            com = [r for r in sel if (r["map"], r["agents"], r["cost"]) in common]
            c = {k: sum(r["counts"][k] for r in sel) for k in ("vertex", "swap", "diagonal_crossing")}
            solved, reached, robots = (sum(r[k] for r in sel) for k in ("solved", "reached", "robots"))
            print(
                f"| {m} | {p} | {solved}/{len(sel)} | {sum(r['reached'] == r['robots'] for r in sel)} | "
                f"{reached}/{robots} | "
                f"{c['vertex']} | {c['swap']} | {c['diagonal_crossing']} | "
                f"{sum(r['escapes'].get('start', 0) for r in sel)} | {sum(r['soc'] for r in com)} | "
                f"{sum(r['makespan'] for r in com)} | {sum(r['cpu'] for r in sel):.1f} |"
            )
    bad = [
        r
        for r in rows
        if r["planner"] == "mrdstar"
        and (not r["solved"] or r["escapes"].get("guard") or r["escapes"].get("failed"))
    ]
    for r in sorted(bad, key=lambda r: (r["map"], r["agents"], r["cost"])):
        print(
            f"mrdstar not clean: {r['map']} {r['agents']} {r['cost']}: "
            f"reached {r['reached']}/{r['robots']}, {r['counts']}, {r['escapes']}"
        )


if __name__ == "__main__":
    main()
