"""The numpy run metrics and revisit detector against the plain pandas versions they replaced
(``tests/reference_metrics.py``): the same table, bit for bit, on every paper and deadlock scene with two
planners (one run at a time, as ``mrd batch`` calls them, and all runs at once, as ``mrd analyze`` does),
on hand-made edge cases, and on random tables (hypothesis)."""

from __future__ import annotations

from typing import Any

import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mrd.analysis import deadlocks as dl
from mrd.analysis import metrics as m
from mrd.analysis import names as n
from mrd.analysis import per_run
from mrd.analysis.from_events import RunCollector
from mrd.analysis.load import Loaded
from mrd.analysis.report import Options, analyze, concat, run_table
from mrd.recorders.base import NullRecorder, record_run

from mrd.scenario_files import list_scenarios, load_scenario
from mrd.simulate import iter_run
from tests.reference_metrics import add_planner_reference, revisits_reference, run_metrics_reference


@pytest.fixture(scope="module")
def corpus() -> list[Loaded]:
    out = []
    for name in list_scenarios():
        if not name.startswith(("paper/", "deadlock/")):
            continue
        sc = load_scenario(name)
        for planner in ("mrdstar", "naive"):
            c = RunCollector()
            record_run(c.observe(iter_run(sc, planner)), NullRecorder())
            out.append(c.tables(f"{name}-{planner}", sc.connectivity, ""))
    return out


def _inputs(lo: Loaded) -> dict[str, Any]:
    o = Options()
    robot_table = m.robot_metrics(lo.steps, lo.robots, runs=lo.runs, conflicts=lo.conflicts)
    dead = dl.detect(lo.steps, lo.robots, k=o.k, maps=lo.maps, runs=lo.runs)
    viol = m.violations(lo.steps, lo.maps, lo.runs)
    return {
        "robot_table": robot_table,
        "steps": lo.steps,
        "runs": lo.runs,
        "conflicts": lo.conflicts,
        "escapes": lo.escapes,
        "deadlocks": dead,
        "viol": viol,
    }


def _same(kw: dict[str, Any]) -> None:
    pd.testing.assert_frame_equal(per_run.run_metrics(**kw), run_metrics_reference(**kw), check_exact=True)


def test_run_metrics_equal_the_group_by_version_run_by_run_and_all_at_once(corpus: list[Loaded]) -> None:
    assert len(corpus) > 100
    for lo in corpus:
        _same(_inputs(lo))
    everything = concat([analyze(lo, solo=False) for lo in corpus]).loaded
    kw = _inputs(everything)
    assert kw["deadlocks"][n.RESOLVED].any() and (~kw["deadlocks"][n.RESOLVED]).any()
    assert kw["viol"][n.KIND].nunique() >= 2 and not kw["escapes"].empty
    _same(kw)


def test_the_batch_row_path_equals_the_full_analysis(corpus: list[Loaded]) -> None:
    for lo in corpus[::5]:
        pd.testing.assert_frame_equal(run_table(lo), analyze(lo, solo=False).run_table, check_exact=True)


def test_run_metrics_edge_cases_equal_the_group_by_version(corpus: list[Loaded]) -> None:
    kw = _inputs(corpus[0])
    run = kw["runs"][n.RUN].iat[0]
    odd = pd.DataFrame({n.RUN: [run, run, "elsewhere"], n.TYPE: ["CST2", "novel-rule", "CST1"]})
    _same({**kw, "conflicts": odd})  # a kind outside CONFLICT_KINDS, and a run not in the robot table
    _same({**kw, "conflicts": odd.iloc[:0], "escapes": None, "deadlocks": None})
    _same({**kw, "viol": None})  # no validator verdict: success unknown
    _same({**kw, "runs": None})
    _same({**kw, "runs": pd.concat([kw["runs"], kw["runs"]])})  # duplicated run rows go through the merge


@st.composite
def _tables(draw: st.DrawFn) -> dict[str, Any]:
    """Random robot, steps, conflict, violation, escape and deadlock tables over a few runs."""
    runs = [f"r{i}" for i in range(draw(st.integers(1, 4)))]
    robot_rows, step_rows = [], []
    for run in runs:
        for robot in range(draw(st.integers(1, 4))):
            reached = draw(st.booleans())
            arrival = draw(st.integers(0, 9)) if reached or draw(st.booleans()) else None
            length = draw(st.floats(0, 50, allow_nan=False)) + draw(st.integers(0, 3)) * 2**0.5
            robot_rows.append((run, robot, reached, arrival, length))
        for t in range(draw(st.integers(0, 6))):
            step_rows.append((run, t))
    robot_table = pd.DataFrame(robot_rows, columns=[n.RUN, n.ROBOT, n.REACHED, n.ARRIVAL_STEP, n.LENGTH])
    robot_table[n.ARRIVAL_STEP] = robot_table[n.ARRIVAL_STEP].astype("Int64")
    pick = st.sampled_from([*runs, "stray"])
    kinds = ["CST1", "CST3", "crowding", "new-kind"]
    conflicts = pd.DataFrame(
        draw(st.lists(st.tuples(pick, st.sampled_from(kinds)), max_size=8)), columns=[n.RUN, n.TYPE]
    )
    viol = pd.DataFrame(
        draw(st.lists(st.tuples(pick, st.sampled_from(["vertex", "swap", "obstacle", "jump"])), max_size=6)),
        columns=[n.RUN, n.KIND],
    )
    escapes = pd.DataFrame(
        draw(st.lists(st.tuples(pick, st.sampled_from(["start", "done", "replan"])), max_size=5)),
        columns=[n.RUN, n.ACTION],
    )
    deadlocks = pd.DataFrame(
        draw(st.lists(st.tuples(pick, st.sampled_from([n.STALL, n.LIVELOCK, n.REVISIT]), st.booleans()))),
        columns=[n.RUN, n.KIND, n.RESOLVED],
    )
    info = pd.DataFrame({n.RUN: runs, n.SCENARIO: [f"paper/cst{i}-n" for i in range(len(runs))]})
    return {
        "robot_table": robot_table,
        "steps": pd.DataFrame(step_rows, columns=[n.RUN, n.STEP]),
        "runs": info if draw(st.booleans()) else None,
        "conflicts": conflicts,
        "escapes": escapes,
        "deadlocks": deadlocks,
        "viol": viol if draw(st.booleans()) else None,
    }


@settings(max_examples=150, deadline=None)
@given(_tables())
def test_run_metrics_on_random_tables_equal_the_group_by_version(kw: dict[str, Any]) -> None:
    _same(kw)


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.lists(st.tuples(st.integers(-2, 3), st.integers(0, 3)), min_size=1, max_size=25),
        min_size=1,
        max_size=4,
    ),
    st.integers(2, 4),
)
def test_revisits_on_random_walks_equal_the_group_by_version(
    walks: list[list[tuple[int, int]]], min_visits: int
) -> None:
    rows = [
        (f"run{i % 2}", i // 2, t, x, y) for i, walk in enumerate(walks) for t, (x, y) in enumerate(walk)
    ]
    steps = pd.DataFrame(rows[::-1], columns=[n.RUN, n.ROBOT, n.STEP, n.X, n.Y])  # unsorted on purpose
    got = dl.revisits(steps, min_visits)
    pd.testing.assert_frame_equal(got, revisits_reference(steps, min_visits), check_exact=True)


def test_revisits_on_the_scenes_equal_the_group_by_version(corpus: list[Loaded]) -> None:
    found = 0
    for lo in corpus:
        for k in (2, 3):
            got = dl.revisits(lo.steps, k)
            pd.testing.assert_frame_equal(got, revisits_reference(lo.steps, k), check_exact=True)
            found += len(got)
    assert found > 0


PLANNER_COLUMNS = [n.REPLANS, n.EXPANSIONS, n.REPLAN_US]


@pytest.mark.parametrize(
    ("expansions", "robot", "replan_us"),
    [
        ("int64", "int64", "float64"),
        ("Int64", "int64", "float64"),
        ("float64", "int32", None),
        ("Int64", "int32", "Float64"),
        ("float64", "int64", "Float64"),
    ],
)
def test_planner_sums_match_the_grouped_reference(expansions: str, robot: str, replan_us: str | None) -> None:
    """Hand-made planner tables in other dtypes (once a second, grouped code path in production, now read
    in the recorded dtypes): replans, expansions and replan time per robot as the pandas group-by has them;
    rows of robots outside the table are ignored, robots without rows get 0, 0, NaN."""
    out = pd.DataFrame({n.RUN: ["a", "a", "b", "b"], n.ROBOT: [0, 1, 0, 1]})
    planner = pd.DataFrame({
        n.RUN: ["b", "a", "a", "b", "a", "c", "b"],
        n.ROBOT: pd.array([0, 1, 1, 0, 1, 0, 0], dtype=robot),
        n.EXPANSIONS: pd.array([3, 0, 7, 0 if expansions == "int64" else None, 2, 9, 4], dtype=expansions),
    })  # fmt: skip
    if replan_us is not None:
        planner[n.REPLAN_US] = pd.array([1.5, None, 2.25, 4.0, None, 8.0, 0.5], dtype=replan_us)
    got = m._add_planner(out.copy(), planner)
    want = add_planner_reference(out.copy(), planner)
    for col in PLANNER_COLUMNS:
        g = got[col].astype("float64").to_numpy(na_value=float("nan"))
        w = want[col].astype("float64").to_numpy(na_value=float("nan"))
        assert g.tolist() == pytest.approx(w.tolist(), nan_ok=True), (col, g, w)
    assert got[n.EXPANSIONS].tolist() == [0, 9, 7, 0] and got[n.REPLANS].tolist() == [0, 2, 2, 0]
