"""The pymapf peer planners (docs/peers.md), judged by mrd's own validator, not by pymapf's.

Tests that solve need the optional extra (CI installs ``.[dev,peers]``) and are skipped without it; the
missing-extra message and the lazy registration are tested either way.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from dataclasses import replace
from itertools import pairwise
from pathlib import Path
from typing import Any

import pytest

from mrd.errors import MrdError
from mrd.events import ROBOT_ACTIONS
from mrd.moves import direction_of
from mrd.scenario import Scenario
from mrd.scenario_files import load_scenario, movingai_scenario, parse_scenario
from mrd.simulate import PLANNERS, RunResult, run
from mrd.validate import validate
from tests.oracle import dijkstra_cost

PEERS = ("pymapf-pibt", "pymapf-pp", "pymapf-lacam")
BENCH = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
RANDOM_MAP = BENCH / "maps" / "random-32-32-10.map"
RANDOM_SCEN = BENCH / "scen" / "random-32-32-10-random-1.scen"

needs_pymapf = pytest.mark.skipif(
    importlib.util.find_spec("pymapf") is None, reason="needs the optional extra: pip install 'mrd[peers]'"
)
needs_bench = pytest.mark.skipif(not RANDOM_SCEN.is_file(), reason=f"MovingAI benchmarks not at {BENCH}")


def ascii_scenario(rows: list[str], robots: list[tuple[list[int], list[int]]], **settings: Any) -> Scenario:
    data: dict[str, Any] = {
        "name": "peer-test",
        "map": {"rows": rows},
        "robots": [{"start": s, "goal": g} for s, g in robots],
        **settings,
    }
    return parse_scenario(data, "<test>")


def scene(name: str) -> Scenario:
    if name.startswith("movingai-"):
        if not RANDOM_SCEN.is_file():
            pytest.skip(f"MovingAI benchmarks not at {BENCH}")
        return movingai_scenario(RANDOM_MAP, RANDOM_SCEN, int(name.split("-")[1]))
    if name.endswith("+4conn"):
        return replace(load_scenario(name.removesuffix("+4conn")), connectivity=4)
    if name.endswith("+octile"):
        return replace(load_scenario(name.removesuffix("+octile")), cost="octile")
    return load_scenario(name)


def violations(result: RunResult, sc: Scenario) -> dict[str, int]:
    return validate(result.trajectories, sc.obstacles(), sc.model).counts()


# ---- registration, without pymapf ------------------------------------------------------------------------
def test_peer_names_are_registered() -> None:
    assert set(PEERS) <= set(PLANNERS)


def test_mrd_imports_without_pymapf_and_names_the_extra() -> None:
    """With pymapf blocked, mrd and its CLI import, nothing imports mrd.peers, and building a peer fails
    with the one-line message."""
    code = (
        "import sys; sys.modules['pymapf'] = None\n"
        "import mrd.simulate, mrd.cli\n"
        "assert 'mrd.peers' not in sys.modules, 'mrd.peers imported eagerly'\n"
        "from mrd.errors import MrdError\n"
        "from mrd.scenario_files import load_scenario\n"
        "try:\n"
        "    mrd.simulate.run(load_scenario('paper/cst3-n'), 'pymapf-lacam')\n"
        "except MrdError as e:\n"
        "    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "planner pymapf-lacam needs the optional extra: pip install 'mrd[peers]'"


def test_missing_extra_is_an_mrd_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pymapf", None)
    with pytest.raises(
        MrdError, match=r"^planner pymapf-pibt needs the optional extra: pip install 'mrd\[peers\]'$"
    ):
        run(load_scenario("paper/cst3-n"), "pymapf-pibt")


# ---- runs judged by our validator ------------------------------------------------------------------------
SCENES = (
    "paper/worked-example",
    "paper/cst3-n",
    "paper/crowding-fig38",
    "paper/three-robots-choke",
    "paper/five-robots-one-cell",
    "paper/crowding-fig38+4conn",
    "paper/three-robots-choke+octile",
    "movingai-10",
)


@needs_pymapf
@pytest.mark.parametrize("planner", PEERS)
@pytest.mark.parametrize("name", SCENES)
def test_peer_runs_are_valid_moves_and_reach_the_goals(name: str, planner: str) -> None:
    sc = scene(name)
    result = run(sc, planner)
    counts = violations(result, sc)
    print(f"{name} {planner}: {result.end.status} after {result.end.steps} steps, {counts}")
    for kind in ("jump", "obstacle", "out_of_bounds", "corner_cutting"):
        assert counts[kind] == 0, (kind, counts)
    # pymapf checks vertex and swap conflicts itself; diagonal crossings it does not know (see below)
    assert counts["vertex"] == 0 and counts["swap"] == 0, counts
    assert result.end.status == "solved", result.end
    assert all(result.end.reached) and result.end.final_positions == result.start.goals
    if name.endswith("+4conn"):
        assert all(max(abs(b[0] - a[0]), abs(b[1] - a[1])) <= 1 and (a[0] == b[0] or a[1] == b[1])
                   for t in result.trajectories for a, b in pairwise(t))  # fmt: skip


POCKET = [".....", "@@.@@"]
"""A corridor with a pocket: the robot whose goal is (2, 0) has to make way for the other one."""


@needs_pymapf
@pytest.mark.parametrize("planner", PEERS)
@pytest.mark.parametrize("name", ["paper/five-robots-one-cell", "leaves-its-goal", "starts-on-its-goal"])
def test_replay_is_exactly_pymapfs_plan(name: str, planner: str) -> None:
    """The run is pymapf's plan, padded on the goal, and it ends when the last robot parks. A robot that
    reaches its goal and must leave it again (pymapf's plans allow that) is not at_goal until it parks."""
    from mrd.peers import PymapfPlanner

    if name == "leaves-its-goal":
        sc = ascii_scenario(POCKET, [([0, 0], [4, 0]), ([1, 0], [2, 0])])
    elif name == "starts-on-its-goal":
        sc = ascii_scenario(POCKET, [([0, 0], [4, 0]), ([2, 0], [2, 0])])
    else:
        sc = scene(name)
    info = PymapfPlanner(sc, planner).solve_info
    assert info.status == "solved" and info.pymapf_valid
    result = run(sc, planner)
    assert result.end.steps == info.makespan
    for traj, path in zip(result.trajectories, info.paths, strict=True):
        assert tuple(traj) == path + (path[-1],) * (len(traj) - len(path))
    soc = sum(len(p) - 1 for p in info.paths)
    assert soc == info.sum_of_costs
    assert validate(result.trajectories, sc.obstacles(), sc.model).collisions() == 0
    if name != "paper/five-robots-one-cell":
        assert result.trajectories[1][2] == (2, 1)  # out of the way, in the pocket
        assert [rs.action for rs in result.steps[1].robots] == ["move", "move"]


@needs_pymapf
@pytest.mark.parametrize("planner", PEERS)
@pytest.mark.parametrize("name", ["paper/three-robots-choke", "starts-on-its-goal"])
def test_step_records_have_the_shape_recorders_expect(name: str, planner: str) -> None:
    if name == "starts-on-its-goal":
        sc = ascii_scenario(POCKET, [([0, 0], [4, 0]), ([2, 0], [2, 0])])
    else:
        sc = scene(name)
    result = run(sc, planner, capture_fields=True)
    actions = {rs.action for rec in result.steps for rs in rec.robots}
    assert "move" in actions and (name != "starts-on-its-goal" or "wait" in actions)
    n = len(sc.robots)
    before = list(result.start.starts)
    headings: list[int | None] = [None] * n
    for t, rec in enumerate(result.steps):
        assert rec.step == t and rec.conflicts == ()
        assert [rs.robot for rs in rec.robots] == list(range(n))
        for rs in rec.robots:
            i = rs.robot
            assert rs.position == before[i]
            assert rs.action in ROBOT_ACTIONS and rs.action != "stopped"
            assert (rs.action == "move") == (rs.next_position != rs.position)
            assert rs.wait_reason == ("planned_wait" if rs.action == "wait" else "")
            assert 0 <= rs.heading <= 7 and (headings[i] is None or rs.heading == headings[i])
            assert rs.planned_path[0] == rs.position
            assert all(max(abs(b[0] - a[0]), abs(b[1] - a[1])) == 1 for a, b in pairwise(rs.planned_path))
            if rs.action == "move":
                assert rs.planned_path[1] == rs.next_position
            assert all(type(v) is int for c in (rs.position, rs.next_position, *rs.planned_path) for v in c)
            assert rs.keys is None and rs.auvs == () and rs.discovered == ()
            assert rs.g_field is None and rs.rhs_field is None and rs.replan_us == 0.0
            if rs.next_position != rs.position:
                dx, dy = rs.next_position[0] - rs.position[0], rs.next_position[1] - rs.position[1]
                headings[i] = direction_of(dx, dy)
            before[i] = rs.next_position
    assert tuple(before) == result.end.final_positions


@needs_pymapf
def test_pymapf_misses_diagonal_crossings_that_our_validator_finds() -> None:
    """A known difference (docs/peers.md): pymapf's conflict check knows vertex and swap conflicts only."""
    from mrd.peers import PymapfPlanner

    sc = scene("paper/cst2-s")
    info = PymapfPlanner(sc, "pymapf-pibt").solve_info
    assert info.pymapf_valid is True
    report = validate(run(sc, "pymapf-pibt").trajectories, sc.obstacles(), sc.model)
    assert [v.kind for v in report.violations] == ["diagonal_crossing"]


# ---- what pymapf is given ----------------------------------------------------------------------------
@needs_pymapf
@needs_bench
def test_prioritized_planning_gets_an_admissible_heuristic() -> None:
    """Alone on the map, every PP path is as short as the Dijkstra oracle's (pymapf's default, Manhattan,
    makes 10 of these 40 longer)."""
    from mrd.peers import PymapfPlanner

    sc = movingai_scenario(RANDOM_MAP, RANDOM_SCEN, 40)
    assert PymapfPlanner(replace(sc, robots=sc.robots[:1]), "pymapf-pp").solve_info.heuristic == "chebyshev"
    longer = []
    for spec in sc.robots:
        info = PymapfPlanner(replace(sc, robots=(spec,)), "pymapf-pp").solve_info
        best = dijkstra_cost(sc.obstacles(), spec.start, spec.goal, "unit", corner_cutting=False)
        if info.makespan != best:
            longer.append((spec.id, info.makespan, best))
    assert longer == []


@needs_pymapf
@pytest.mark.parametrize("planner", PEERS)
def test_hidden_obstacles_are_known_to_the_peers_from_the_start(planner: str) -> None:
    sc = ascii_scenario(
        [".......", "...?...", "...?...", "...?...", "......."],
        [([0, 2], [6, 2])],
        corner_cutting=False,
    )
    result = run(sc, planner)
    assert result.end.status == "solved"
    assert validate(result.trajectories, sc.obstacles(), sc.model).ok
    assert result.end.steps == dijkstra_cost(sc.obstacles(), (0, 2), (6, 2), "unit", corner_cutting=False)
    assert all(rs.discovered == () for rec in result.steps for rs in rec.robots)


@needs_pymapf
def test_pymapf_itself_never_cuts_corners() -> None:
    import pymapf

    assert pymapf.GridMap([[0, 1], [1, 0]]).neighbors((0, 0), allow_diagonals=True) == []
    assert pymapf.GridMap([[0, 0], [1, 0]]).neighbors((0, 0), allow_diagonals=True) == [(0, 1)]


@needs_pymapf
@pytest.mark.parametrize("planner", PEERS)
def test_corner_cutting_follows_the_scenario(planner: str) -> None:
    squeeze = [".@", "@."]
    allowed = run(ascii_scenario(squeeze, [([0, 0], [1, 1])], corner_cutting=True), planner)
    assert allowed.end.status == "solved" and allowed.trajectories == [[(0, 0), (1, 1)]]
    forbidden = run(ascii_scenario(squeeze, [([0, 0], [1, 1])], corner_cutting=False), planner)
    assert forbidden.end.status == "stuck" and forbidden.end.no_path == (0,)


# ---- failures end the run cleanly ----------------------------------------------------------------------
@needs_pymapf
@pytest.mark.parametrize("planner", PEERS)
def test_unsolvable_instance_ends_stuck_with_the_reason(planner: str) -> None:
    from mrd.peers import PymapfPlanner

    sc = ascii_scenario(["...@.", "...@.", "...@."], [([0, 0], [4, 0]), ([0, 2], [2, 2]), ([1, 1], [1, 1])])
    p = PymapfPlanner(sc, planner)
    assert p.solve_info.status == "solver_failed"
    assert "R1" in p.solve_info.detail and "reach" in p.solve_info.detail
    assert p.run_extra()["peer_status"] == "solver_failed"
    result = run(sc, planner)
    assert result.end.status == "stuck" and result.end.steps == 1
    assert result.end.no_path == (0, 1) and result.end.reached == (False, False, True)
    assert [(rs.action, rs.wait_reason) for rs in result.steps[0].robots] == [
        ("wait", "solver_failed"), ("wait", "solver_failed"), ("at_goal", ""),
    ]  # fmt: skip


@needs_pymapf
@needs_bench
@pytest.mark.parametrize("planner", PEERS)
def test_time_limit_ends_the_run_stuck(planner: str) -> None:
    from mrd.peers import PymapfPlanner
    from mrd.planner import ACTIVE, STOPPED

    p = PymapfPlanner(scene("movingai-10"), planner, time_limit=0.0)
    assert p.solve_info.status == "solver_timeout" and p.run_extra()["peer_status"] == "solver_timeout"
    # the step loop of mrd.simulate.iter_run: every robot waits once with the reason, then is stopped
    record = p.decide(0)
    p.apply(record)
    assert {rs.wait_reason for rs in record.robots} == {"solver_timeout"}
    assert {rs.action for rs in record.robots} == {"wait"}
    assert ACTIVE not in p.statuses()  # so the run ends after 1 step, stuck
    assert set(p.statuses()) == {STOPPED}


@needs_pymapf
def test_a_crashing_solver_does_not_crash_the_run(monkeypatch: pytest.MonkeyPatch) -> None:
    import pymapf

    from mrd.peers import PymapfPlanner

    def boom(self: object, problem: object, observer: object = None) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(pymapf.PIBT, "solve", boom)
    sc = load_scenario("paper/cst3-n")
    assert PymapfPlanner(sc, "pymapf-pibt").solve_info.detail == "RuntimeError: boom"
    result = run(sc, "pymapf-pibt")
    assert result.end.status == "stuck"
    assert {rs.wait_reason for rs in result.steps[0].robots} == {"solver_error"}
