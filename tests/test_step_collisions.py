"""The one step-collision rule (``mrd.validate.step_collisions``) and everything that uses it or keeps its
own fast copy (the escape layer's ``first_collision`` and guard, ``conflicts.crossing``, LaCAM's
``JointPlanner._legal``), each held against ``validate`` run on the two configurations as a trajectory."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mrd import conflicts
from mrd.escape import first_collision
from mrd.grid import Cell
from mrd.lacam import JointGraph, JointPlanner
from mrd.moves import MoveModel
from mrd.validate import COLLISION_KINDS, step_collisions, validate

Move = tuple[Cell, Cell]
W = H = 4


@st.composite
def steps(draw: st.DrawFn, distinct_starts: bool = True, unit: bool = True) -> list[Move]:
    """One step of up to 6 robots on a 4 x 4 grid: distinct starts (no collision at t = 0), each robot
    staying or moving to a neighbour (``unit``) or anywhere."""
    cells = [(x, y) for y in range(H) for x in range(W)]
    n = draw(st.integers(1, 6))
    starts = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=distinct_starts))
    moves = []
    for x, y in starts:
        if unit:
            dx, dy = draw(st.integers(-1, 1)), draw(st.integers(-1, 1))
            to = (min(max(x + dx, 0), W - 1), min(max(y + dy, 0), H - 1))
        else:
            to = draw(st.sampled_from(cells))
        moves.append(((x, y), to))
    return moves


def oracle(moves: list[Move]) -> set[tuple[int, int, str]]:
    """The collisions ``validate`` finds in the step t = 0 -> 1, as pairs ``(i, j, kind)`` with i < j."""
    report = validate([[a, b] for a, b in moves], np.zeros((H, W), dtype=bool))
    out = set()
    for v in report.violations:
        if v.kind in COLLISION_KINDS and v.step == 1:
            out.update((i, j, v.kind) for i, j in itertools.combinations(v.robots, 2))
    return out


@settings(max_examples=400, deadline=None)
@given(steps(unit=False) | steps(unit=True))
def test_step_collisions_are_validates_collisions(moves: list[Move]) -> None:
    found = step_collisions(moves)
    assert set(found) == oracle(moves)
    assert len(found) == len(set(found))
    assert found == sorted(found, key=lambda f: (f[0], f[1], COLLISION_KINDS.index(f[2])))


@settings(max_examples=300, deadline=None)
@given(steps())
def test_first_collision_is_the_first_pair_validate_finds(moves: list[Move]) -> None:
    pairs = sorted({(i, j) for i, j, _k in oracle(moves)})
    assert first_collision(moves) == (pairs[0] if pairs else None)


@settings(max_examples=300, deadline=None)
@given(steps())
def test_conflicts_crossing_is_the_validators_diagonal_crossing(moves: list[Move]) -> None:
    want = {(i, j) for i, j, k in oracle(moves) if k == "diagonal_crossing"}
    for i, j in itertools.combinations(range(len(moves)), 2):
        (a, b), (c, d) = moves[i], moves[j]
        assert conflicts.crossing(a, b, c, d) == ((i, j) in want)
        assert conflicts.crossing(c, d, a, b) == ((i, j) in want)


def test_hand_made_step() -> None:
    moves = [((0, 0), (1, 1)), ((1, 0), (0, 1)), ((2, 2), (3, 2)), ((3, 2), (2, 2)), ((3, 3), (3, 3))]
    moves.append(((3, 1), (3, 2)))  # into the cell robot 2 moves to
    assert step_collisions(moves) == [(0, 1, "diagonal_crossing"), (2, 3, "swap"), (2, 5, "vertex")]
    assert step_collisions([((0, 0), (1, 0)), ((1, 0), (2, 0))]) == []  # following is no collision


@settings(max_examples=300, deadline=None)
@given(steps(), st.data())
def test_lacams_move_check_is_the_step_rule(moves: list[Move], data: st.DataObject) -> None:
    """``JointPlanner._legal(i, u, v)`` against the moves already decided for the robots before ``i``
    (as PIBT asks it): legal exactly when ``step_collisions`` of those moves plus ``u -> v`` has no
    collision involving robot ``i``."""
    graph = JointGraph.build(np.zeros((H, W), dtype=bool), np.zeros((H, W), dtype=bool), MoveModel())
    cell_id = {(x, y): y * W + x for y in range(H) for x in range(W)}
    q_from = tuple(cell_id[a] for a, _b in moves)
    planner = JointPlanner(graph, q_from, q_from)
    i = data.draw(st.integers(0, len(moves) - 1))
    decided = [j for j in range(len(moves)) if j != i and data.draw(st.booleans())]
    q_to = [planner.nil] * len(moves)
    for j, u in enumerate(q_from):
        planner._now[u] = j
    for j in decided:
        q_to[j] = cell_id[moves[j][1]]
        planner._next[q_to[j]] = j
    legal = planner._legal(i, q_from[i], cell_id[moves[i][1]], q_from, q_to)
    subset = [moves[j] for j in decided] + [moves[i]]
    rest_collide = step_collisions(subset[:-1])
    involved = [c for c in step_collisions(subset) if c not in rest_collide]
    assert legal == (not involved)
