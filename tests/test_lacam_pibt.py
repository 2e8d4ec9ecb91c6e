"""PIBT inside LaCAM (mrd/lacam.py): the swap operation and the goal tie-break. Known answers from the exact
joint-state oracle (tests/joint_oracle.py); every plan is judged by the validator from positions alone.
Iteration counts, not time, bound the search: the base without these rules needed 130 and 2,244."""

from __future__ import annotations

import numpy as np

from mrd.grid import Cell
from mrd.lacam import JointGraph, JointPlanner
from mrd.moves import MoveModel
from mrd.validate import validate
from tests.joint_oracle import shortest_makespan


def _solve(rows: list[str], starts: list[Cell], goals: list[Cell]) -> tuple[int, int, int | None]:
    """(LaCAM's first plan's steps, its iterations, the optimal makespan); the plan is validated."""
    blocked = np.array([[c == "#" for c in r] for r in rows])
    w = blocked.shape[1]
    graph = JointGraph.build(blocked, np.zeros_like(blocked), MoveModel())
    planner = JointPlanner(graph, [y * w + x for x, y in starts], [y * w + x for x, y in goals])
    plan = planner.plan(100_000)
    paths = [[(q[i] % w, q[i] // w) for q in plan] for i in range(len(starts))]
    assert validate(paths, blocked, MoveModel()).ok
    assert [p[0] for p in paths] == starts and [p[-1] for p in paths] == goals
    return len(plan) - 1, planner.iterations, shortest_makespan(blocked, tuple(starts), tuple(goals))


def test_a_robot_pushed_off_its_goal_does_not_step_into_another_robots_dead_end_goal() -> None:
    # robot 1 stands on its goal (2,1) below the dead end (2,0), robot 0's goal. Pushed aside, its first
    # candidate in direction order would be N, the dead end: the two then block each other for good and
    # only LaCAM's constraints get them out. The goal key sends it east instead: the optimal 3 steps.
    steps, iterations, best = _solve(["##.##", ".....", "....."], [(0, 1), (2, 1)], [(2, 0), (2, 1)])
    assert best == 3
    assert steps == 3
    assert iterations <= 10


def test_swap_lets_three_robots_pass_each_other_through_a_corridor_with_one_bay() -> None:
    # a 1-high strip of 8 with one bay above x=4: robots 0 and 1 at the west end go east, robot 2 west
    steps, iterations, best = _solve(
        ["####.###", "........"], [(0, 1), (1, 1), (6, 1)], [(6, 1), (5, 1), (0, 1)]
    )
    assert best == 10
    assert steps <= 2 * best
    assert iterations <= 500
