"""Escape-plan refinement and the sequential planner (mrd/escape_plans.py), LaCAM*'s continued search
(mrd/lacam.py): every plan they return is judged by the validator (from positions only) and by the exact
joint-state oracle (tests/joint_oracle.py), plus small plans whose answers are worked out by hand."""

from __future__ import annotations

import os
from itertools import pairwise

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from mrd.escape_plans import cut_cycles, lower_bound, refine, retime, sequential_plan, shortcut_revisits
from mrd.grid import Cell
from mrd.lacam import Config, JointGraph, JointPlanFailed, JointPlanner
from mrd.moves import MoveModel
from mrd.validate import validate
from tests.joint_instances import small_instances
from tests.joint_oracle import shortest_makespan

EXAMPLES = int(os.environ.get("MRD_ORACLE_EXAMPLES", "150"))


def _cells(plan: list[Config], width: int) -> list[list[Cell]]:
    return [[(q[i] % width, q[i] // width) for q in plan] for i in range(len(plan[0]))]


def _legal(plan: list[Config], blocked: np.ndarray, model: MoveModel) -> bool:
    return validate(_cells(plan, blocked.shape[1]), blocked, model).ok


def _graph(blocked: np.ndarray, model: MoveModel) -> JointGraph:
    return JointGraph.build(blocked, np.zeros_like(blocked), model)


# ---- hand-made plans ---------------------------------------------------------------------------------------
def test_cut_cycles_drops_the_steps_between_two_visits_of_a_configuration() -> None:
    a, b, c, d = (0, 5), (1, 5), (1, 6), (2, 6)
    assert cut_cycles([a, b, c, b, d]) == [a, b, d]
    assert cut_cycles([a, b, a, b, c]) == [a, b, c]
    assert cut_cycles([a, b, c]) == [a, b, c]


def test_shortcut_revisits_makes_a_robot_wait_instead_of_a_round_trip() -> None:
    # a 1x5 strip, ids = x. Robot 0 steps 1 -> 0 -> 1 while robot 1 walks 3 -> 4 -> 3 -> 4: robot 0's cell 1
    # is nobody else's in between, so it waits there; robot 1's cell 3 is not used by robot 0 either.
    plan = [(1, 3), (0, 4), (1, 3), (1, 4)]
    assert shortcut_revisits(plan) == [(1, 3), (1, 3), (1, 3), (1, 4)]
    # robot 1 uses robot 0's cell 2 in between: no shortcut for robot 0 there
    plan = [(2, 4), (1, 3), (0, 2), (1, 3), (2, 4)]
    out = shortcut_revisits(plan)
    assert [q[0] for q in out] == [2, 1, 1, 1, 2]  # its second visit of 1 is shortcut, 2 is not
    assert [q[1] for q in out] == [4, 4, 4, 4, 4]  # nobody else stands on 4: robot 1 just waits


def test_retime_removes_waits_and_lets_a_robot_follow_another() -> None:
    # a 1x6 strip: robot 0 walks 2 -> 5, robot 1 follows it 1 -> 4; the plan wastes steps waiting
    plan = [(2, 1), (3, 1), (3, 2), (4, 2), (4, 3), (5, 3), (5, 4)]
    out = retime(plan, 6)
    assert out == [(2, 1), (3, 2), (4, 3), (5, 4)]  # 3 steps: each robot's distance, following is legal
    # no swap: two robots that exchange cells through a bay keep the bay's order of use
    blocked = np.array([[1, 0, 1], [0, 0, 0]], dtype=bool)
    w = 3
    plan = [(3, 5), (4, 5), (1, 5), (1, 4), (1, 3), (4, 3), (5, 3)]  # robot 0 parks in the bay (1)
    assert _legal(plan, blocked, MoveModel())
    out = retime(plan, w)
    assert _legal(out, blocked, MoveModel()) and out[0] == plan[0] and out[-1] == plan[-1]
    # 4 steps, the optimum (robot 0 must go 3, 4, 1, 4, 5): robot 1 follows robot 0 into 4 as it enters the
    # bay, and robot 0 follows robot 1 back into 4 as robot 1 leaves it for 3
    assert out == [(3, 5), (4, 5), (1, 4), (4, 3), (5, 3)]


def test_sequential_plan_swaps_through_a_corridor_with_bays() -> None:
    # two 2x2 bays joined by a 1-wide corridor of 4; two robots at each end cross to the other side
    rows = ["..@@@@..", "........", "..@@@@.."]
    blocked = np.array([[ch == "@" for ch in r] for r in rows])
    w = blocked.shape[1]
    graph = _graph(blocked, MoveModel())
    starts = (1 * w + 1, 0 * w + 1, 1 * w + 6, 0 * w + 6)
    goals = (1 * w + 7, 2 * w + 7, 1 * w + 0, 2 * w + 0)
    plan = sequential_plan(graph, starts, goals, 400, 10**6)
    assert plan is not None and plan[0] == starts and plan[-1] == goals
    assert _legal(plan, blocked, MoveModel())
    assert all(sum(a != b for a, b in zip(p, q, strict=True)) <= 1 for p, q in pairwise(plan))
    short = refine(plan, w)
    assert _legal(short, blocked, MoveModel()) and short[-1] == goals
    assert len(short) < len(plan)


def test_sequential_plan_gives_up_where_no_plan_exists() -> None:
    corridor = np.zeros((1, 4), dtype=bool)
    assert sequential_plan(_graph(corridor, MoveModel()), (0, 3), (3, 0), 100, 10**5) is None


def test_lacam_says_why_it_failed() -> None:
    corridor = np.zeros((1, 4), dtype=bool)
    g = _graph(corridor, MoveModel())
    for planner, iterations, kind in ((JointPlanner(g, (0, 3), (3, 0)), 10**5, "exhausted"),):
        try:
            planner.plan(iterations)
        except JointPlanFailed as exc:
            assert exc.kind == kind
        else:
            raise AssertionError("planned a swap in a corridor")
    split = np.array([[0, 1, 0]], dtype=bool)
    try:
        JointPlanner(_graph(split, MoveModel()), (0,), (2,)).plan(10)
    except JointPlanFailed as exc:
        assert exc.kind == "unreachable"
    else:
        raise AssertionError("crossed a wall")


# ---- every plan against the validator and the oracle -------------------------------------------------------
def instances() -> st.SearchStrategy[tuple[np.ndarray, tuple[Cell, ...], tuple[Cell, ...], MoveModel]]:
    return small_instances(5, 2, 0.35)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(instances())
def test_refined_and_sequential_plans_are_legal_and_no_shorter_than_the_optimum(
    inst: tuple[np.ndarray, tuple[Cell, ...], tuple[Cell, ...], MoveModel],
) -> None:
    blocked, starts, goals, model = inst
    w = blocked.shape[1]
    best = shortest_makespan(blocked, starts, goals, model.corner_cutting, model.connectivity)
    graph = _graph(blocked, model)
    s = tuple(y * w + x for x, y in starts)
    g = tuple(y * w + x for x, y in goals)
    planner = JointPlanner(graph, s, g)
    try:
        first = planner.plan(20_000)
    except JointPlanFailed:
        first = None
    seq = sequential_plan(graph, s, g, 500, 10**6)
    if best is None:
        assert first is None and seq is None
        return
    bound = lower_bound(planner.dist, s)
    assert bound <= best
    event(f"sequential {'found' if seq else 'none'}")
    for plan in (first, seq):
        if plan is None:
            continue
        assert _legal(plan, blocked, model)
        for out in (cut_cycles(plan), shortcut_revisits(plan), retime(plan, w), refine(plan, w)):
            assert out[0] == s and out[-1] == g
            assert _legal(out, blocked, model), (plan, out)
            assert best <= len(out) - 1 <= len(plan) - 1
    if first is not None:
        star = JointPlanner(graph, s, g).plan(20_000, refine_iterations=20_000)
        assert _legal(star, blocked, model) and star[0] == s and star[-1] == g
        assert best <= len(star) - 1 <= len(first) - 1
        event(f"LaCAM* {'optimal' if len(star) - 1 == best else 'above the optimum'}")
