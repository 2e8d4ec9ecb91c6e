"""ISR, CSR and the lower bounds soc_lb / makespan_lb and their ratios (issue 23, item 5).

Known answers: a hand-computed scene recorded and analysed end to end (every count below is worked out in
the comments), and MovingAI's published optimal lengths: they are octile lengths, which equal the fewest
4-connected steps exactly when the length is a whole number (the optimal path then has no diagonal, so it
is a 4-connected path, and no 4-connected path is shorter than the octile optimum).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mrd.analysis import names as n
from mrd.analysis import per_run
from mrd.analysis.community import step_field
from mrd.analysis.report import analyze_files
from mrd.recorders import RerunRecorder, record_run

from mrd.grid import Cell
from mrd.movingai import read_map, read_scen
from mrd.replay import PathReplayer
from mrd.scenario import RobotSpec, Scenario
from mrd.simulate import iter_planner

BENCH = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
CLI = [sys.executable, "-c", "from mrd.cli import main; main()"]

# 5 x 3, a wall in the middle row:  .....
#                                   .@@@.
#                                   .....
WALL = np.zeros((3, 5), dtype=np.uint8)
WALL[1, 1:4] = 1
# A (0,1) -> (4,1): around the wall, 6 moves at 4-connectivity and at 8 without corner cutting (both
# diagonals next to the wall cut a corner), 4 with corner cutting ((0,1) (1,0) (2,0) (3,0) (4,1)).
# B (0,2) -> (4,2): 4 straight moves in every model.
A_PATH: list[Cell] = [(0, 1), (0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (4, 1)]
B_LATE: list[Cell] = [(0, 2), (0, 2), (1, 2), (2, 2), (3, 2), (4, 2)]  # waits once: arrives at 5
B_SHORT: list[Cell] = [(0, 2), (1, 2), (2, 2), (3, 2)]  # stops one cell short


def record(folder: Path, name: str, paths: list[list[Cell]], conn: int, cc: bool = False) -> None:
    robots = (RobotSpec("A", (0, 1), (4, 1)), RobotSpec("B", (0, 2), (4, 2)))
    sc = Scenario(name, WALL, robots, connectivity=conn, corner_cutting=cc, max_steps=20)
    replayer = PathReplayer(sc, [tuple(p) for p in paths])
    record_run(iter_planner(sc, replayer, "hand"), RerunRecorder(folder / f"{name}.rrd", detail="summary"))


def test_hand_scene_known_answers(tmp_path: Path) -> None:
    record(tmp_path, "four", [A_PATH, B_LATE], 4)
    record(tmp_path, "eight", [A_PATH, B_LATE], 8)
    record(tmp_path, "cutting", [A_PATH, B_LATE], 8, cc=True)
    record(tmp_path, "short", [A_PATH, B_SHORT], 4)
    rt = analyze_files([tmp_path]).run_table.set_index(n.RUN)
    # SoC = 6 (A) + 5 (B) = 11, makespan 6
    for run, soc_lb, mk_lb in (("four", 10, 6), ("eight", 10, 6), ("cutting", 8, 4)):
        r = rt.loc[run]
        assert (r[n.SUM_OF_COSTS], r[n.MAKESPAN]) == (11, 6)
        assert (r[n.SOC_LB], r[n.MAKESPAN_LB]) == (soc_lb, mk_lb), run
        assert r[n.SOC_RATIO] == pytest.approx(11 / soc_lb)
        assert r[n.MAKESPAN_RATIO] == pytest.approx(6 / mk_lb)
        assert (r[n.ISR], r[n.CSR], bool(r[n.SUCCESS])) == (1.0, 1.0, True)
    short = rt.loc["short"]
    assert (short[n.ISR], short[n.CSR]) == (0.5, 0.0)
    assert (short[n.SOC_LB], short[n.MAKESPAN_LB]) == (10, 6)  # the bound does not need the arrival
    assert pd.isna(short[n.SOC_RATIO]) and pd.isna(short[n.MAKESPAN_RATIO])  # no SoC without reached_all
    # the group table (one planner, two robots: the four runs) averages them over its runs
    svr = per_run.success_vs_robots(analyze_files([tmp_path]).run_table)
    row = svr.iloc[0]
    assert (row[n.RUNS], row[n.ISR], row[n.CSR]) == (4, pytest.approx(3.5 / 4), pytest.approx(3 / 4))


def test_an_unreachable_goal_leaves_the_bounds_empty() -> None:
    walled = np.zeros((3, 3), dtype=bool)
    walled[:, 1] = True  # column 1 walls the left column off from the right
    field = step_field(walled, (2, 0), False, 8)
    assert field[0, 0] == -1 and field[2, 2] == 2 and field[0, 2] == 0
    steps = pd.DataFrame(
        [("r", t, 0, 0, 0) for t in range(2)] + [("r", t, 1, 2, 2 - t) for t in range(2)],
        columns=[n.RUN, n.STEP, n.ROBOT, n.X, n.Y],
    )
    robots = pd.DataFrame({n.RUN: "r", n.ROBOT: [0, 1], n.START_X: [0, 2], n.START_Y: [0, 2],
                           n.GOAL_X: [2, 2], n.GOAL_Y: [0, 1]})  # fmt: skip
    arrival = pd.array([pd.NA, 1], dtype="Int64")
    robot_table = pd.DataFrame({n.RUN: "r", n.ROBOT: [0, 1], n.REACHED: [False, True],
                                n.ARRIVAL_STEP: arrival, n.LENGTH: [0.0, 1.0]})  # fmt: skip
    out = per_run.run_metrics(robot_table, steps, maps={"r": walled.astype(np.uint8)}, robots=robots)
    assert pd.isna(out[n.SOC_LB].iloc[0]) and pd.isna(out[n.MAKESPAN_LB].iloc[0])
    assert out[n.ISR].iloc[0] == 0.5
    # without the map (or the robots table) the bounds are left out, not guessed
    assert n.SOC_LB not in per_run.run_metrics(robot_table, steps, robots=robots).columns


SCENS = sorted((BENCH / "scen").glob("*-random-1.scen")) if (BENCH / "scen").is_dir() else []


@pytest.mark.skipif(not SCENS, reason=f"MovingAI benchmarks not at {BENCH}")
@pytest.mark.parametrize("scen", SCENS, ids=lambda p: p.stem)
def test_soc_lb_equals_movingai_optimal_lengths_where_they_are_step_counts(scen: Path) -> None:
    rows = read_scen(scen)
    grid = read_map(BENCH / "maps" / rows[0].map_name)
    blocked = grid.obstacles()
    whole = [r for r in rows if abs(r.optimal_length - round(r.optimal_length)) < 1e-6][:40]
    assert whole, f"{scen.name}: no row with a whole optimal length"
    for r in whole:  # 4-connected: exactly the published length
        assert step_field(blocked, r.goal, False, 4)[r.start[1], r.start[0]] == round(r.optimal_length), r
    # ... and so soc_lb of a run of those robots is their sum, makespan_lb their max (through run_metrics)
    robots = pd.DataFrame({n.RUN: "m", n.ROBOT: range(len(whole)), n.START_X: [r.start[0] for r in whole],
                           n.START_Y: [r.start[1] for r in whole], n.GOAL_X: [r.goal[0] for r in whole],
                           n.GOAL_Y: [r.goal[1] for r in whole]})  # fmt: skip
    arrival = pd.array([pd.NA] * len(whole), dtype="Int64")
    robot_table = pd.DataFrame({n.RUN: "m", n.ROBOT: range(len(whole)), n.REACHED: False,
                                n.ARRIVAL_STEP: arrival, n.LENGTH: 0.0})  # fmt: skip
    steps = pd.DataFrame({n.RUN: "m", n.STEP: 0, n.ROBOT: range(len(whole)), n.X: robots[n.START_X],
                          n.Y: robots[n.START_Y]})  # fmt: skip
    runs = pd.DataFrame({n.RUN: ["m"], n.CORNER_CUTTING: [False], n.CONNECTIVITY: [4], n.COST: ["unit"]})
    truth = np.where(blocked, 1, 0).astype(np.uint8)
    out = per_run.run_metrics(robot_table, steps, runs=runs, maps={"m": truth}, robots=robots)
    lengths = [round(r.optimal_length) for r in whole]
    assert (out[n.SOC_LB].iloc[0], out[n.MAKESPAN_LB].iloc[0]) == (sum(lengths), max(lengths))
    # 8-connected (no corner cutting), every row: between the Chebyshev distance and the moves of the
    # octile-optimal path (s straight + k diagonal, decoded from L = s + k sqrt(2))
    for r in rows[:: max(1, len(rows) // 100)]:
        m = int(step_field(blocked, r.goal, False, 8)[r.start[1], r.start[0]])
        rest = [r.optimal_length - k * math.sqrt(2) for k in range(int(r.optimal_length) + 1)]
        k = next(k for k, v in enumerate(rest) if abs(v - round(v)) < 1e-5)
        s = round(rest[k])
        chebyshev = max(abs(r.goal[0] - r.start[0]), abs(r.goal[1] - r.start[1]))
        assert chebyshev <= m <= s + k, (r, m, s, k)
        # 4-connected: at least the octile optimum (a 4-connected path is an octile one), at most its moves
        four = int(step_field(blocked, r.goal, False, 4)[r.start[1], r.start[0]])
        assert r.optimal_length - 1e-6 <= four <= s + 2 * k, (r, four)  # replace each diagonal by two


def test_wide_analyze_shows_them_and_the_default_table_does_not(tmp_path: Path) -> None:
    record(tmp_path, "four", [A_PATH, B_LATE], 4)
    wide = subprocess.run([*CLI, "analyze", str(tmp_path / "four.rrd"), "--wide"], capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert wide.returncode == 0, wide.stderr
    header = next(line for line in wide.stdout.splitlines() if "makespan" in line)
    assert all(c in header.split() for c in n.COMMUNITY_COLS), header
    plain = subprocess.run([*CLI, "analyze", str(tmp_path / "four.rrd")], capture_output=True, text=True,
                           timeout=600)  # fmt: skip
    assert plain.returncode == 0 and "soc_lb" not in plain.stdout  # the 100-column table stays as it was
