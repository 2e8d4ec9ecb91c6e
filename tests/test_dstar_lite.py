"""D* Lite: hand-computed answers, and incremental replanning checked against an independent Dijkstra.

Known answers below were worked out on paper from the move rules (written next to each case), not by
running the planner. The property tests compare with ``tests/oracle.py``, which shares no code with
mrd.dstar_lite, and check extracted paths with a legality checker written here from the rules.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrd.dstar_lite import DStarLite
from mrd.moves import FixedOrder, MoveModel, SmallestTurn
from tests.oracle import dijkstra_cost

R2 = math.sqrt(2.0)
Mask = npt.NDArray[np.bool_]


def mask(rows: list[str]) -> Mask:
    """'@' blocked, '.' free; rows top first, so mask[y, x]."""
    return np.array([[ch == "@" for ch in row] for row in rows], dtype=bool)


def plan(blocked: Mask, start: tuple[int, int], goal: tuple[int, int], model: MoveModel) -> DStarLite:
    d = DStarLite(blocked, start, goal, model)
    d.compute_shortest_path()
    return d


def free(blocked: Mask, x: int, y: int) -> bool:
    h, w = blocked.shape
    return 0 <= x < w and 0 <= y < h and not blocked[y, x]


def legal_path_cost(
    path: list[tuple[int, int]],
    blocked: Mask,
    start: tuple[int, int],
    goal: tuple[int, int],
    model: MoveModel,
) -> float:
    """Fail unless ``path`` is a legal start..goal path under ``model``; return its cost."""
    assert path, "empty path"
    assert path[0] == start and path[-1] == goal, (path[0], path[-1], start, goal)
    diag = R2 if model.cost == "octile" else 1.0
    total = 0.0
    for x, y in path:
        assert free(blocked, x, y), f"path enters blocked or outside cell {(x, y)}"
    for (x0, y0), (x1, y1) in itertools.pairwise(path):
        dx, dy = x1 - x0, y1 - y0
        assert max(abs(dx), abs(dy)) == 1, f"not a unit move: {(x0, y0)} -> {(x1, y1)}"
        if dx and dy:
            assert model.connectivity == 8, f"diagonal move with 4-connectivity at {(x0, y0)}"
            if not model.corner_cutting:
                assert free(blocked, x0 + dx, y0) and free(blocked, x0, y0 + dy), f"corner cut at {(x0, y0)}"
            total += diag
        else:
            total += 1.0
    return total


# ---- known answers ---------------------------------------------------------------------------------

OPEN3 = mask(["...", "...", "..."])


@pytest.mark.parametrize(
    ("goal", "model", "expected"),
    [
        # (0,0) -> (2,2): two diagonal steps
        ((2, 2), MoveModel("unit"), 2.0),
        ((2, 2), MoveModel("octile"), 2 * R2),
        ((2, 2), MoveModel("unit", connectivity=4), 4.0),
        # (0,0) -> (2,1): one diagonal, one straight
        ((2, 1), MoveModel("unit"), 2.0),
        ((2, 1), MoveModel("octile"), 1 + R2),
        ((2, 1), MoveModel("octile", connectivity=4), 3.0),
        ((0, 0), MoveModel("octile"), 0.0),
    ],
)
def test_open_3x3(goal: tuple[int, int], model: MoveModel, expected: float) -> None:
    d = plan(OPEN3, (0, 0), goal, model)
    assert d.has_path
    assert d.path_cost == pytest.approx(expected, abs=1e-12)
    assert legal_path_cost(d.path(), OPEN3, (0, 0), goal, model) == pytest.approx(expected, abs=1e-12)


# Column x=2 is open only at the bottom row, so every path goes through (2,2). Without corner cutting
# (2,2) can only be entered from (1,2) and left to (3,2) (the diagonals touch the wall at (2,1)), so the
# path is (0,0)..(1,2) [octile 1+sqrt2, Chebyshev 2], (1,2)-(2,2)-(3,2) [2], (3,2)..(4,0) [as the first].
# With corner cutting (0,0)-(1,1)-(2,2)-(3,1)-(4,0) is four diagonals.
WALL = mask(["..@..", "..@..", "....."])


@pytest.mark.parametrize(
    ("model", "expected"),
    [
        (MoveModel("octile", corner_cutting=False), 4 + 2 * R2),
        (MoveModel("octile", corner_cutting=True), 4 * R2),
        (MoveModel("unit", corner_cutting=False), 6.0),
        (MoveModel("unit", corner_cutting=True), 4.0),
        (MoveModel("unit", connectivity=4), 8.0),
    ],
)
def test_wall_forces_detour(model: MoveModel, expected: float) -> None:
    d = plan(WALL, (0, 0), (4, 0), model)
    assert d.path_cost == pytest.approx(expected, abs=1e-12)
    path = d.path()
    assert (2, 2) in path
    assert legal_path_cost(path, WALL, (0, 0), (4, 0), model) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    ("rows", "cost", "corner_cutting", "expected"),
    [
        # one corner blocked: no cutting goes round by two straight steps
        ([".@", ".."], "octile", False, 2.0),
        ([".@", ".."], "octile", True, R2),
        ([".@", ".."], "unit", False, 2.0),
        ([".@", ".."], "unit", True, 1.0),
        # both corners blocked: the diagonal is the only way, and only with corner cutting
        ([".@", "@."], "octile", False, math.inf),
        ([".@", "@."], "octile", True, R2),
        ([".@", "@."], "unit", True, 1.0),
    ],
)
def test_corner_cutting(rows: list[str], cost: str, corner_cutting: bool, expected: float) -> None:
    blocked = mask(rows)
    model = MoveModel(cost, corner_cutting=corner_cutting)  # type: ignore[arg-type]
    d = plan(blocked, (0, 0), (1, 1), model)
    if math.isinf(expected):
        assert not d.has_path
        assert d.path() == []
    else:
        assert d.path_cost == pytest.approx(expected, abs=1e-12)
        assert legal_path_cost(d.path(), blocked, (0, 0), (1, 1), model) == pytest.approx(expected)


def test_block_and_unblock_a_corridor() -> None:
    corridor = mask(["....."])
    d = plan(corridor, (0, 0), (4, 0), MoveModel("octile"))
    assert d.path_cost == 4.0
    d.set_blocked((2, 0), True)
    d.update()
    assert not d.has_path and d.path() == []
    d.set_blocked((2, 0), False)
    d.update()
    assert d.path_cost == 4.0
    assert d.path() == [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]


def test_goal_blocked_later_means_no_path() -> None:
    d = plan(mask(["..."]), (0, 0), (2, 0), MoveModel())
    d.set_blocked((2, 0), True)
    d.update()
    assert not d.has_path
    assert d.path() == []


def test_goal_blocked_from_the_start_means_no_path() -> None:
    """A goal that is an obstacle when the planner is built is unreachable, as when it is blocked later.

    Regression: compute_shortest_path's overconsistent branch used to relax the goal's neighbours
    without checking that the goal itself is passable, giving has_path True, path_cost 2 and a path()
    that stopped at (1,0).
    """
    d = plan(mask(["..@"]), (0, 0), (2, 0), MoveModel())
    assert not d.has_path
    assert d.path_cost == math.inf
    assert d.path() == []


# ---- g(start) = inf with rhs(start) finite -----------------------------------------------------------


def test_start_left_overconsistent_still_gives_the_path() -> None:
    """The optimized loop exits when TopKey >= key(start) and rhs(start) <= g(start), so start can stay
    unexpanded (g inf, rhs finite). Start next to the goal: expanding the goal gives rhs(start) = 1 and
    key(start) = (1, 1), which no other queued vertex beats, so the loop stops there.
    """
    d = plan(mask([".."]), (0, 0), (1, 0), MoveModel("octile"))
    assert d.g((0, 0)) == math.inf
    assert d.rhs((0, 0)) == 1.0
    assert d.has_path and d.path_cost == 1.0
    assert d.path() == [(0, 0), (1, 0)]


def test_start_overconsistent_cases_are_common_and_correct() -> None:
    rng = np.random.default_rng(12345)
    found = 0
    for _ in range(300):
        h, w = (int(v) for v in rng.integers(2, 9, size=2))
        blocked = rng.random((h, w)) < 0.3
        start = (int(rng.integers(w)), int(rng.integers(h)))
        goal = (int(rng.integers(w)), int(rng.integers(h)))
        blocked[start[1], start[0]] = blocked[goal[1], goal[0]] = False
        if start == goal:
            continue
        for model in (MoveModel("octile"), MoveModel("unit", corner_cutting=True)):
            d = plan(blocked, start, goal, model)
            if d.g(start) == math.inf and d.rhs(start) < math.inf:
                found += 1
                expected = dijkstra_cost(blocked, start, goal, model.cost, model.corner_cutting)
                assert d.has_path
                assert abs(d.path_cost - expected) < 1e-9
                assert abs(legal_path_cost(d.path(), blocked, start, goal, model) - expected) < 1e-9
    assert found >= 10, f"only {found} cases with g(start) = inf < rhs(start): the test lost its point"


# ---- tie-breaks ------------------------------------------------------------------------------------

# 5x5 open grid, unit cost, start (2,4) bottom middle, goal (2,0) top middle: N (2,3), NE (3,3) and
# NW (1,3) all leave 3 Chebyshev steps, so c + g = 4 for each; every other first move gives 5.
OPEN5 = mask(["....."] * 5)


@pytest.mark.parametrize(
    ("heading", "expected"),
    [
        (0, ((2, 3), 0)),  # heading N: straight on
        (2, ((3, 3), 1)),  # heading E: NE is one step left, N two, NW three
        (6, ((1, 3), 7)),  # heading W: NW is one step right
        (1, ((3, 3), 1)),  # heading NE: straight on
        (4, ((1, 3), 7)),  # heading S: NE and NW are both 3 steps away; right-hand (clockwise) first -> NW
    ],
)
def test_smallest_turn_tie_break(heading: int, expected: tuple[tuple[int, int], int]) -> None:
    d = DStarLite(OPEN5, (2, 4), (2, 0), MoveModel("unit"), tie_break=SmallestTurn())
    d.compute_shortest_path()
    assert d.next_move(heading) == expected
    assert d.path(heading)[1] == expected[0]


def test_fixed_order_ignores_heading() -> None:
    d = DStarLite(OPEN5, (2, 4), (2, 0), MoveModel("unit"), tie_break=FixedOrder())
    d.compute_shortest_path()
    for heading in range(8):
        assert d.next_move(heading) == ((2, 3), 0)


# ---- property tests against Dijkstra ---------------------------------------------------------------

MODELS = [
    MoveModel("unit", corner_cutting=False),
    MoveModel("unit", corner_cutting=True),
    MoveModel("octile", corner_cutting=False),
    MoveModel("octile", corner_cutting=True),
    MoveModel("unit", connectivity=4),
]

Problem = tuple[Mask, tuple[int, int], tuple[int, int], list[tuple[int, list[tuple[tuple[int, int], bool]]]]]


@st.composite
def problems(draw: st.DrawFn) -> Problem:
    """A 2..8 x 2..8 grid with ~30% obstacles, start, goal, and rounds of (steps to move, cell changes)."""
    w = draw(st.integers(2, 8))
    h = draw(st.integers(2, 8))
    # v >= 7 is an obstacle: 30%, and shrinking (towards 0) removes obstacles
    cells_blocked = draw(st.lists(st.integers(0, 9).map(lambda v: v >= 7), min_size=w * h, max_size=w * h))
    blocked = np.array(cells_blocked, dtype=bool).reshape(h, w)
    cell = st.tuples(st.integers(0, w - 1), st.integers(0, h - 1))
    start = draw(cell)
    goal = draw(cell)
    rounds = draw(
        st.lists(
            st.tuples(st.integers(0, 3), st.lists(st.tuples(cell, st.booleans()), min_size=1, max_size=4)),
            max_size=8,
        )
    )
    return blocked, start, goal, rounds


def check_against_dijkstra(
    d: DStarLite, blocked: Mask, start: tuple[int, int], goal: tuple[int, int], model: MoveModel
) -> None:
    expected = dijkstra_cost(blocked, start, goal, model.cost, model.corner_cutting, model.connectivity)
    assert d.start == start
    if math.isinf(expected):
        assert not d.has_path, f"planner has a path of cost {d.path_cost}, Dijkstra none"
        assert d.path() == []
        return
    assert d.has_path, f"planner has no path, Dijkstra {expected}"
    assert abs(d.path_cost - expected) < 1e-9, (d.path_cost, expected)
    assert abs(legal_path_cost(d.path(), blocked, start, goal, model) - expected) < 1e-9


@pytest.mark.parametrize(
    "model", MODELS, ids=lambda m: f"{m.cost}-{'cc' if m.corner_cutting else 'nocc'}-{m.connectivity}"
)
@settings(max_examples=150, deadline=None)
@given(problem=problems())
def test_replanning_matches_dijkstra(model: MoveModel, problem: Problem) -> None:
    """After every update(), the planner's cost and path agree with a fresh Dijkstra on the current map.

    The goal may be blocked, initially or by a change; the robot's own cell never is (it stands there).
    Each round the robot first moves 0..3 cells along its current path, then the changes are sensed
    and update() replans.
    """
    blocked, start, goal, rounds = problem
    blocked = blocked.copy()
    blocked[start[1], start[0]] = False
    d = plan(blocked, start, goal, model)
    check_against_dijkstra(d, blocked, start, goal, model)
    for steps, changes in rounds:
        path = d.path()
        if path and steps:
            start = path[min(steps, len(path) - 1)]
            d.move_start(start)
        for (x, y), value in changes:
            if (x, y) == start:
                continue
            blocked[y, x] = value
            d.set_blocked((x, y), value)
        d.update()
        check_against_dijkstra(d, blocked, start, goal, model)
