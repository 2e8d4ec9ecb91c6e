"""The compiled path search of ``sequential_plan`` (``mrd.escape_bfs.path_search``) against the plain
Python search it replaced (``path_search_reference``): the same path and the same work on random small
instances, and the same sequential plans under ``MRD_KERNEL=python`` and with the kernel."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrd import escape_bfs
from mrd.escape_plans import sequential_plan
from mrd.lacam import JointGraph
from mrd.moves import MoveModel
from tests.joint_instances import small_instances

EXAMPLES = int(os.environ.get("MRD_ORACLE_EXAMPLES", "150"))


@st.composite
def searches(draw: st.DrawFn) -> tuple[JointGraph, int, set[int], int, set[int] | None]:
    w, h = draw(st.integers(1, 7)), draw(st.integers(1, 7))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    walls = rng.random((h, w)) < draw(st.floats(0.0, 0.4))
    occupied = (rng.random((h, w)) < draw(st.floats(0.0, 0.2))) & ~walls
    model = MoveModel(corner_cutting=draw(st.booleans()), connectivity=draw(st.sampled_from([8, 4])))
    graph = JointGraph.build(walls, occupied, model)
    cells = w * h
    src = draw(st.integers(0, cells - 1))
    blocked = set(draw(st.lists(st.integers(0, cells - 1), max_size=cells)))
    goal = draw(st.integers(-1, cells - 1))
    avoid = draw(st.none() | st.sets(st.integers(0, cells - 1), max_size=cells))
    return graph, src, blocked, goal, avoid


@settings(max_examples=EXAMPLES * 2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(searches())
def test_compiled_path_search_matches_the_python_search(
    case: tuple[JointGraph, int, set[int], int, set[int] | None],
) -> None:
    graph, src, blocked, goal, avoid = case
    want = escape_bfs.path_search_reference(graph.neighbours, src, blocked, goal, avoid)
    assert escape_bfs.path_search(graph.ptr, graph.idx, src, blocked, goal, avoid) == want


def test_the_search_finds_a_known_shortest_path_and_counts_its_work() -> None:
    # a 1x5 corridor, 4-connected: from 0 to 4 expands all five cells; cell 2 blocked: no path, 2 expanded
    graph = JointGraph.build(
        np.zeros((1, 5), dtype=bool), np.zeros((1, 5), dtype=bool), MoveModel(connectivity=4)
    )
    for form in (
        lambda b, g, a: escape_bfs.path_search(graph.ptr, graph.idx, 0, b, g, a),
        lambda b, g, a: escape_bfs.path_search_reference(graph.neighbours, 0, b, g, a),
    ):
        assert form(set(), 4, None) == ([0, 1, 2, 3, 4], 5)
        assert form({2}, 4, None) == (None, 2)
        assert form(set(), -1, {0, 1, 2}) == ([0, 1, 2, 3], 4)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_instances(side_two=6, min_height=1, max_density=0.3), st.sampled_from([5, 30, 10**6]))
def test_sequential_plan_is_the_same_with_and_without_the_kernel(
    case: tuple[np.ndarray, tuple[tuple[int, int], ...], tuple[tuple[int, int], ...], MoveModel],
    max_work: int,
) -> None:
    blocked, starts, goals, model = case
    w = blocked.shape[1]
    graph = JointGraph.build(blocked, np.zeros_like(blocked), model)
    s = tuple(y * w + x for x, y in starts)
    g = tuple(y * w + x for x, y in goals)
    compiled = sequential_plan(graph, s, g, 500, max_work)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MRD_KERNEL", "python")
        plain = sequential_plan(graph, s, g, 500, max_work)
    assert compiled == plain
