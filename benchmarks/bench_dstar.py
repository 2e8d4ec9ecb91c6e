"""D* Lite timings on MovingAI maps: initial plan, incremental replan, from-scratch replan, C reference.

Run: ``python benchmarks/bench_dstar.py [--rows 15] [--repeats 3]``. Needs the MovingAI files in
../shared/benchmarks/movingai next to the repository. Prints a markdown table.

For each map, ``--rows`` long scen rows are used (rows whose optimal length is in the file's top
quarter, taken evenly spread in file order). Per row, each measurement is the best of ``--repeats``
runs; the table shows the median over rows (ratios: the median of the per-row ratios).

(a) initial plan: construct DStarLite + compute_shortest_path (construction allocates the flat arrays,
    which is part of what a first plan costs).
(b) replan: after an (untimed) initial plan the robot moves one step along its path, then the path cell
    3 cells ahead of its new position is blocked; timed is set_blocked + update() (km bump, rhs repair,
    ComputeShortestPath), i.e. what a robot does when its sensor reports the obstacle.
(c) from scratch: a new DStarLite on the changed map from the robot's new cell (construct + compute).
(d) scipy.sparse.csgraph.dijkstra from the goal over the whole map (no early exit), on the same
    8-connected octile graph without corner cutting; the CSR matrix is built once outside the timing.
    A compiled full-field search: a floor for what an interpreted single-query planner could hope for.
Each row's (b) and (c) path costs are checked to agree, and (a) against (d). "longer after block" counts
the rows where the blocked cell made the remaining path longer: on open maps an equally short way
around usually exists, and then the replan only repairs a few vertices.
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np
import numpy.typing as npt
import scipy
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mrd.dstar_lite import DStarLite
from mrd.grid import Cell
from mrd.moves import DIRECTIONS, MoveModel
from mrd.movingai import ScenRow, read_map, read_scen

BENCH = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
MAPS = ("Berlin_1_256", "den312d")
MODEL = MoveModel("octile", corner_cutting=False)
AHEAD = 3
T = TypeVar("T")


def build_csr(blocked: npt.NDArray[np.bool_]) -> csr_matrix:
    """The 8-connected octile graph without corner cutting, node id = y * W + x."""
    h, w = blocked.shape
    free = ~blocked
    src: list[npt.NDArray[np.int64]] = []
    dst: list[npt.NDArray[np.int64]] = []
    wts: list[npt.NDArray[np.float64]] = []
    ys, xs = np.mgrid[0:h, 0:w]
    for dx, dy in DIRECTIONS:
        tx, ty = xs + dx, ys + dy
        ok = free & (tx >= 0) & (tx < w) & (ty >= 0) & (ty < h)
        ok[ok] &= free[ty[ok], tx[ok]]
        if dx and dy:
            ok[ok] &= free[ys[ok], tx[ok]] & free[ty[ok], xs[ok]]
        src.append((ys[ok] * w + xs[ok]).astype(np.int64))
        dst.append((ty[ok] * w + tx[ok]).astype(np.int64))
        wts.append(np.full(int(ok.sum()), math.sqrt(2.0) if dx and dy else 1.0))
    n = h * w
    return csr_matrix((np.concatenate(wts), (np.concatenate(src), np.concatenate(dst))), shape=(n, n))


def best_of(repeats: int, fn: Callable[[], object]) -> float:
    """Shortest wall time of ``repeats`` calls (the least disturbed run)."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def best_of_prepared(repeats: int, setup: Callable[[], T], fn: Callable[[T], object]) -> float:
    """Like best_of, but each call gets a fresh ``setup()`` result, made outside the timing."""
    best = math.inf
    for _ in range(repeats):
        state = setup()
        t0 = time.perf_counter()
        fn(state)
        best = min(best, time.perf_counter() - t0)
    return best


def initial(blocked: npt.NDArray[np.bool_], start: Cell, goal: Cell) -> DStarLite:
    d = DStarLite(blocked, start, goal, MODEL)
    d.compute_shortest_path()
    return d


@dataclass
class RowResult:
    length: float
    t_initial: float
    t_replan: float
    t_scratch: float
    t_scipy: float
    exp_initial: int
    exp_replan: int
    exp_scratch: int
    detour: bool
    """Whether blocking the cell made the remaining path longer (on open maps it often does not)."""


def pick_rows(rows: list[ScenRow], k: int) -> list[ScenRow]:
    cut = float(np.quantile([r.optimal_length for r in rows], 0.75))
    long_rows = [r for r in rows if r.optimal_length >= cut]
    return [long_rows[i * len(long_rows) // k] for i in range(min(k, len(long_rows)))]


def bench_row(
    blocked: npt.NDArray[np.bool_], graph: csr_matrix, row: ScenRow, repeats: int
) -> RowResult | None:
    w = blocked.shape[1]
    goal = row.goal
    base = initial(blocked, row.start, goal)
    path = base.path()
    if len(path) < AHEAD + 3:  # the blocked cell must not be the goal
        return None
    robot, wall = path[1], path[1 + AHEAD]
    first_dir = DIRECTIONS.index((robot[0] - path[0][0], robot[1] - path[0][1]))
    changed = blocked.copy()
    changed[wall[1], wall[0]] = True

    t_initial = best_of(repeats, lambda: initial(blocked, row.start, goal))

    def prepared() -> DStarLite:
        d = initial(blocked, row.start, goal)
        d.move_start(robot)
        return d

    replanned: list[DStarLite] = []

    def replan(d: DStarLite) -> None:
        d.set_blocked(wall, True)
        d.update()
        replanned.append(d)

    t_replan = best_of_prepared(repeats, prepared, replan)
    t_scratch = best_of(repeats, lambda: initial(changed, robot, goal))
    scratch = initial(changed, robot, goal)
    inc = replanned[-1]
    if abs(inc.path_cost - scratch.path_cost) > 1e-9:
        raise SystemExit(f"row {row.index}: replan cost {inc.path_cost} != from-scratch {scratch.path_cost}")

    goal_id = goal[1] * w + goal[0]
    t_scipy = best_of(repeats, lambda: dijkstra(graph, directed=True, indices=goal_id))
    field = dijkstra(graph, directed=True, indices=goal_id)
    if abs(field[row.start[1] * w + row.start[0]] - base.path_cost) > 1e-6:
        raise SystemExit(f"row {row.index}: scipy and D* Lite disagree on the initial cost")
    return RowResult(
        base.path_cost, t_initial, t_replan, t_scratch, t_scipy,
        base.last_expansions, inc.last_expansions, scratch.last_expansions,
        scratch.path_cost > base.path_cost - MODEL.step_cost(first_dir) + 1e-9,
    )  # fmt: skip


def table_row(name: str, size: str, results: list[RowResult]) -> str:
    med = statistics.median

    def ms(values: list[float]) -> str:
        return f"{1000 * med(values):.2f}"

    detours = sum(r.detour for r in results)
    return (
        f"| {name} | {size} | {len(results)} | {med([r.length for r in results]):.1f} | {detours} "
        f"| {ms([r.t_initial for r in results])} | {ms([r.t_replan for r in results])} "
        f"| {ms([r.t_scratch for r in results])} "
        f"| {med([r.t_scratch / r.t_replan for r in results]):.1f} "
        f"| {ms([r.t_scipy for r in results])} | {med([r.t_initial / r.t_scipy for r in results]):.1f} "
        f"| {med([r.exp_initial for r in results]):.0f} / {med([r.exp_replan for r in results]):.0f} "
        f"/ {med([r.exp_scratch for r in results]):.0f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0] if __doc__ else None)
    parser.add_argument("--rows", type=int, default=15, help="scen rows per map (default 15)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per measurement, best kept (default 3)")
    args = parser.parse_args()
    if not (BENCH / "maps").is_dir():
        sys.exit(f"MovingAI benchmark files not found at {BENCH} (expected ../shared next to the repository)")

    lines = [
        "| map | size | rows | median length | longer after block | (a) initial ms | (b) replan ms "
        "| (c) scratch ms | (c)/(b) | (d) scipy ms | (a)/(d) | expansions a / b / c |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in MAPS:
        grid = read_map(BENCH / "maps" / f"{name}.map")
        rows = read_scen(BENCH / "scen" / f"{name}-random-1.scen")
        blocked = grid.obstacles()
        graph = build_csr(blocked)
        results = [
            r
            for r in (bench_row(blocked, graph, row, args.repeats) for row in pick_rows(rows, args.rows))
            if r
        ]
        lines.append(table_row(name, f"{grid.width}x{grid.height}", results))
    print("\n".join(lines))
    print(
        f"\nPython {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"{platform.machine()}; best of {args.repeats} per row, median over rows; robot moved 1 step, "
        f"then the path cell {AHEAD} ahead of it was blocked."
    )


if __name__ == "__main__":
    main()
