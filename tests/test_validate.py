"""Run validator tests: hand-made runs with answers obvious by construction, and a brute-force oracle."""

from __future__ import annotations

from collections import Counter

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrd.grid import Cell
from mrd.moves import MoveModel
from mrd.validate import VIOLATION_KINDS, ValidationReport, Violation, validate

FREE5 = np.zeros((5, 5), dtype=bool)
Key = tuple[str, int, tuple[int, ...]]
Run = tuple[list[list[Cell]], npt.NDArray[np.bool_], MoveModel | None]


def kinds(report: ValidationReport) -> list[str]:
    return [v.kind for v in report.violations]


# --- hand-made runs -----------------------------------------------------------------------------------------


def test_clean_run_has_no_violations() -> None:
    trajs = [[(0, 0), (1, 0), (2, 0)], [(0, 2), (1, 2), (2, 2), (3, 2)], [(4, 4)]]
    report = validate(trajs, FREE5, MoveModel())
    assert report.ok
    assert report.violations == ()
    assert report.counts() == dict.fromkeys(VIOLATION_KINDS, 0)
    assert report.collisions() == 0


def test_vertex_collision_exact_step_and_robots() -> None:
    trajs = [[(0, 1), (1, 1), (2, 1)], [(2, 1), (1, 1), (0, 1)], [(1, 0), (1, 1), (1, 2)]]
    report = validate(trajs, FREE5)
    assert report.violations == (Violation("vertex", 1, (0, 1, 2), ((1, 1),)),)
    assert report.collisions() == 1
    assert not report.ok


def test_swap_is_reported_at_the_step_the_move_completes() -> None:
    trajs = [[(0, 0), (0, 0), (1, 0)], [(1, 0), (1, 0), (0, 0)]]
    report = validate(trajs, FREE5)
    assert report.violations == (Violation("swap", 2, (0, 1), ((0, 0), (1, 0))),)


def test_swap_cells_follow_the_lower_robot() -> None:
    trajs = [[(1, 0), (0, 0)], [(0, 0), (1, 0)]]
    assert validate(trajs, FREE5).violations == (Violation("swap", 1, (0, 1), ((1, 0), (0, 0))),)


@pytest.mark.parametrize(
    ("a", "b"),
    [
        ([(0, 0), (1, 1)], [(1, 0), (0, 1)]),
        ([(0, 0), (1, 1)], [(0, 1), (1, 0)]),
        ([(1, 1), (0, 0)], [(0, 1), (1, 0)]),
        ([(2, 3), (3, 2)], [(3, 3), (2, 2)]),
    ],
)
def test_diagonal_crossing(a: list[Cell], b: list[Cell]) -> None:
    report = validate([a, b], FREE5)
    assert report.violations == (Violation("diagonal_crossing", 1, (0, 1), (a[0], a[1], b[0], b[1])),)
    assert report.counts()["swap"] == 0 and report.counts()["vertex"] == 0
    assert report.collisions() == 1


def test_parallel_diagonals_do_not_cross() -> None:
    trajs = [[(0, 0), (1, 1)], [(1, 0), (2, 1)]]
    assert validate(trajs, FREE5).ok


def test_follow_the_leader_is_not_a_violation() -> None:
    trajs = [[(2, 0), (3, 0), (4, 0)], [(1, 0), (2, 0), (3, 0)], [(0, 0), (1, 0), (2, 0)]]
    assert validate(trajs, FREE5, MoveModel()).ok


def test_rotation_of_four_round_a_square_is_not_a_violation() -> None:
    # Every robot moves into the cell another leaves in the same step: no shared cell, no shared edge.
    trajs = [[(0, 0), (1, 0)], [(1, 0), (1, 1)], [(1, 1), (0, 1)], [(0, 1), (0, 0)]]
    assert validate(trajs, FREE5, MoveModel(connectivity=4)).ok


def test_robot_waiting_at_goal_still_occupies_it() -> None:
    trajs = [[(2, 2)], [(0, 2), (1, 2), (2, 2)]]
    report = validate(trajs, FREE5)
    assert report.violations == (Violation("vertex", 2, (0, 1), ((2, 2),)),)


def test_obstacle_entry_once_per_robot_per_time() -> None:
    blocked = FREE5.copy()
    blocked[0, 1] = True  # cell (1, 0)
    trajs = [[(0, 0), (1, 0), (1, 0), (2, 0)]]
    report = validate(trajs, blocked)
    assert report.violations == (
        Violation("obstacle", 1, (0,), ((1, 0),)),
        Violation("obstacle", 2, (0,), ((1, 0),)),
    )


def test_padding_keeps_a_robot_on_its_last_obstacle_cell() -> None:
    blocked = FREE5.copy()
    blocked[0, 1] = True
    report = validate([[(0, 0), (1, 0)], [(4, 4), (4, 3), (4, 2)]], blocked)
    assert [(v.kind, v.step) for v in report.violations] == [("obstacle", 1), ("obstacle", 2)]


def test_corner_cutting_disabled_vs_allowed() -> None:
    blocked = FREE5.copy()
    blocked[0, 1] = True  # (1, 0) is orthogonally adjacent to the move (0, 0) -> (1, 1)
    trajs = [[(0, 0), (1, 1)]]
    report = validate(trajs, blocked, MoveModel(corner_cutting=False))
    assert report.violations == (Violation("corner_cutting", 1, (0,), ((0, 0), (1, 1))),)
    assert validate(trajs, blocked, MoveModel(corner_cutting=True)).ok
    assert validate(trajs, blocked, None).ok


def test_corner_cutting_other_corner_and_reverse_direction() -> None:
    blocked = FREE5.copy()
    blocked[1, 0] = True  # (0, 1)
    trajs = [[(1, 0), (0, 1)], [(1, 1), (0, 0)], [(3, 3), (4, 4)]]
    report = validate(trajs, blocked, MoveModel())
    # Robot 0 ends on the obstacle but its corners (0, 0), (1, 1) are free; robot 1 cuts past (0, 1).
    assert [(v.kind, v.robots) for v in report.violations] == [
        ("diagonal_crossing", (0, 1)),
        ("obstacle", (0,)),
        ("corner_cutting", (1,)),
    ]


def test_two_cell_jump() -> None:
    trajs = [[(0, 0), (2, 0), (3, 0)]]
    assert validate(trajs, FREE5, MoveModel()).violations == (Violation("jump", 1, (0,), ((0, 0), (2, 0))),)
    assert validate([[(0, 0), (2, 1)]], FREE5).counts()["jump"] == 1


def test_diagonal_under_4_connectivity_is_a_jump_not_a_corner_cut() -> None:
    blocked = FREE5.copy()
    blocked[0, 1] = True
    trajs = [[(0, 0), (0, 1), (1, 2)]]
    report = validate(trajs, blocked, MoveModel(connectivity=4))
    assert report.violations == (Violation("jump", 2, (0,), ((0, 1), (1, 2))),)
    assert validate(trajs, blocked, MoveModel(connectivity=8, corner_cutting=True)).ok


def test_out_of_bounds_skips_other_checks_for_that_cell() -> None:
    trajs = [[(4, 0), (5, 0), (4, 0)], [(0, 0), (0, -1), (0, -1)], [(1, 0), (0, -1)]]
    report = validate(trajs, FREE5, MoveModel(connectivity=4))
    # No vertex for robots 1 and 2 on (0, -1), no jump for robot 0's moves out and back.
    assert report.violations == (
        Violation("out_of_bounds", 1, (0,), ((5, 0),)),
        Violation("out_of_bounds", 1, (1,), ((0, -1),)),
        Violation("out_of_bounds", 1, (2,), ((0, -1),)),
        Violation("out_of_bounds", 2, (1,), ((0, -1),)),
        Violation("out_of_bounds", 2, (2,), ((0, -1),)),
    )


def test_duplicate_starts_are_a_vertex_collision_at_time_zero() -> None:
    trajs = [[(3, 3), (3, 4)], [(1, 1), (2, 1)], [(3, 3), (4, 3)]]
    assert validate(trajs, FREE5).violations == (Violation("vertex", 0, (0, 2), ((3, 3),)),)


def test_report_order_and_counts() -> None:
    blocked = FREE5.copy()
    blocked[4, 4] = True
    trajs = [[(0, 0), (1, 0), (4, 4)], [(1, 0), (0, 0), (3, 3)]]
    report = validate(trajs, blocked, MoveModel())
    assert [(v.step, v.kind) for v in report.violations] == [
        (1, "swap"),
        (2, "obstacle"),
        (2, "jump"),
        (2, "jump"),
    ]
    assert report.counts() == {
        "vertex": 0,
        "swap": 1,
        "diagonal_crossing": 0,
        "obstacle": 1,
        "corner_cutting": 0,
        "jump": 2,
        "out_of_bounds": 0,
    }
    assert report.collisions() == 1
    assert report.of_kind("jump") == tuple(v for v in report.violations if v.kind == "jump")


def test_numpy_array_trajectories_are_accepted() -> None:
    trajs = [np.array([[0, 0], [1, 0]]), np.array([[1, 0], [0, 0]], dtype=np.int32)]
    assert validate(trajs, FREE5).counts()["swap"] == 1  # type: ignore[arg-type]


def test_no_robots_is_an_empty_report() -> None:
    assert validate([], FREE5).ok


@pytest.mark.parametrize(
    ("trajs", "mask", "message"),
    [
        ([[(0, 0)], []], FREE5, "robot 1 is empty"),
        ([[(0, 0), (1,)]], FREE5, "ragged"),
        ([[(0, 0, 0)]], FREE5, r"\(x, y\) cells"),
        ([[(0.5, 0)]], FREE5, "integer"),
        ([[(0, 0)]], np.zeros(5, dtype=bool), "2-D"),
        ([[(0, 0)]], np.zeros((0, 3), dtype=bool), "non-empty"),
        ([[(0, 0)]], np.full((3, 3), 2, dtype=np.uint8), "Grid.obstacles"),
    ],
)
def test_bad_input_raises_value_error(
    trajs: list[list[Cell]], mask: npt.NDArray[np.generic], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        validate(trajs, mask)


def test_forty_robot_run_agrees_with_the_oracle() -> None:
    """A larger run (speed is measured by benchmarks, not here): the vectorised code and the loops agree."""
    rng = np.random.default_rng(0)
    n, steps, size = 40, 100, 24
    blocked = rng.random((size, size)) < 0.2
    moves = rng.integers(-1, 2, size=(n, steps, 2))
    starts = rng.integers(0, size, size=(n, 1, 2))
    trajs = np.clip(np.concatenate([starts, moves], axis=1).cumsum(axis=1), 0, size - 1)
    lists = [[(int(x), int(y)) for x, y in t] for t in trajs]
    report = validate(lists, blocked, MoveModel())
    assert report.counts()["obstacle"] > 0 and report.counts()["vertex"] > 0
    got = sorted((v.kind, v.step, v.robots) for v in report.violations)
    assert got == sorted(oracle(lists, blocked, MoveModel()))


# --- brute-force oracle -------------------------------------------------------------------------------------


def oracle(trajs: list[list[Cell]], blocked: npt.NDArray[np.bool_], model: MoveModel | None) -> list[Key]:
    """The rules written as plain loops over robots, pairs and steps, sharing nothing with mrd.validate."""
    h, w = int(blocked.shape[0]), int(blocked.shape[1])
    horizon = max(len(t) for t in trajs)
    p = [t + [t[-1]] * (horizon - len(t)) for t in trajs]
    n = len(p)

    def inside(c: Cell) -> bool:
        return 0 <= c[0] < w and 0 <= c[1] < h

    found: list[Key] = []
    for t in range(horizon):
        for i in range(n):
            if not inside(p[i][t]):
                found.append(("out_of_bounds", t, (i,)))
            elif blocked[p[i][t][1], p[i][t][0]]:
                found.append(("obstacle", t, (i,)))
        groups: dict[Cell, list[int]] = {}
        for i in range(n):
            for j in range(i + 1, n):
                if p[i][t] == p[j][t] and inside(p[i][t]):
                    groups.setdefault(p[i][t], []).extend([i, j])
        for members in groups.values():
            found.append(("vertex", t, tuple(sorted(set(members)))))
    for t in range(horizon - 1):
        for i in range(n):
            a0, a1 = p[i][t], p[i][t + 1]
            if not (inside(a0) and inside(a1)):
                continue
            ddx, ddy = a1[0] - a0[0], a1[1] - a0[1]
            is_diag = abs(ddx) == 1 and abs(ddy) == 1
            conn = 8 if model is None else model.connectivity
            if max(abs(ddx), abs(ddy)) > 1 or (is_diag and conn == 4):
                found.append(("jump", t + 1, (i,)))
            elif (
                is_diag
                and model is not None
                and not model.corner_cutting
                and (blocked[a0[1], a1[0]] or blocked[a1[1], a0[0]])
            ):
                found.append(("corner_cutting", t + 1, (i,)))
            for j in range(i + 1, n):
                b0, b1 = p[j][t], p[j][t + 1]
                if not (inside(b0) and inside(b1)):
                    continue
                if a0 != a1 and a0 == b1 and b0 == a1:
                    found.append(("swap", t + 1, (i, j)))
                b_diag = abs(b1[0] - b0[0]) == 1 and abs(b1[1] - b0[1]) == 1
                if is_diag and b_diag:
                    # Opposite diagonals of one 2x2 square: the four endpoints are its four distinct corners.
                    corners = {a0, a1, b0, b1}
                    xs_, ys_ = {c[0] for c in corners}, {c[1] for c in corners}
                    if len(corners) == 4 and len(xs_) == 2 and len(ys_) == 2:
                        found.append(("diagonal_crossing", t + 1, (i, j)))
    return found


# Diagonals first: hypothesis favours early elements, and crossings and corner cuts need diagonal moves.
STEPS: tuple[Cell, ...] = ((1, 1), (-1, -1), (1, -1), (-1, 1), (1, 0), (0, 1), (-1, 0), (0, -1), (0, 0))


@st.composite
def runs(draw: st.DrawFn) -> Run:
    # Small crowded maps, sparse obstacles: collisions of every kind must be common, not a rarity.
    w, h = draw(st.integers(2, 4)), draw(st.integers(2, 4))
    cells = draw(st.lists(st.integers(0, 3), min_size=w * h, max_size=w * h))
    blocked = (np.array(cells) == 0).reshape(h, w)
    n = draw(st.integers(2, 6))
    trajs: list[list[Cell]] = []
    for _ in range(n):
        length = draw(st.integers(1, 10))
        cell = (draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1)))
        traj = [cell]
        for _ in range(length - 1):
            if draw(st.integers(0, 9)) == 0:  # occasional jump, possibly off the map
                cell = (draw(st.integers(-1, w)), draw(st.integers(-1, h)))
            else:
                ddx, ddy = draw(st.sampled_from(STEPS))  # walks stay on the map; only jumps leave it
                cell = (min(max(cell[0] + ddx, 0), w - 1), min(max(cell[1] + ddy, 0), h - 1))
            traj.append(cell)
        trajs.append(traj)
    model = draw(
        st.one_of(
            st.none(),
            st.builds(MoveModel, corner_cutting=st.booleans(), connectivity=st.sampled_from([4, 8])),
        )
    )
    return trajs, blocked, model


@settings(max_examples=400, deadline=None)
@given(runs())
def test_agrees_with_brute_force_oracle(run: Run) -> None:
    trajs, blocked, model = run
    report = validate(trajs, blocked, model)
    expected = oracle(trajs, blocked, model)
    got = [(v.kind, v.step, v.robots) for v in report.violations]
    assert Counter(got) == Counter(expected)  # same violations, each exactly once
    assert report.counts() == {k: sum(1 for e in expected if e[0] == k) for k in VIOLATION_KINDS}
    assert list(report.violations) == sorted(report.violations, key=Violation.sort_key)


def test_agrees_with_oracle_on_seeded_crowded_runs_covering_every_kind() -> None:
    """Uniform random runs (no hypothesis bias towards small cases) that must hit every kind at least once."""
    rng = np.random.default_rng(7)
    seen: Counter[str] = Counter()
    models = [None, MoveModel(), MoveModel(corner_cutting=True), MoveModel(connectivity=4)]
    for k in range(300):
        w, h = int(rng.integers(2, 5)), int(rng.integers(2, 5))
        blocked = rng.random((h, w)) < 0.2
        trajs: list[list[Cell]] = []
        for _ in range(int(rng.integers(2, 7))):
            cell = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            traj = [cell]
            for _ in range(int(rng.integers(0, 12))):
                if rng.random() < 0.05:
                    cell = (int(rng.integers(-1, w + 1)), int(rng.integers(-1, h + 1)))
                else:
                    ddx, ddy = STEPS[int(rng.integers(0, len(STEPS)))]
                    cell = (min(max(cell[0] + ddx, 0), w - 1), min(max(cell[1] + ddy, 0), h - 1))
                traj.append(cell)
            trajs.append(traj)
        model = models[k % len(models)]
        report = validate(trajs, blocked, model)
        assert Counter((v.kind, v.step, v.robots) for v in report.violations) == Counter(
            oracle(trajs, blocked, model)
        )
        seen.update(kind for kind, n in report.counts().items() if n)
    assert set(seen) == set(VIOLATION_KINDS), seen
