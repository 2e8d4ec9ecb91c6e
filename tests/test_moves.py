"""The move model's one cost table: hand-computed distances and D* Lite's exact integer costs."""

from __future__ import annotations

import math

import numpy as np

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
