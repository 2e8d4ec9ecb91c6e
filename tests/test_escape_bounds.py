"""The pair bound (mrd/escape_bounds.py) against the exact joint-state oracle (tests/joint_oracle.py): it
is never above the optimal makespan (a lower bound), never below the solo bound, equal to the pair's
optimum for two robots when its search is not cut short, and a cut-short search still gives a bound."""

from __future__ import annotations

import os

import numpy as np
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from mrd.escape_bounds import pair_bound
from mrd.escape_plans import lower_bound
from mrd.grid import Cell
from mrd.lacam import JointGraph, JointPlanner
from mrd.moves import MoveModel
from tests.joint_instances import small_instances
from tests.joint_oracle import shortest_makespan

EXAMPLES = int(os.environ.get("MRD_ORACLE_EXAMPLES", "150"))


def _setup(
    blocked: np.ndarray, starts: tuple[Cell, ...], goals: tuple[Cell, ...], model: MoveModel
) -> tuple[JointGraph, tuple[int, ...], tuple[int, ...], list[list[int]]]:
    w = blocked.shape[1]
    graph = JointGraph.build(blocked, np.zeros_like(blocked), model)
    s = tuple(y * w + x for x, y in starts)
    g = tuple(y * w + x for x, y in goals)
    return graph, s, g, JointPlanner(graph, s, g).dist


def test_a_swap_through_a_corridor_with_bays_counts_the_backing_out() -> None:
    """Two robots swap ends of a 1-wide corridor of 4 cells between two 1-cell bays (above its ends).
    Solo distance 5; by hand: one robot steps into the bay above its end (diagonal forbidden without
    corner cutting: 2 steps, so the other has passed after 5 + 1), and the oracle agrees."""
    rows = ["@.@@@@.@", "........"]
    blocked = np.array([[ch == "@" for ch in r] for r in rows])
    starts, goals = ((1, 1), (6, 1)), ((6, 1), (1, 1))
    model = MoveModel()
    graph, s, g, dist = _setup(blocked, starts, goals, model)
    best = shortest_makespan(blocked, starts, goals)
    assert lower_bound(dist, s) == 5
    assert best is not None and best > 5
    assert pair_bound(graph, s, g, dist) == best
    # a search stopped after a few states still gives a valid (smaller or equal) bound
    assert 5 <= pair_bound(graph, s, g, dist, max_work=3) <= best


def instances() -> st.SearchStrategy[tuple[np.ndarray, tuple[Cell, ...], tuple[Cell, ...], MoveModel]]:
    return small_instances(6, 1, 0.4)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(instances(), st.sampled_from([1, 10, 20_000]))
@example(  # two diagonals crossing in a 2x2 room: the paths share no cell, yet the pair must take 2 steps
    (np.zeros((2, 2), dtype=bool), ((1, 0), (0, 0)), ((0, 1), (1, 1)), MoveModel(corner_cutting=False)),
    20_000,
)
def test_the_pair_bound_is_a_lower_bound_and_exact_for_two_robots(
    inst: tuple[np.ndarray, tuple[Cell, ...], tuple[Cell, ...], MoveModel], work: int
) -> None:
    blocked, starts, goals, model = inst
    best = shortest_makespan(blocked, starts, goals, model.corner_cutting, model.connectivity)
    graph, s, g, dist = _setup(blocked, starts, goals, model)
    if best is None:
        event("no joint plan")
        return
    solo = lower_bound(dist, s)
    bound = pair_bound(graph, s, g, dist, max_work=work)
    assert solo <= bound <= best, (solo, bound, best)
    event("above solo" if bound > solo else "= solo")
    if len(s) == 2 and work == 20_000:
        assert bound == best  # the pair's own optimum: the search ran to the goal
