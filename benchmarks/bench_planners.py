"""Planner CPU time: mrdstar against pymapf's PIBT, LaCAM and prioritized planning on the same instances.

Run: ``python benchmarks/bench_planners.py [--agents 10 50 100 200] [--repeats 3] [--maps ...]
[--planners ...]``. Needs the ``peers`` extra; MovingAI maps from ``../shared/benchmarks/movingai``
(``--movingai DIR``); maps that are not there are skipped.

* Instances: ``random-64-64-10`` is generated here (64x64, 10% obstacles from ``numpy.random.default_rng(0)``,
  robots on distinct random cells of the largest 8-connected free component, also seeded), because the
  shared MovingAI set has no 64x64 random map; ``random-32-32-10`` and ``den312d`` use the first N rows of
  their ``random-1`` scenario files. Unit costs, corner cutting off, max_steps 500.
* Work: each sample is one whole ``mrd.simulate.run`` of the instance: mrdstar plans online step by step
  (with its escape layer), the peers solve offline once and replay the plan. Both sides produce every
  robot's positions at every step; they do not do the same algorithmic work, which is the point of the
  comparison. Runs a peer leaves unsolved count with the time they took.
* Timing: ``time.process_time`` of the run, planners interleaved within each repeat (one round = every
  planner once per instance), median and spread (min-max) over ``--repeats`` rounds.
* Columns: CPU s median [min-max]; ratio = mrdstar / peer (below 1: mrdstar is faster); per-step time and
  the fitted growth exponent of mrdstar's time per step over the agent counts of each map
  (least squares on log-log; 1.0 = linear in N).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from mrd.scenario import RobotSpec, Scenario
from mrd.scenario_files import movingai_scenario
from mrd.simulate import run

SHARED = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"


def random_64(agents: int, seed: int = 0) -> Scenario:
    rng = np.random.default_rng(seed)
    truth = (rng.random((64, 64)) < 0.10).astype(np.uint8)
    free = truth == 0
    # largest 8-connected component of free cells, by flood fill
    label = np.full(truth.shape, -1, dtype=np.int64)
    best, best_size = -1, 0
    for sy, sx in zip(*np.nonzero(free), strict=True):
        if label[sy, sx] >= 0:
            continue
        k = int(sy) * 64 + int(sx)
        stack, size = [(int(sy), int(sx))], 0
        label[sy, sx] = k
        while stack:
            y, x = stack.pop()
            size += 1
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    ny, nx = y + dy, x + dx
                    if 0 <= ny < 64 and 0 <= nx < 64 and free[ny, nx] and label[ny, nx] < 0:
                        label[ny, nx] = k
                        stack.append((ny, nx))
        if size > best_size:
            best, best_size = k, size
    cells = [(int(x), int(y)) for y, x in zip(*np.nonzero(label == best), strict=True)]
    pick = np.random.default_rng(seed + 1)
    starts = [cells[i] for i in pick.permutation(len(cells))[:agents]]
    goals = [cells[i] for i in pick.permutation(len(cells))[:agents]]
    robots = tuple(RobotSpec(f"R{k + 1}", s, g) for k, (s, g) in enumerate(zip(starts, goals, strict=True)))
    return Scenario(name=f"random-64-64-10-{agents}", truth=truth, robots=robots, max_steps=500)


def instance(name: str, agents: int, root: Path) -> Scenario | None:
    if name == "random-64-64-10":
        return random_64(agents)
    m, s = root / "maps" / f"{name}.map", root / "scen" / f"{name}-random-1.scen"
    if not m.is_file() or not s.is_file():
        return None
    return movingai_scenario(m, s, agents, max_steps=500)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", type=int, nargs="+", default=[10, 50, 100, 200])
    ap.add_argument("--maps", nargs="+", default=["random-64-64-10", "random-32-32-10", "den312d"])
    ap.add_argument("--planners", nargs="+", default=["mrdstar", "pymapf-pibt", "pymapf-lacam", "pymapf-pp"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--movingai", type=Path, default=SHARED)
    args = ap.parse_args()
    cases = [(m, a, sc) for m in args.maps for a in args.agents if (sc := instance(m, a, args.movingai))]
    times: dict[tuple[str, int, str], list[float]] = {}
    info: dict[tuple[str, int, str], tuple[str, int]] = {}
    for _ in range(args.repeats):
        for m, a, sc in cases:
            for p in args.planners:
                t0 = time.process_time()
                res = run(sc, p)
                times.setdefault((m, a, p), []).append(time.process_time() - t0)
                info[(m, a, p)] = (res.end.status, res.end.steps)
    base = args.planners[0]
    print(f"CPU seconds per run (process_time), median [min-max] of {args.repeats}, interleaved\n")
    head = ["map", "agents", *(f"{p}" for p in args.planners), *(f"{base}/{p}" for p in args.planners[1:])]
    print("| " + " | ".join([*head, f"{base} ms/step", "status"]) + " |")
    print("|" + "---|" * (len(head) + 2))
    for m, a, _sc in cases:
        med = {p: statistics.median(times[(m, a, p)]) for p in args.planners}
        cells = [
            f"{med[p]:.3f} [{min(times[(m, a, p)]):.3f}-{max(times[(m, a, p)]):.3f}]" for p in args.planners
        ]
        ratios = [f"{med[base] / med[p]:.2f}" if med[p] > 0 else "-" for p in args.planners[1:]]
        steps = info[(m, a, base)][1]
        per_step = 1000 * med[base] / max(steps, 1)
        statuses = ", ".join(f"{p}: {info[(m, a, p)][0]}" for p in args.planners)
        print(f"| {m} | {a} | " + " | ".join(cells + ratios) + f" | {per_step:.2f} | {statuses} |")
    print()
    for m in args.maps:
        pts = [
            (math.log(a), math.log(statistics.median(times[(m, a, base)]) / max(info[(m, a, base)][1], 1)))
            for mm, a, _ in cases if mm == m
        ]  # fmt: skip
        if len(pts) >= 2:
            xs, ys = zip(*pts, strict=True)
            mx, my = statistics.fmean(xs), statistics.fmean(ys)
            slope = sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x in xs)
            print(
                f"{m}: {base} time per step grows as N^{slope:.2f} over N = "
                + ", ".join(str(a) for mm, a, _ in cases if mm == m)
            )


if __name__ == "__main__":
    main()
