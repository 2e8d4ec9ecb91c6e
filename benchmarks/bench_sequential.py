"""The escape layer's sequential fallback (``mrd.escape_plans.sequential_plan``) with its compiled path
search (``mrd.escape_bfs``) against the plain Python search (``MRD_KERNEL=python``, what it was before).

    python benchmarks/bench_sequential.py [--maps random-32-32-10 den312d] [--agents 30 100 200] [--repeats 5]

One group: the first N agents of ``<map>-random-1.scen`` (MovingAI files from ../shared/benchmarks/movingai
next to the repository), no outsiders, 8-connected without corner cutting, no step or work bound that
stops it early but the plan's own (``max_steps`` 10**6, ``max_work`` 10**9). Both variants must give the
same plan (checked). CPU time (``process_time``), variants interleaved (the first alternating), median and
spread (min-max) over ``--repeats`` rounds after one warm-up call each (the compiled search is compiled or
loaded from the cache there); the ratio is compiled / python of the medians.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

from mrd.escape_plans import sequential_plan
from mrd.lacam import JointGraph
from mrd.moves import MoveModel
from mrd.movingai import read_map, read_scen

BENCH = Path(__file__).resolve().parents[1].parent / "shared" / "benchmarks" / "movingai"


def _time(variant: str, graph: JointGraph, s: tuple[int, ...], g: tuple[int, ...]) -> tuple[float, object]:
    old = os.environ.pop("MRD_KERNEL", None)
    if variant == "python":
        os.environ["MRD_KERNEL"] = "python"
    try:
        t = time.process_time()
        plan = sequential_plan(graph, s, g, 10**6, 10**9)
        return time.process_time() - t, plan
    finally:
        os.environ.pop("MRD_KERNEL", None)
        if old is not None:
            os.environ["MRD_KERNEL"] = old


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="+", default=["random-32-32-10", "den312d"], help="MovingAI map names")
    ap.add_argument("--agents", nargs="+", type=int, default=[30, 100, 200], help="group sizes")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved rounds per point")
    args = ap.parse_args()
    print("| map | N | plan steps | python CPU s | compiled CPU s | compiled/python |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in args.maps:
        walls = np.asarray(read_map(BENCH / "maps" / f"{name}.map").states) != 0
        w = walls.shape[1]
        graph = JointGraph.build(walls, np.zeros_like(walls), MoveModel())
        for n in args.agents:
            rows = read_scen(BENCH / "scen" / f"{name}-random-1.scen")[:n]
            s = tuple(r.start[1] * w + r.start[0] for r in rows)
            g = tuple(r.goal[1] * w + r.goal[0] for r in rows)
            plans = {v: _time(v, graph, s, g)[1] for v in ("compiled", "python")}  # warm-up
            if plans["compiled"] != plans["python"]:
                raise SystemExit(f"{name} {n}: the two searches gave different plans")
            cpu: dict[str, list[float]] = {"compiled": [], "python": []}
            for k in range(args.repeats):
                for v in ("compiled", "python") if k % 2 == 0 else ("python", "compiled"):
                    cpu[v].append(_time(v, graph, s, g)[0])
            med = {v: statistics.median(x) for v, x in cpu.items()}
            spread = {v: f"{med[v]:.3f} [{min(x):.3f}-{max(x):.3f}]" for v, x in cpu.items()}
            plan = plans["compiled"]
            steps = "none" if not isinstance(plan, list) else str(len(plan) - 1)
            print(
                f"| {name} | {n} | {steps} | {spread['python']} | {spread['compiled']} | "
                f"{med['compiled'] / max(med['python'], 1e-9):.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
