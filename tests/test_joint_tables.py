"""The vectorised joint graph and the lazy distance tables against their references (tests/joint_reference.py:
the per-cell build and the eager breadth-first table they replaced), on random grids, both move rules,
with the compiled search and with ``MRD_KERNEL=python``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrd import joint_moves
from mrd.joint_bfs import DistTable
from mrd.lacam import UNREACHABLE, JointGraph, JointPlanner
from mrd.moves import MoveModel
from tests.joint_reference import reference_distances, reference_neighbours, reference_open

MODELS = (MoveModel(), MoveModel(corner_cutting=True), MoveModel(connectivity=4))


def _grid(w: int, h: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    walls = rng.random((h, w)) < rng.uniform(0.0, 0.4)
    occupied = (rng.random((h, w)) < 0.15) & ~walls
    return walls, occupied


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.integers(0, 2**32 - 1), st.sampled_from(MODELS))
def test_the_vectorised_graph_is_the_per_cell_build(w: int, h: int, seed: int, model: MoveModel) -> None:
    walls, occupied = _grid(w, h, seed)
    graph = JointGraph.build(walls, occupied, model)
    want = reference_neighbours(walls, occupied, model)
    assert graph.neighbours_list() == want
    assert [graph.neighbours[s] for s in range(w * h)] == [tuple(nb) for nb in want]
    assert graph.open_cells == reference_open(walls, occupied)


@pytest.mark.parametrize("kernel", ["", "python"])
@settings(max_examples=60, deadline=None)
@given(
    w=st.integers(1, 12), h=st.integers(1, 12), seed=st.integers(0, 2**32 - 1), model=st.sampled_from(MODELS)
)
def test_lazy_tables_give_the_eager_numbers_in_any_order(
    kernel: str, w: int, h: int, seed: int, model: MoveModel
) -> None:
    walls, occupied = _grid(w, h, seed)
    mp = pytest.MonkeyPatch()
    mp.setenv("MRD_KERNEL", kernel)
    try:
        nbrs = reference_neighbours(walls, occupied, model)
        opened = reference_open(walls, occupied)
        graph = JointGraph.build(walls, occupied, model)
        order = np.random.default_rng(seed + 1).permutation(w * h).tolist()
        for goal in range(w * h):
            want = reference_distances(goal, nbrs, opened)
            lazy = DistTable(goal, graph.ptr, graph.idx, UNREACHABLE, opened[goal])
            assert [lazy[s] for s in order] == [want[s] for s in order]  # asked in a random order
            assert graph.distances(goal) == want  # the eager table, the compiled search or the reference
    finally:
        mp.undo()


def test_a_lazy_table_searches_only_as_far_as_it_is_asked() -> None:
    """On an open 64x64 grid, the distance of a cell 3 moves from the goal expands only the goal's
    neighbourhood (the cells within 2 moves: 5x5), not the map; asking for a far cell goes on from there."""
    walls = np.zeros((64, 64), dtype=bool)
    graph = JointGraph.build(walls, walls, MoveModel())
    goal = 32 * 64 + 32
    t = graph.table(goal)
    assert t[goal + 3] == 3
    assert 9 < t.expanded <= 25
    assert t[0] == 32
    assert t.expanded < 64 * 64
    assert graph.table(goal) is t  # one table per goal, kept with the graph


def test_the_same_map_state_gives_the_same_graph_and_its_tables() -> None:
    """Escapes that meet the same walls and outsiders share the graph (and what its tables computed); a
    changed wall or outsider gives another graph."""
    walls, occupied = _grid(20, 20, 7)
    model = MoveModel()
    a = JointGraph.build(walls, occupied, model)
    t = a.table(int(np.flatnonzero(~(walls | occupied).ravel())[0]))
    assert JointGraph.build(walls.copy(), occupied.copy(), model) is a
    assert a.table(t.goal) is t
    moved = occupied.copy()
    moved[0, 0] = not moved[0, 0]
    assert JointGraph.build(walls, moved, model) is not a
    more = walls.copy()
    more[5, 5] = not more[5, 5]
    assert JointGraph.build(more, occupied, model) is not a


def test_the_graph_cache_is_bounded() -> None:
    model = MoveModel()
    for seed in range(joint_moves.GRAPH_STATES + 3):
        JointGraph.build(*_grid(8, 8, 1000 + seed), model)
    assert len(joint_moves.GRAPHS) <= joint_moves.GRAPH_STATES


def test_plans_are_those_of_eager_tables() -> None:
    """A joint plan over the lazy tables is the plan over fully computed ones (the same numbers)."""
    walls, occupied = _grid(10, 10, 3)
    free = np.flatnonzero(~(walls | occupied).ravel()).tolist()
    starts, goals = free[:4], free[-4:][::-1]
    graph = JointGraph.build(walls, occupied, MoveModel())
    lazy = JointPlanner(graph, starts, goals)
    eager = JointPlanner(graph, starts, goals)
    eager.dist = [graph.distances(g) for g in goals]
    assert lazy.plan(20_000) == eager.plan(20_000)
