"""Random small joint-planning instances for the escape layer's property tests (test_escape_bounds.py,
test_escape_plans.py); apart from tests/joint_oracle.py, which imports nothing of mrd."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from mrd.grid import Cell
from mrd.moves import MoveModel


@st.composite
def small_instances(
    draw: st.DrawFn, side_two: int, min_height: int, max_density: float
) -> tuple[np.ndarray, tuple[Cell, ...], tuple[Cell, ...], MoveModel]:
    """2 or 3 robots on a random small grid (sides up to ``side_two`` for 2 robots, 4 for 3; walls up to
    ``max_density``), distinct starts and distinct goals on free cells, a random move model: small enough
    for ``shortest_makespan``."""
    n = draw(st.integers(2, 3))
    side = side_two if n == 2 else 4
    w, h = draw(st.integers(2, side)), draw(st.integers(min_height, side))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    blocked = rng.random((h, w)) < draw(st.floats(0.0, max_density))
    free = [(x, y) for y in range(h) for x in range(w) if not blocked[y, x]]
    if len(free) < n + 1:
        blocked[:] = False
        free = [(x, y) for y in range(h) for x in range(w)]
    starts = tuple(free[i] for i in rng.permutation(len(free))[:n])
    goals = tuple(free[i] for i in rng.permutation(len(free))[:n])
    model = MoveModel(corner_cutting=draw(st.booleans()), connectivity=draw(st.sampled_from([8, 8, 4])))
    return blocked, starts, goals, model
