"""The map mrd hands pymapf (``pymapf_adapter._pymapf_map``, pymapf's public ``ExplicitGraph``): without
corner cutting it is pymapf's own ``GridMap``, cell for cell and in the same neighbour order (so pymapf's
solvers break ties as on their grid); with it, the diagonals mrd's move model adds and nothing else."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrd.moves import MoveModel
from mrd.peers.pymapf_adapter import _pymapf_map
from mrd.scenario import TRUTH_FREE, TRUTH_HIDDEN, TRUTH_KNOWN

pm = pytest.importorskip("pymapf")


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 7), st.integers(1, 7), st.integers(0, 2**32 - 1), st.booleans(), st.sampled_from([4, 8])
)
def test_the_map_is_pymapfs_grid_or_adds_only_corner_cuts(
    w: int, h: int, seed: int, cut: bool, conn: int
) -> None:
    rng = np.random.default_rng(seed)
    truth = rng.choice([TRUTH_FREE, TRUTH_FREE, TRUTH_KNOWN, TRUTH_HIDDEN], size=(h, w)).astype(np.uint8)
    graph = _pymapf_map(pm, truth != TRUTH_FREE, MoveModel("unit", cut, 8 if conn == 8 else 4))
    grid = pm.GridMap((truth != TRUTH_FREE).astype(int).tolist())
    diagonals = conn == 8
    assert graph.free_cells == grid.free_cells
    for r in range(-1, h + 1):
        for c in range(-1, w + 1):
            cell = (r, c)
            assert graph.in_bounds(cell) == grid.in_bounds(cell)
            assert graph.is_free(cell) == grid.is_free(cell)
            if not grid.is_free(cell):
                continue
            mine, theirs = graph.neighbors(cell, diagonals), grid.neighbors(cell, diagonals)
            if not (cut and diagonals):
                assert mine == theirs
                continue
            assert mine[: len([n for n in theirs if n[0] == r or n[1] == c])] == [
                n for n in theirs if n[0] == r or n[1] == c
            ]  # the straight moves first, as pymapf lists them
            extra = set(mine) - set(theirs)
            assert set(theirs) <= set(mine)
            assert all(abs(n[0] - r) == 1 and abs(n[1] - c) == 1 and grid.is_free(n) for n in extra)
            free_diagonals = {
                (r + dr, c + dc) for dr in (-1, 1) for dc in (-1, 1) if grid.is_free((r + dr, c + dc))
            }
            assert {n for n in mine if n[0] != r and n[1] != c} == free_diagonals
