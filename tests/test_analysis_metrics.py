"""Metrics and deadlock detectors on small hand-made runs whose expected values are worked out by hand.

Each scene is a steps table built directly (no planner, no recording). Expected numbers in the comments are
computed by hand from the trajectories; nothing here is copied from running the code.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mrd.analysis import deadlocks as dl
from mrd.analysis import metrics as m
from mrd.analysis import names as n
from mrd.analysis import per_run

from tests.oracle import dijkstra_cost

SQRT2 = math.sqrt(2.0)
Traj = list[tuple[int, int]]


def scene(run: str, trajs: list[Traj], goals: list[tuple[int, int]], shape: tuple[int, int] = (5, 7)):
    """steps, robots, runs, maps tables of one run on an obstacle-free map of ``shape`` = (h, w)."""
    rows = [(run, t, i, x, y) for i, traj in enumerate(trajs) for t, (x, y) in enumerate(traj)]
    steps = pd.DataFrame(rows, columns=[n.RUN, n.STEP, n.ROBOT, n.X, n.Y])
    robots = pd.DataFrame(
        {
            n.RUN: run,
            n.ROBOT: range(len(trajs)),
            n.ROBOT_ID: [f"R{i + 1}" for i in range(len(trajs))],
            n.GOAL_X: [g[0] for g in goals],
            n.GOAL_Y: [g[1] for g in goals],
        }
    )
    runs = pd.DataFrame(
        {
            n.RUN: [run],
            n.SCENARIO: [f"hand/{run}-1"],
            n.PLANNER: ["hand"],
            n.SEED: [0],
            n.COST: ["unit"],
            n.CORNER_CUTTING: [False],
            n.CONNECTIVITY: [8],
        }
    )
    maps = {run: np.zeros(shape, dtype=np.uint8)}
    return steps, robots, runs, maps


def analyse(steps, robots, runs, maps, **kw):
    rt = m.robot_metrics(steps, robots, runs=runs, maps=maps)
    viol = m.violations(steps, maps, runs)
    dead = dl.detect(steps, robots, maps=maps, runs=runs, **kw)
    run = per_run.run_metrics(rt, steps, runs=runs, deadlocks=dead, viol=viol)
    return rt, viol, dead, run


def collisions(viol: pd.DataFrame) -> list[tuple[str, int, tuple[int, ...]]]:
    return [(r[n.KIND], int(r[n.STEP]), tuple(r[n.ROBOTS_INVOLVED])) for r in viol.to_dict("records")]


def deadlocks_of(dead: pd.DataFrame, kind: str) -> list[tuple[int, tuple[int, ...]]]:
    d = dead[dead[n.KIND] == kind]
    return [(int(r[n.STEP]), tuple(r[n.ROBOTS_INVOLVED])) for r in d.to_dict("records")]


# ---- the six scenes ------------------------------------------------------------------------------------
def test_swap_is_found_once_at_the_step_the_moves_complete() -> None:
    # R1 (1,1)->(2,1)->(3,1); R2 (2,1)->(1,1)->(0,1): they swap during the move p_0 -> p_1
    s = scene("swap", [[(1, 1), (2, 1), (3, 1)], [(2, 1), (1, 1), (0, 1)]], [(3, 1), (0, 1)])
    _, viol, dead, run = analyse(*s)
    assert collisions(viol) == [("swap", 1, (0, 1))]
    r = run.iloc[0]
    assert r[n.collision_col("swap")] == 1 and r[n.collision_col("vertex")] == 0
    assert r[n.COLLISIONS] == 1
    # every robot arrived, but with a collision: not a success by the MAPF convention
    assert bool(r[n.REACHED_ALL]) and not bool(r[n.SUCCESS])
    assert r[n.MAKESPAN] == 2 and r[n.SUM_OF_COSTS] == 4
    assert dead.empty


def test_vertex_collision_is_found_once() -> None:
    # R1 (0,1)->(1,1)->(2,1); R2 (1,0)->(1,1)->(1,2): both on (1,1) at t = 1
    s = scene("vertex", [[(0, 1), (1, 1), (2, 1)], [(1, 0), (1, 1), (1, 2)]], [(2, 1), (1, 2)])
    _, viol, dead, run = analyse(*s)
    assert collisions(viol) == [("vertex", 1, (0, 1))]
    assert run.iloc[0][n.collision_col("vertex")] == 1
    assert run.iloc[0][n.COLLISIONS] == 1
    assert dead.empty


def test_diagonal_crossing_is_found_once() -> None:
    # R1 (0,0)->(1,1) and R2 (1,0)->(0,1) cross inside the same 2x2 square
    s = scene("diag", [[(0, 0), (1, 1)], [(1, 0), (0, 1)]], [(1, 1), (0, 1)])
    rt, viol, dead, run = analyse(*s)
    assert collisions(viol) == [("diagonal_crossing", 1, (0, 1))]
    assert run.iloc[0][n.collision_col("diagonal_crossing")] == 1
    # one diagonal move each: length sqrt(2) = straight line, deviation 0
    assert rt[n.LENGTH].tolist() == pytest.approx([SQRT2, SQRT2])
    assert rt[n.DEVIATION].tolist() == pytest.approx([0.0, 0.0])
    assert dead.empty


def test_a_run_cut_short_leaves_its_unarrived_robots_in_unresolved_stalls() -> None:
    # the planner gave up after 2 steps: R1 waited twice off its goal, R2 moved towards its goal at every
    # step (cut off while progressing: not stuck), R3 was home; K = 10 would never see R1's short stall
    s = scene("cut", [[(1, 1), (1, 1), (1, 1)], [(0, 3), (1, 3), (2, 3)], [(4, 4)] * 3],
              [(5, 1), (6, 3), (4, 4)])  # fmt: skip
    _, _, dead, run = analyse(*s)
    assert deadlocks_of(dead, n.STALL) == [(0, (0,))]
    row = dead.iloc[0]
    assert int(row[n.DURATION]) == 2 and not bool(row[n.RESOLVED])
    assert (int(row[n.CELL_X]), int(row[n.CELL_Y])) == (1, 1)
    assert run.iloc[0][n.UNRESOLVED] == 1 and run.iloc[0][n.STALLS] == 1
    # the detector alone (no run-level context) keeps its k rule
    assert dl.stalls(s[0], s[1]).empty


def livelock_scene():
    # R1 shuffles (2,1) <-> (3,1) and R2 (5,1) <-> (4,1), in step, for steps 0..6; goals out of reach
    r1 = [(2, 1), (3, 1)] * 3 + [(2, 1)]
    r2 = [(5, 1), (4, 1)] * 3 + [(5, 1)]
    return scene("live", [r1, r2], [(6, 1), (0, 1)])


def test_two_robot_livelock_is_one_episode_with_both_robots() -> None:
    rt, viol, dead, run = analyse(*livelock_scene())
    live = dead[dead[n.KIND] == n.LIVELOCK]
    assert len(live) == 1
    row = live.iloc[0]
    # p_{s+2} = p_s for s = 0..4 for both robots: the window starts at step 0, period 2, ends at step 6
    assert (int(row[n.STEP]), tuple(row[n.ROBOTS_INVOLVED]), int(row[n.PERIOD])) == (0, (0, 1), 2)
    assert int(row[n.DURATION]) == 6
    assert collisions(viol) == []
    # only 5 non-progressing moves each (after the first, improving one): below K = 10, no stall
    assert deadlocks_of(dead, n.STALL) == []
    # R1 is on (2,1) at 0, 2, 4, 6 and on (3,1) at 1, 3, 5: third visits start at steps 4 and 5
    assert sorted(deadlocks_of(dead, n.REVISIT)) == [(4, (0,)), (4, (1,)), (5, (0,)), (5, (1,))]
    assert run.iloc[0][n.LIVELOCKS] == 1
    assert not bool(run.iloc[0][n.SUCCESS])
    assert pd.isna(run.iloc[0][n.MAKESPAN]) and pd.isna(run.iloc[0][n.SUM_OF_COSTS])
    assert rt[n.REACHED].tolist() == [False, False]
    assert rt[n.DEVIATION].isna().all()


def test_a_cycle_of_period_12_is_a_livelock_not_a_stall() -> None:
    # R1 circles the 12-cell ring round a 2x2 block, 3 times; its goal (6, 4) is never reached
    ring = [(1, 1), (2, 1), (3, 1), (4, 1), (4, 2), (4, 3), (4, 4), (3, 4), (2, 4), (1, 4), (1, 3), (1, 2)]
    r1 = ring * 3 + [ring[0]]
    r2 = [(6, 0)] * len(r1)
    _, _, dead, _ = analyse(*scene("ring", [r1, r2], [(6, 4), (6, 0)], shape=(6, 7)))
    live = dead[dead[n.KIND] == n.LIVELOCK]
    assert [(tuple(r[n.ROBOTS_INVOLVED]), int(r[n.PERIOD])) for r in live.to_dict("records")] == [((0,), 12)]


def test_livelock_needs_two_recurrences() -> None:
    # (2,1),(3,1),(2,1),(3,1): the first configuration recurs once only -> not (yet) a livelock
    s = scene("short", [[(2, 1), (3, 1), (2, 1), (3, 1)], [(0, 4)] * 4], [(6, 1), (0, 4)])
    assert dl.livelocks(s[0]).empty
    assert len(dl.livelocks(s[0], min_repeats=1)) == 1


def test_a_long_cycle_starting_where_a_short_one_ends_is_its_own_episode() -> None:
    # A B A B A C D A C D A C D A  (A=(1,1), B=(2,1), C=(1,2), D=(2,2)), steps 0..13, goal out of reach.
    # period 2: p_{s+2} = p_s for s = 0, 1, 2 only (p_5 = C != p_3 = B): window steps 0..4.
    # period 3: p_{s+3} = p_s for s = 4..10, but step 4 lies in the period-2 window, so only s = 5..10
    #   count (s .. s+3 outside it): 6 >= (2 - 1) * 3 + 1, window steps 5..13.
    # periods 4..8 hold for single steps at most (p_4 = p_0, p_7 = p_2 ...), never 5 in a row;
    # period 6 (twice 3) holds for s = 4..7, all inside the period-3 window: not reported again.
    # The windows touch but do not overlap (5 > 4): two episodes.
    a, b, c, d = (1, 1), (2, 1), (1, 2), (2, 2)
    traj = [a, b, a, b, a, c, d, a, c, d, a, c, d, a]
    steps = scene("long-after-short", [traj], [(6, 4)])[0]
    live = dl.livelocks(steps)
    got = [
        (int(r[n.STEP]), tuple(r[n.ROBOTS_INVOLVED]), int(r[n.PERIOD]), int(r[n.DURATION]))
        for r in live.to_dict("records")
    ]
    assert got == [(0, (0,), 2, 4), (5, (0,), 3, 8)]


def stall_scene():
    # R1: (0,1) -> (1,1), waits there for 11 steps (p_1..p_12), then (2,1), (3,1), (4,1) = goal at step 15
    r1 = [(0, 1)] + [(1, 1)] * 12 + [(2, 1), (3, 1), (4, 1)]
    r2 = [(0, 4), (1, 4)] + [(1, 4)] * 14  # arrives at its goal (1,4) at step 1 and stays
    return scene("stall", [r1, r2], [(4, 1), (1, 4)])


def test_stall_is_one_episode_starting_at_the_first_non_progressing_move() -> None:
    steps, robots, runs, maps = stall_scene()
    rt, _, dead, run = analyse(steps, robots, runs, maps)
    # moves t = 1..11 (p_t -> p_{t+1} inside (1,1)) improve nothing: 11 >= K = 10
    st = dead[dead[n.KIND] == n.STALL]
    assert [
        (int(r[n.STEP]), tuple(r[n.ROBOTS_INVOLVED]), int(r[n.DURATION])) for r in st.to_dict("records")
    ] == [(1, (0,), 11)]
    assert (int(st.iloc[0][n.CELL_X]), int(st.iloc[0][n.CELL_Y])) == (1, 1)
    # waiting is one visit: the paper's definition read as ">= 3 separate visits" does not fire
    assert deadlocks_of(dead, n.REVISIT) == []
    assert deadlocks_of(dead, n.LIVELOCK) == []
    r1 = rt.iloc[0]
    assert (bool(r1[n.REACHED]), r1[n.ARRIVAL_STEP], r1[n.MOVES], r1[n.WAITS]) == (True, 15, 4, 11)
    assert r1[n.LENGTH] == pytest.approx(4.0) and r1[n.DEVIATION] == pytest.approx(0.0)
    r2 = rt.iloc[1]  # staying on the goal after arriving is not waiting
    assert (r2[n.ARRIVAL_STEP], r2[n.MOVES], r2[n.WAITS]) == (1, 1, 0)
    assert run.iloc[0][n.SUM_OF_COSTS] == 16 and run.iloc[0][n.MAKESPAN] == 15


def test_a_stall_that_ends_in_arrival_is_resolved_one_that_lasts_is_not() -> None:
    # resolved: stall_scene's R1 waits 11 steps, then arrives
    steps, robots, runs, maps = stall_scene()
    _, _, dead, run = analyse(steps, robots, runs, maps)
    assert list(dead[n.RESOLVED]) == [True] and int(run.iloc[0][n.UNRESOLVED]) == 0
    # unresolved: the same wait, but R1 never leaves (1,1) (its goal stays (4,1))
    r1 = [(0, 1)] + [(1, 1)] * 15
    r2 = [(0, 4), (1, 4)] + [(1, 4)] * 14
    _, _, dead, run = analyse(*scene("stuck", [r1, r2], [(4, 1), (1, 4)]))
    st = dead[dead[n.KIND] == n.STALL]
    assert list(st[n.RESOLVED]) == [False] and int(run.iloc[0][n.UNRESOLVED]) == len(dead) >= 1


def test_stall_threshold_is_configurable() -> None:
    steps, robots, *_ = stall_scene()
    assert len(dl.stalls(steps, robots, k=11)) == 1
    assert dl.stalls(steps, robots, k=12).empty
    assert len(dl.stalls(steps, robots, k=3)) == 1  # still one episode, not one per window


def test_clean_run_has_no_collisions_and_no_deadlocks() -> None:
    # R1 (0,0) -> (3,0) straight, then stays; R2 waits once at (0,2), then (1,3), (2,3), (3,3)
    r1 = [(0, 0), (1, 0), (2, 0), (3, 0), (3, 0)]
    r2 = [(0, 2), (0, 2), (1, 3), (2, 3), (3, 3)]
    s = scene("clean", [r1, r2], [(3, 0), (3, 3)])
    rt, viol, dead, run = analyse(*s)
    assert viol.empty and dead.empty
    a, b = rt.iloc[0], rt.iloc[1]
    assert (a[n.ARRIVAL_STEP], a[n.MOVES], a[n.WAITS]) == (3, 3, 0)
    assert (b[n.ARRIVAL_STEP], b[n.MOVES], b[n.WAITS]) == (4, 3, 1)
    assert a[n.LENGTH] == pytest.approx(3.0) and a[n.DEVIATION] == pytest.approx(0.0)
    assert b[n.LENGTH] == pytest.approx(2 + SQRT2)
    assert b[n.STRAIGHT_LINE] == pytest.approx(math.sqrt(10))
    assert b[n.DEVIATION] == pytest.approx(2 + SQRT2 - math.sqrt(10))
    # solo optimum (0,2) -> (3,3) on a free map: 2 straight + 1 diagonal
    assert b[n.SOLO_LENGTH] == pytest.approx(2 + SQRT2) and b[n.DEVIATION_VS_SOLO] == pytest.approx(0.0)
    r = run.iloc[0]
    assert bool(r[n.SUCCESS]) and r[n.MAKESPAN] == 4 and r[n.SUM_OF_COSTS] == 7 and r[n.STEPS_TAKEN] == 4
    assert r[n.SUM_OF_LENGTHS] == pytest.approx(5 + SQRT2)
    assert all(r[c] == 0 for c in n.COLLISION_COLS) and r[n.COLLISIONS] == 0
    assert (r[n.STALLS], r[n.LIVELOCKS], r[n.REVISITS]) == (0, 0, 0)
    assert r[n.FAMILY] == "hand/clean"


# ---- other definitions ---------------------------------------------------------------------------------
def test_solo_length_follows_the_corner_cutting_setting() -> None:
    # 3x3 with the centre blocked, (0,0) -> (2,2): without corner cutting 4 straight moves, with it
    # 1 + sqrt(2) + 1 (e.g. (0,0) (1,0) (2,1) (2,2)); the robot takes the long way round in 4 moves
    steps, robots, runs, _ = scene("cc", [[(0, 0), (1, 0), (2, 0), (2, 1), (2, 2)]], [(2, 2)])
    maps = {"cc": np.array([[0, 0, 0], [0, 2, 0], [0, 0, 0]], dtype=np.uint8)}  # a hidden obstacle counts
    strict = m.robot_metrics(steps, robots, runs=runs, maps=maps).iloc[0]
    assert strict[n.SOLO_LENGTH] == pytest.approx(4.0) and strict[n.DEVIATION_VS_SOLO] == pytest.approx(0.0)
    assert strict[n.DEVIATION] == pytest.approx(4.0 - 2 * SQRT2)
    cutting = m.robot_metrics(steps, robots, runs=runs.assign(corner_cutting=True), maps=maps).iloc[0]
    assert cutting[n.SOLO_LENGTH] == pytest.approx(2 + SQRT2)
    assert cutting[n.DEVIATION_VS_SOLO] == pytest.approx(2 - SQRT2)


def test_solo_length_agrees_with_the_independent_dijkstra() -> None:
    rng = np.random.default_rng(3)
    for trial in range(20):
        truth = (rng.random((9, 11)) < 0.3).astype(np.uint8)
        free = np.argwhere(truth == 0)
        (sy, sx), (gy, gx) = free[rng.choice(len(free), 2, replace=False)]
        cc = bool(trial % 2)
        field = m.distance_field(truth, (int(gx), int(gy)), corner_cutting=cc)
        want = dijkstra_cost(truth.astype(bool), (int(sx), int(sy)), (int(gx), int(gy)), "octile", cc)
        assert field[sy, sx] == pytest.approx(want)


def test_conflicts_are_counted_per_robot_and_per_run() -> None:
    steps, robots, runs, _ = scene(
        "c", [[(0, 0), (1, 0)], [(0, 2), (1, 2)], [(0, 4), (1, 4)]], [(1, 0), (1, 2), (1, 4)]
    )
    conflicts = pd.DataFrame(
        {
            n.RUN: "c",
            n.STEP: [0, 0, 1],
            n.HIGHER: [0, 0, 1],
            n.LOWER: [1, 2, 2],
            n.TYPE: ["CST1", "adjacent", "CST1"],
        }
    )
    rt = m.robot_metrics(steps, robots, conflicts=conflicts)
    # R1 in events 0 and 1; R2 in 0 and 2; R3 in 1 and 2
    assert rt[n.CONFLICTS].tolist() == [2, 2, 2]
    assert rt[n.conflict_col("CST1")].tolist() == [1, 2, 1]
    assert rt[n.conflict_col("adjacent")].tolist() == [1, 0, 1]
    run = per_run.run_metrics(rt, steps, conflicts=conflicts).iloc[0]
    assert (run[n.CONFLICTS], run[n.conflict_col("CST1")], run[n.conflict_col("adjacent")]) == (3, 2, 1)
    by_family = per_run.conflict_counts(conflicts, runs)
    assert by_family[[n.PLANNER, n.FAMILY, n.RUNS, n.conflict_col("CST1")]].values.tolist() == [
        ["hand", "hand/c", 1, 2]
    ]


def test_replans_count_steps_with_expansions() -> None:
    steps, robots, *_ = scene("p", [[(0, 0), (1, 0), (2, 0), (3, 0)]], [(3, 0)])
    planner = pd.DataFrame(
        {n.RUN: "p", n.ROBOT: 0, n.STEP: [0, 1, 2], n.EXPANSIONS: [12, 0, 3], n.REPLAN_US: [5.0, 1.0, 2.0]}
    )
    r = m.robot_metrics(steps, robots, planner=planner).iloc[0]
    assert (r[n.REPLANS], r[n.EXPANSIONS], r[n.REPLAN_US]) == (2, 15, pytest.approx(8.0))


@pytest.mark.parametrize(
    ("name", "fam"),
    [
        ("paper/cst2-ne", "paper/cst2"),
        ("paper/cst5-w", "paper/cst5"),
        ("paper/worked-example", "paper/worked-example"),
        ("paper/five-robots-one-cell", "paper/five-robots-one-cell"),
        ("maze-32-32-2-random-1-40", "maze-32-32-2-random-1"),
        ("deadlock/strip-3-head-on", "deadlock/strip-3-head-on"),
        ("solo", "solo"),
    ],
)
def test_family_drops_only_a_heading_or_number_variant(name: str, fam: str) -> None:
    assert m.family(name) == fam


def test_success_rate_vs_robots() -> None:
    t = pd.DataFrame(
        {
            n.RUN: list("abcde"),
            n.PLANNER: ["p", "p", "p", "q", "q"],
            n.ROBOTS: [2, 2, 4, 2, 2],
            n.SUCCESS: [True, False, True, True, True],
        }
    )
    out = per_run.success_vs_robots(t)
    assert out[[n.PLANNER, n.ROBOTS, n.RUNS, n.SUCCESSES]].values.tolist() == [
        ["p", 2, 2, 1],
        ["p", 4, 1, 1],
        ["q", 2, 2, 2],
    ]
    assert out[n.SUCCESS_RATE].tolist() == pytest.approx([0.5, 1.0, 1.0])


def test_steps_with_gaps_are_refused() -> None:
    steps, robots, *_ = scene("g", [[(0, 0), (1, 0), (2, 0)]], [(2, 0)])
    with pytest.raises(ValueError, match="without gaps"):
        m.robot_metrics(steps[steps[n.STEP] != 1], robots)


def test_docs_embed_the_metric_table_from_names() -> None:
    text = (Path(__file__).resolve().parents[1] / "docs" / "analysis.md").read_text()
    block = text.split("<!-- metrics-table:begin -->")[1].split("<!-- metrics-table:end -->")[0]
    assert block.strip() == n.metrics_markdown().strip()


def test_wilson_interval_known_answers() -> None:
    # 8 of 10: centre (0.8 + 1.96^2/20) / (1 + 1.96^2/10), the textbook 95% interval (0.490, 0.943)
    lo, hi = m.wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    lo, hi = m.wilson(0, 5)  # no success: the interval still has width, from 0
    assert lo == 0.0 and hi == pytest.approx(0.4345, abs=1e-4)
    assert m.wilson(5, 5)[1] == 1.0
