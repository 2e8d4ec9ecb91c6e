"""A folder of other solvers' plans as a ``mrd batch`` source (issue 23, item 2): one run per plan file.

The plans are written by ``tests/test_replay.py``'s ``write_result_txt`` (LaCAM's format, written without
mrd's writer) from hand-made paths and from pymapf's LaCAM at 4-connectivity; expected costs are counted
by hand or taken from the solver, never from mrd.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

from mrd.batch.plan import plan_runs
from mrd.batch.results import ERROR, OK, load_results
from mrd.batch.runner import run_batch
from mrd.batch.spec import SpecError, load_spec
from tests import cli_server
from tests.test_replay import MAP, RANDOM_MAP, RANDOM_SCEN, lacam_solve, scen_text, write_result_txt

CLI = [sys.executable, "-c", "from mrd.cli import main; main()"]
Cell = tuple[int, int]
__all__ = ["lacam_solve"]  # the module-scoped fixture, shared with tests/test_replay.py

# A: (0,0) -> (4,0) along the top; B: (4,2) -> (0,2) along row 2 (the map of tests/test_replay.py)
A = [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]
B = [(4, 2), (3, 2), (2, 2), (1, 2), (0, 2)]


def mrd(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return cli_server.run(list(args), cwd=cwd, timeout=600)  # the warm test CLI (tests/cli_server.py)


def spec_file(folder: Path, body: str) -> Path:
    p = folder / "spec.toml"
    p.write_text(textwrap.dedent(body))
    return p


@pytest.fixture
def hand(tmp_path: Path) -> Path:
    (tmp_path / "hand.map").write_text(MAP)
    (tmp_path / "hand.scen").write_text(scen_text([((0, 0), (4, 0)), ((4, 2), (0, 2))]))
    plans = tmp_path / "plans"
    plans.mkdir()
    # straight: SoC 4 + 4 = 8, makespan 4; B waits twice first: SoC 4 + 6 = 10, makespan 6
    write_result_txt(plans / "straight.txt", [A, B], {"agents": 2, "solver": "LaCAM", "soc": 8})
    write_result_txt(plans / "waits.txt", [A, [B[0], B[0], *B]], {"agents": 2, "solver": "PIBT"})
    # a jump from (1,0) to (3,0): the plan cannot run
    write_result_txt(plans / "jump.txt", [[(0, 0), (1, 0), (3, 0), (4, 0)], B], {"agents": 2})
    (plans / "garbage.txt").write_text("this is not a plan\n")
    return tmp_path


def test_each_plan_file_is_one_run_and_a_bad_file_one_error_row(hand: Path) -> None:
    spec = spec_file(hand, '[[scenarios]]\nplans = "plans/"\nmap = "hand.map"\nscen = "hand.scen"\n')
    report = run_batch(load_spec(spec), hand / "out", workers=1)
    rows = {Path(str(r["source"])).name: r for r in report.results.to_dict("records")}
    res = load_results(hand / "out")
    assert len(res) == 4 and report.exit_code == 1
    by_planner = {str(r["planner"]): r for r in res.to_dict("records") if r["status"] == OK}
    assert set(by_planner) == {"replay-LaCAM", "replay-PIBT"}, rows
    straight, waits = by_planner["replay-LaCAM"], by_planner["replay-PIBT"]
    assert (straight["sum_of_costs"], straight["makespan"], straight["collisions"]) == (8, 4, 0)
    assert (waits["sum_of_costs"], waits["makespan"], waits["collisions"]) == (10, 6, 0)
    assert straight["connectivity"] == 4 and straight["robots"] == 2 and bool(straight["success"])
    assert straight["scenario"] == waits["scenario"] == "hand-2"  # the scen's scenario, as mrd run names it
    assert (hand / "out" / str(straight["rrd"])).is_file()
    errors = sorted(str(r["error"]) for r in res.to_dict("records") if r["status"] == ERROR)
    assert len(errors) == 2
    assert "jump.txt: agent 0, step 1: a jump from (1,0) to (3,0)" in errors[1], errors
    assert "garbage.txt" in errors[0] and "Traceback" not in "".join(errors), errors
    failed = res[res["status"] == ERROR]
    assert failed["traceback"].isna().all() and set(failed["scenario"]) == {"garbage", "jump"}


def test_a_plans_source_runs_beside_planners_and_keeps_its_ids(hand: Path) -> None:
    spec = spec_file(
        hand,
        """
        planners = ["naive"]
        connectivity = 4
        scenarios = [
          {map = "hand.map", scen = "hand.scen", agents = 2},
          {plans = "plans/s*.txt", map = "hand.map", scen = "hand.scen"},
        ]
        """,
    )
    plan = plan_runs(load_spec(spec), hand / "out")
    assert sorted(t.planner for t in plan.tasks) == ["naive", "replay-LaCAM"]
    again = plan_runs(load_spec(spec), hand / "out")
    assert [t.run_id for t in plan.tasks] == [t.run_id for t in again.tasks]
    # the same plan twice (another file, same contents) is one run; another plan for the scen is another
    (hand / "plans" / "same.txt").write_bytes((hand / "plans" / "straight.txt").read_bytes())
    assert plan_runs(load_spec(spec), hand / "out").duplicates == 1


@pytest.mark.parametrize(
    ("entry", "key", "message"),
    [
        ('{plans = "nothing/*.txt", map = "hand.map"}', "scenarios[0].plans", "no plan file matches"),
        ('{plans = "missing/", map = "hand.map"}', "scenarios[0].plans", "no such plan file or folder"),
        ('{plans = "plans/"}', "scenarios[0]", "needs map"),
        ('{plans = "plans/", map = "nope.map"}', "scenarios[0].map", "no such file"),
        ('{plans = "plans/", map = "hand.map", agents = 3}', "scenarios[0].agents", "does not go with"),
        ('{plans = "plans/", map = "hand.map", format = "xml"}', "scenarios[0].format", "must be one of"),
    ],
)
def test_plans_source_errors_are_one_line(hand: Path, entry: str, key: str, message: str) -> None:
    spec = spec_file(hand, f"scenarios = [{entry}]\n")
    with pytest.raises(SpecError) as info:
        load_spec(spec)
    assert str(info.value).startswith(f"{spec}: {key}: ") and message in str(info.value), str(info.value)
    out = mrd("batch", str(spec), "-o", "out", cwd=hand)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and out.stderr.startswith("error: ")
    assert not (hand / "out").exists()


def test_planners_stay_required_beside_other_sources(hand: Path) -> None:
    spec = spec_file(hand, 'scenarios = ["paper/demo", {plans = "plans/", map = "hand.map"}]\n')
    with pytest.raises(SpecError, match="planners: missing"):
        load_spec(spec)


# ---- acceptance: LaCAM's plan beside mrdstar's run, on the same MovingAI scen ----------------------------
def test_lacam_plans_compare_with_mrdstar_in_analyze(
    tmp_path: Path, lacam_solve: tuple[list[list[Cell]], int, int]
) -> None:
    paths, soc, makespan = lacam_solve
    (tmp_path / "plans").mkdir()
    fields = {"agents": 20, "map_file": RANDOM_MAP.name, "solver": "LaCAM", "soc": soc, "makespan": makespan}
    write_result_txt(tmp_path / "plans" / "result.txt", paths, fields)
    spec = spec_file(
        tmp_path,
        f"""
        planners = ["mrdstar"]
        connectivity = 4
        detail = "summary"
        scenarios = [
          {{map = "{RANDOM_MAP}", scen = "{RANDOM_SCEN}", agents = 20}},
          {{plans = "plans", map = "{RANDOM_MAP}", scen = "{RANDOM_SCEN}"}},
        ]
        """,
    )
    out = mrd("batch", str(spec), "-o", "out", "-j", "2", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    res = load_results(tmp_path / "out")
    rows = {str(r["planner"]): r for r in res.to_dict("records")}
    assert set(rows) == {"mrdstar", "replay-LaCAM"}
    lacam = rows["replay-LaCAM"]
    assert (lacam["sum_of_costs"], lacam["makespan"], lacam["collisions"]) == (soc, makespan, 0)
    assert lacam["scenario"] == rows["mrdstar"]["scenario"] == "random-32-32-10-random-1-20"
    analyzed = mrd("analyze", "out/runs", "--format", "json", cwd=tmp_path)
    assert analyzed.returncode == 0, analyzed.stderr
    runs: list[dict[str, Any]] = json.loads(analyzed.stdout)["runs"]
    by = {r["planner"]: r for r in runs}
    assert set(by) == {"mrdstar", "replay-LaCAM"}
    assert (by["replay-LaCAM"]["sum_of_costs"], by["replay-LaCAM"]["makespan"]) == (soc, makespan)
    assert by["mrdstar"]["scenario"] == by["replay-LaCAM"]["scenario"]
