"""The move model's one cost table: hand-computed distances and D* Lite's exact integer costs."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mrd.moves import MoveModel


def test_distances_by_hand() -> None:
    dx, dy = np.array([3, 0, -2]), np.array([-1, 0, 2])
    assert MoveModel(cost="unit").distances(dx, dy).tolist() == [3.0, 0.0, 2.0]
    assert MoveModel(connectivity=4).distances(dx, dy).tolist() == [4.0, 0.0, 4.0]
    octile = MoveModel(cost="octile").distances(dx, dy)
    assert np.allclose(octile, [2 + math.sqrt(2), 0.0, 2 * math.sqrt(2)])
    for model in (MoveModel(cost="unit"), MoveModel(cost="octile"), MoveModel(connectivity=4)):
        assert [model.heuristic(int(a), int(b)) for a, b in zip(dx, dy, strict=True)] == list(
            model.distances(dx, dy)
        )


def test_integer_costs_are_what_dstar_lite_sums() -> None:
    straight, diagonal = MoveModel(cost="octile").integer_costs
    assert straight == 10**12 and diagonal == 1_414_213_562_373  # round(sqrt(2) * 10**12)
    assert MoveModel(cost="unit").integer_costs == (1, 1)
    assert MoveModel(cost="octile", connectivity=4).integer_costs == (1, 1)


def _brute_neighbours(closed: np.ndarray, walls: np.ndarray, model: MoveModel) -> list[list[int]]:
    """The move rule written out per cell: in bounds, target open, and for a diagonal without corner
    cutting both cells beside it free of walls."""
    h, w = closed.shape
    steps = [(0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1)]  # N, NE, ... NW
    out: list[list[int]] = []
    for y in range(h):
        for x in range(w):
            nb: list[int] = []
            for dx, dy in steps:
                nx, ny = x + dx, y + dy
                if closed[y, x] or not (0 <= nx < w and 0 <= ny < h) or closed[ny, nx]:
                    continue
                if dx and dy and model.connectivity == 4:
                    continue
                if dx and dy and not model.corner_cutting and (walls[y, nx] or walls[ny, x]):
                    continue
                nb.append(ny * w + nx)
            out.append(nb)
    return out


@settings(max_examples=150, deadline=None)
@given(
    st.integers(1, 7), st.integers(1, 7), st.integers(0, 2**32 - 1), st.booleans(), st.sampled_from([4, 8])
)
def test_neighbours_follow_the_move_rule(w: int, h: int, seed: int, cut: bool, conn: int) -> None:
    rng = np.random.default_rng(seed)
    walls = rng.random((h, w)) < 0.3
    closed = walls | (rng.random((h, w)) < 0.15)
    model = MoveModel("unit", cut, 8 if conn == 8 else 4)
    got = model.neighbours(closed, walls)
    assert [list(nb) for nb in got] == _brute_neighbours(closed, walls, model)
    assert [list(nb) for nb in model.neighbours(walls)] == _brute_neighbours(walls, walls, model)


def test_table_by_hand() -> None:
    t = MoveModel("octile", corner_cutting=False).table(10)
    assert t.dirs.tolist() == list(range(8))
    assert t.offsets.tolist() == [-10, -9, 1, 11, 10, 9, -1, -11]
    assert t.costs.tolist() == [10**12, 1_414_213_562_373] * 4
    assert np.allclose(t.lengths, [1.0, math.sqrt(2)] * 4)
    assert t.corner_a.tolist() == [0, 1, 0, 1, 0, -1, 0, -1]  # the x neighbour beside a diagonal
    assert t.corner_b.tolist() == [0, -10, 0, 10, 0, 10, 0, -10]  # the y neighbour
    cut = MoveModel(corner_cutting=True).table(10)
    assert cut.corner_a.tolist() == cut.corner_b.tolist() == [0] * 8
    four = MoveModel(connectivity=4).table(10)
    assert four.dirs.tolist() == [0, 2, 4, 6] and four.offsets.tolist() == [-10, 1, 10, -1]


def test_steps_and_corners_by_hand() -> None:
    dx, dy = np.array([0, 1, 1, 2, 0]), np.array([0, 0, 1, 0, -2])
    assert MoveModel().is_step(dx, dy).tolist() == [True, True, True, False, False]
    assert MoveModel(connectivity=4).is_step(dx, dy).tolist() == [True, True, False, False, False]
    walls = np.zeros((3, 3), dtype=bool)
    walls[0, 1] = True  # (1, 0)
    src, dst = np.array([[0, 0], [0, 0], [2, 1], [0, 1]]), np.array([[1, 1], [1, 0], [1, 0], [1, 2]])
    # (0,0)->(1,1) passes (1,0); (0,0)->(1,0) is straight; (2,1)->(1,0) ends on the wall and passes (1,1),
    # (2,0)?: (2,0) is free and (1,1) is free, so no corner is cut; (0,1)->(1,2) passes (1,1), (0,2)
    assert MoveModel().cuts_corner(walls, src, dst).tolist() == [True, False, False, False]
    assert not MoveModel(corner_cutting=True).cuts_corner(walls, src, dst).any()
    assert not MoveModel(connectivity=4).cuts_corner(walls, src, dst).any()
