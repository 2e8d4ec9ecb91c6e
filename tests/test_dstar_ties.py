"""After any sequence of incremental updates, the successors D* Lite sees as equally good are exactly the
optimal first moves of a fresh Dijkstra: tie-breaks (the heading rule of MR-D* Lite) then choose among the
right set, not among whatever happened to be expanded."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mrd.dstar_lite import DStarLite
from mrd.moves import MoveModel
from tests.oracle import distances_to


@settings(max_examples=150, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from(["unit", "octile"]),
    st.booleans(),
)
def test_equal_successors_are_the_optimal_first_moves(seed: int, cost: str, cc: bool) -> None:
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(3, 8)), int(rng.integers(3, 8))
    blocked = rng.random((h, w)) < 0.2
    free = [(x, y) for y in range(h) for x in range(w) if not blocked[y, x]]
    if len(free) < 2:
        return
    start, goal = free[0], free[-1]
    model = MoveModel(cost=cost, corner_cutting=cc)  # type: ignore[arg-type]
    d = DStarLite(blocked, start, goal, model)
    d.compute_shortest_path()
    for _ in range(4):
        c = (int(rng.integers(w)), int(rng.integers(h)))
        if c not in (d.start, goal):
            blocked[c[1], c[0]] = not blocked[c[1], c[0]]
            d.set_blocked(c, bool(blocked[c[1], c[0]]))
        d.update()
        dist = distances_to(blocked, goal, cost, cc)
        if d.start not in dist or d.start == goal:
            continue
        succ = d.best_successors()
        best = min(v for _, _, v in succ)
        seen = {c for _, c, v in succ if v == best}
        oracle_best = dist[d.start]
        step = {c: (math.sqrt(2) if cost == "octile" and c[0] != d.start[0] and c[1] != d.start[1] else 1.0)
                for _, c, _ in succ}  # fmt: skip
        optimal = {c for c in step if c in dist and abs(step[c] + dist[c] - oracle_best) < 1e-9}
        assert seen == optimal
        nxt = d.next_move()
        assert nxt is not None
        d.move_start(nxt[0])
