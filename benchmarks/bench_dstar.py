"""D* Lite timings on MovingAI maps: initial plan, incremental replans, from-scratch replan, C reference.

Run: ``python benchmarks/bench_dstar.py [--rows 15] [--repeats 5]``. Needs the MovingAI files in
../shared/benchmarks/movingai next to the repository. Prints a markdown table.

For each map, ``--rows`` long scen rows are used (rows whose optimal length is in the file's top
quarter, taken evenly spread in file order). Timing is ``time.process_time`` (CPU time); in each of
``--repeats`` rounds every variant runs once, in turn (interleaved), each on a fresh state made outside
the timing. Per row the median over rounds is kept; the table shows the median over rows and, in
brackets, the spread (min-max over rows) of that per-row median.

(a) initial plan: construct DStarLite + compute_shortest_path (construction allocates the flat arrays,
    which is part of what a first plan costs).
(b) replan, one cell: after an (untimed) initial plan the robot moves one step along its path, then the
    path cell 3 cells ahead of its new position is blocked; timed is set_blocked + update(). On open maps
    an equally short way round usually exists ("longer" counts the rows where it did not), so this is
    the cheap case a robot meets most often.
(e) replan, forced detour: the same, but a wall of 7 cells across the path (the path cell 3 ahead and 3
    cells to each side, perpendicular to the path there) is blocked, so the robot must go round.
(c) from scratch: a new DStarLite on the map with the wall of (e), from the robot's new cell.
(d) scipy.sparse.csgraph.dijkstra from the goal over the whole map (no early exit), on the same
    8-connected octile graph without corner cutting; the CSR matrix is built once outside the timing.
Path costs of (e) and (c) are checked to agree, and (a) against (d). Also printed: expansions of (a),
(e), (c) and microseconds per expansion of (a).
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

import numpy as np
import numpy.typing as npt
import scipy
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mrd.dstar_fast import FastDStarLite
from mrd.dstar_lite import DStarLite
from mrd.grid import Cell
from mrd.moves import DIRECTIONS, MoveModel
from mrd.movingai import ScenRow, read_map, read_scen

BENCH = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
MAPS = ("Berlin_1_256", "den312d")
MODEL = MoveModel("octile", corner_cutting=False)
AHEAD = 3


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


def cpu(fn: Callable[[], object]) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


IMPL: type[DStarLite] = FastDStarLite
"""What is timed: the compiled kernel robots use (default) or, with ``--impl python``, the reference."""


def initial(blocked: npt.NDArray[np.bool_], start: Cell, goal: Cell) -> DStarLite:
    d = IMPL(blocked, start, goal, MODEL)
    d.compute_shortest_path()
    return d


@dataclass
class RowResult:
    length: float
    t_initial: float
    t_replan: float
    t_detour: float
    t_scratch: float
    t_scipy: float
    exp_initial: int
    exp_detour: int
    exp_scratch: int
    longer: bool
    """Whether blocking the one cell of (b) made the remaining path longer."""


def pick_rows(rows: list[ScenRow], k: int) -> list[ScenRow]:
    cut = float(np.quantile([r.optimal_length for r in rows], 0.75))
    long_rows = [r for r in rows if r.optimal_length >= cut]
    return [long_rows[i * len(long_rows) // k] for i in range(min(k, len(long_rows)))]


def wall_across(path: list[Cell], k: int, blocked: npt.NDArray[np.bool_], half: int = 3) -> list[Cell]:
    """The cell ``path[k]`` and ``half`` cells to each side of it, perpendicular to the path there."""
    (x0, y0), (x1, y1) = path[k - 1], path[k]
    dx, dy = x1 - x0, y1 - y0
    px, py = -dy, dx  # perpendicular
    h, w = blocked.shape
    cells = [(x1 + j * px, y1 + j * py) for j in range(-half, half + 1)]
    return [c for c in cells if 0 <= c[0] < w and 0 <= c[1] < h and c != path[-1]]


def bench_row(
    blocked: npt.NDArray[np.bool_], graph: csr_matrix, row: ScenRow, repeats: int
) -> RowResult | None:
    w = blocked.shape[1]
    goal = row.goal
    base = initial(blocked, row.start, goal)
    path = base.path()
    if len(path) < AHEAD + 4:  # the blocked cells must not reach the goal
        return None
    robot, cell = path[1], path[1 + AHEAD]
    wall = wall_across(path, 1 + AHEAD, blocked)
    if goal in wall or robot in wall:
        return None
    first_dir = DIRECTIONS.index((robot[0] - path[0][0], robot[1] - path[0][1]))
    walled = blocked.copy()
    for c in wall:
        walled[c[1], c[0]] = True
    goal_id = goal[1] * w + goal[0]

    def moved() -> DStarLite:
        d = initial(blocked, row.start, goal)
        d.move_start(robot)
        return d

    samples: dict[str, list[float]] = {k: [] for k in ("a", "b", "e", "c", "d")}
    last: dict[str, DStarLite] = {}
    for _ in range(repeats):  # one round: every variant once, in turn
        samples["a"].append(cpu(lambda: last.__setitem__("a", initial(blocked, row.start, goal))))
        d_b = moved()
        samples["b"].append(cpu(lambda d=d_b: (d.set_blocked(cell, True), d.update())))
        last["b"] = d_b
        d_e = moved()
        samples["e"].append(cpu(lambda d=d_e: (d.set_many(wall, True), d.update())))
        last["e"] = d_e
        samples["c"].append(cpu(lambda: last.__setitem__("c", initial(walled, robot, goal))))
        samples["d"].append(cpu(lambda: dijkstra(graph, directed=True, indices=goal_id)))
    inc, scratch = last["e"], last["c"]
    if abs(inc.path_cost - scratch.path_cost) > 1e-9:
        raise SystemExit(f"row {row.index}: replan cost {inc.path_cost} != from-scratch {scratch.path_cost}")
    field = dijkstra(graph, directed=True, indices=goal_id)
    if abs(field[row.start[1] * w + row.start[0]] - base.path_cost) > 1e-6:
        raise SystemExit(f"row {row.index}: scipy and D* Lite disagree on the initial cost")
    med = statistics.median
    remaining = base.path_cost - MODEL.step_cost(first_dir)
    return RowResult(
        base.path_cost, med(samples["a"]), med(samples["b"]), med(samples["e"]), med(samples["c"]),
        med(samples["d"]), base.last_expansions, inc.last_expansions, scratch.last_expansions,
        last["b"].path_cost > remaining + 1e-9,
    )  # fmt: skip


def table_row(name: str, size: str, results: list[RowResult]) -> str:
    med = statistics.median

    def ms(values: list[float]) -> str:
        return f"{1000 * med(values):.2f} [{1000 * min(values):.2f}-{1000 * max(values):.2f}]"

    def ratio(values: list[float]) -> str:
        return f"{med(values):.1f} [{min(values):.1f}-{max(values):.1f}]"

    rs = results
    us_per_exp = [1e6 * r.t_initial / max(r.exp_initial, 1) for r in rs]
    return (
        f"| {name} | {size} | {len(rs)} | {med([r.length for r in rs]):.1f} | {sum(r.longer for r in rs)} "
        f"| {ms([r.t_initial for r in rs])} | {ms([r.t_replan for r in rs])} "
        f"| {ms([r.t_detour for r in rs])} "
        f"| {ms([r.t_scratch for r in rs])} | {ratio([r.t_scratch / r.t_detour for r in rs])} "
        f"| {ms([r.t_scipy for r in rs])} | {ratio([r.t_initial / r.t_scipy for r in rs])} "
        f"| {med([r.exp_initial for r in rs]):.0f} / {med([r.exp_detour for r in rs]):.0f} "
        f"/ {med([r.exp_scratch for r in rs]):.0f} | {med(us_per_exp):.1f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0] if __doc__ else None)
    parser.add_argument("--rows", type=int, default=15, help="scen rows per map (default 15)")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved rounds, median kept (default 5)")
    parser.add_argument("--impl", choices=["fast", "python"], default="fast", help="kernel or reference")
    args = parser.parse_args()
    global IMPL
    IMPL = FastDStarLite if args.impl == "fast" else DStarLite
    initial(np.zeros((2, 2), dtype=bool), (0, 0), (1, 1))  # load the compiled kernel before timing
    if not (BENCH / "maps").is_dir():
        sys.exit(f"MovingAI benchmark files not found at {BENCH} (expected ../shared next to the repository)")

    lines = [
        "| map | size | rows | median length | (b) longer | (a) initial ms | (b) replan 1 cell ms "
        "| (e) replan detour ms | (c) scratch ms | (c)/(e) | (d) scipy ms | (a)/(d) "
        "| expansions a / e / c | (a) us/expansion |",
        "|" + " --- |" * 14,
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
        f"\n{IMPL.__name__}; Python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}, "
        f"{platform.machine()}; CPU time, {args.repeats} interleaved rounds, median per row, median "
        f"[min-max] over rows; robot moved 1 step, then (b) the path cell {AHEAD} ahead of it, (e) a "
        "7-cell wall across the path there was blocked."
    )


if __name__ == "__main__":
    main()
