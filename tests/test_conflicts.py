"""Conflict types on hand-made cell configurations (section 3.1), and the AUV templates' cells."""

from __future__ import annotations

from mrd.auv import PAPER_READING
from mrd.conflicts import adjacent, classify, crossing
from mrd.grid import Cell


def test_cst1_both_diagonal_into_one_cell() -> None:
    assert classify((3, 3), (4, 4), (5, 3), (4, 4)) == "CST1"


def test_cst2_higher_enters_lower_cell_lower_goes_elsewhere() -> None:
    assert classify((5, 8), (5, 7), (5, 7), (6, 7)) == "CST2"


def test_cst3_lower_enters_higher_cell_including_swap() -> None:
    assert classify((5, 8), (5, 7), (5, 7), (5, 8)) == "CST3"  # head-on swap is CST3, not CST2
    assert classify((5, 8), (6, 8), (5, 6), (5, 7)) is not None
    assert classify((5, 8), (6, 7), (4, 7), (5, 8)) == "CST3"


def test_cst4_adjacent_same_next() -> None:
    assert classify((5, 3), (5, 4), (6, 3), (5, 4)) == "CST4"


def test_cst5_same_next_not_adjacent_not_cst1() -> None:
    assert classify((5, 8), (5, 7), (4, 6), (5, 7)) == "CST5"
    assert classify((5, 8), (5, 7), (5, 6), (5, 7)) == "CST5"  # head-on two cells apart


def test_crowding_and_none() -> None:
    assert classify((0, 2), (1, 2), (1, 4), (1, 3)) == "crowding"  # the worked example, step 0
    assert classify((0, 0), (1, 0), (5, 5), (6, 6)) is None


def test_adjacent_and_crossing() -> None:
    assert adjacent((1, 1), (2, 2)) and not adjacent((1, 1), (1, 1)) and not adjacent((0, 0), (2, 0))
    assert crossing((5, 5), (6, 6), (6, 5), (5, 6))
    assert not crossing((5, 5), (6, 6), (6, 6), (5, 5))  # a swap, not a crossing
    assert not crossing((0, 0), (1, 1), (1, 0), (2, 1))  # parallel diagonals


def test_auv_templates_hand_computed() -> None:
    t = PAPER_READING
    # R at (5, 5) heading north (0), next (5, 4)
    assert set(t.auvt1.cells((5, 5), (5, 4), 0)) == {(5, 5), (5, 4), (4, 4), (6, 4)}
    assert set(t.auvt2.cells((5, 5), (5, 4), 0)) == {(5, 4), (5, 3), (4, 3), (6, 3)}
    # heading northeast (1), next (6, 4): in front of (6, 4) are (7, 3), (6, 3) (N) and (7, 4) (E)
    assert set(t.auvt3.cells((5, 5), (6, 4), 1)) == {(6, 4), (7, 3), (6, 3), (7, 4)}
    # a robot that does not move: the "next" anchor is its own cell
    assert set(t.auvt2.cells((5, 5), (5, 5), 4)) == {(5, 5), (5, 6), (4, 6), (6, 6)}
    for tpl in (t.auvt1, t.auvt2, t.auvt3):
        assert all(len(o) <= 11 for o in tpl.offsets)


def test_new_cells_counts_only_cells_that_were_not_auvs_yet() -> None:
    """Independent count: a conflict's new cells are its cells minus those that earlier conflicts of the
    same step already gave the same target (AUVs are cleared between steps)."""
    from mrd.scenario_files import list_scenarios, load_scenario
    from mrd.simulate import run

    total = partial = 0
    for name in list_scenarios("paper/cst3-*") + list_scenarios("paper/crowding-*"):
        for s in run(load_scenario(name), "mrdstar").steps:
            earlier: dict[int, set[tuple[int, int]]] = {}
            for c in s.conflicts:
                seen = earlier.setdefault(c.target, set())
                assert c.new_cells == len(set(c.cells) - seen), (name, c)
                seen |= set(c.cells)
                total += 1
                partial += c.new_cells < len(c.cells)
    assert total and partial  # both kinds occur


def test_collides_is_whether_step_collisions_finds_a_pair() -> None:
    """The guard's screen against the one-step rule itself, on dense random steps in a small box (every
    kind of collision, and collision-free steps, occur often)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from mrd.conflicts import collides
    from mrd.validate import step_collisions

    cell = st.tuples(st.integers(0, 3), st.integers(0, 3))
    step = st.tuples(st.integers(-1, 1), st.integers(-1, 1))
    moves = st.lists(st.tuples(cell, step), max_size=10).map(
        lambda ms: [(c, (c[0] + d[0], c[1] + d[1])) for c, d in ms]
    )

    @settings(max_examples=3000, deadline=None, derandomize=True)
    @given(moves)
    def check(ms: list[tuple[tuple[int, int], tuple[int, int]]]) -> None:
        assert collides(ms) == bool(step_collisions(ms))

    check()


def _classify_chain(hi_c: Cell, hi_n: Cell, lo_c: Cell, lo_n: Cell) -> str | None:
    """Fig. 40's else-if chain (lines 36-43), literally: the oracle of the unrolled ``classify``."""
    from mrd.conflicts import crowding, cst1, cst2, cst3, cst4, cst5

    for name, rule in (("CST1", cst1), ("CST2", cst2), ("CST3", cst3), ("CST4", cst4), ("CST5", cst5),
                       ("crowding", crowding)):  # fmt: skip
        if rule(hi_c, hi_n, lo_c, lo_n):
            return name
    return None


def test_classify_is_the_chain_on_every_configuration_of_a_box() -> None:
    """Every pair of current cells in a 4x4 box, every pair of next cells one move away or a wait:
    all the types, equal cells and far pairs occur."""
    box = [(x, y) for x in range(4) for y in range(4)]
    steps = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]
    seen = set()
    for hi_c in box:
        for lo_c in box:
            for a in steps:
                hi_n = (hi_c[0] + a[0], hi_c[1] + a[1])
                for b in steps:
                    lo_n = (lo_c[0] + b[0], lo_c[1] + b[1])
                    kind = classify(hi_c, hi_n, lo_c, lo_n)
                    assert kind == _classify_chain(hi_c, hi_n, lo_c, lo_n), (hi_c, hi_n, lo_c, lo_n)
                    seen.add(kind)
    assert seen == {"CST1", "CST2", "CST3", "CST4", "CST5", "crowding", None}
