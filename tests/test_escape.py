"""mrdstar's escape layer (docs/decisions.md, "Escape from deadlocks"), judged by the validator and by
an exact joint-state search (tests/joint_oracle.py), never by the planner's own bookkeeping."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from mrd.scenario import RobotSpec, Scenario
from mrd.scenario_files import list_scenarios, load_scenario
from mrd.simulate import run
from mrd.validate import validate
from tests import cli_server
from tests.joint_oracle import shortest_makespan

DEADLOCK_SCENES = list_scenarios("deadlock/*")
UNSOLVABLE = ("deadlock/pocket-swap-beside-room",)
"""Scenes of the family that have no joint plan (their test is below)."""
SOLVABLE = [s for s in DEADLOCK_SCENES if s not in UNSOLVABLE]
ORACLE_EXAMPLES = int(os.environ.get("MRD_ORACLE_EXAMPLES", "150"))


def _solved_cleanly(sc: Scenario, planner: str = "mrdstar") -> tuple[bool, str]:
    result = run(sc, planner)
    report = validate(result.trajectories, sc.obstacles(), sc.model)
    reached = all(t[-1] == r.goal for t, r in zip(result.trajectories, sc.robots, strict=True))
    return reached and report.ok, f"{result.end.status}, {report.violations[:3]}"


# ---- the oracle itself, on answers worked out by hand --------------------------------------------------
def test_oracle_known_answers() -> None:
    corridor = np.zeros((1, 4), dtype=bool)
    assert shortest_makespan(corridor, ((0, 0), (3, 0)), ((3, 0), (0, 0))) is None  # cannot pass
    assert shortest_makespan(corridor, ((0, 0), (1, 0)), ((2, 0), (3, 0))) == 2  # following is legal
    square = np.zeros((2, 2), dtype=bool)
    # a diagonal exchange in a 2x2 square: not in one step (a swap), in 2 by rotating round the square
    assert shortest_makespan(square, ((0, 0), (1, 1)), ((1, 1), (0, 0))) == 2
    # two diagonal moves across one square cross; around it, it takes 2 steps each
    assert shortest_makespan(square, ((0, 0), (1, 0)), ((1, 1), (0, 1))) == 2
    # corner cutting: (0,0) -> (1,1) past an obstacle at (1,0) needs 2 steps unless cutting is allowed
    cut = np.array([[0, 1], [0, 0]], dtype=bool)
    assert shortest_makespan(cut, ((0, 0),), ((1, 1),)) == 2
    assert shortest_makespan(cut, ((0, 0),), ((1, 1),), corner_cutting=True) == 1


def test_oracle_agrees_with_the_issue_on_the_parked_livelock() -> None:
    """Issue 9's livelock scene: "a complete MAPF solver needs 6 steps"."""
    sc = load_scenario("deadlock/parked-beside")
    starts = tuple(r.start for r in sc.robots)
    goals = tuple(r.goal for r in sc.robots)
    assert shortest_makespan(sc.obstacles(), starts, goals) == 6


# ---- the deadlock family ---------------------------------------------------------------------------------
def test_the_family_is_there() -> None:
    assert len(DEADLOCK_SCENES) >= 10


@pytest.mark.parametrize("corner_cutting", [False, True])
@pytest.mark.parametrize("name", SOLVABLE)
def test_mrdstar_solves_every_deadlock_scene(name: str, corner_cutting: bool) -> None:
    sc = replace(load_scenario(name), corner_cutting=corner_cutting)
    ok, why = _solved_cleanly(sc)
    assert ok, why


_CHILD = """
import json, sys, time
from dataclasses import replace
from mrd.scenario_files import load_scenario
from mrd.simulate import run
from mrd.validate import validate
sc = replace(load_scenario(sys.argv[1]), corner_cutting=sys.argv[2] == "1")
t0 = time.process_time()
res = run(sc, "mrdstar", plans=False)
events = [[rec.step, e.action, e.cause, list(e.group), e.plan_steps, e.lower_bound, e.method]
          for rec in res.steps for e in rec.escapes]
print(json.dumps({"status": res.end.status, "steps": res.end.steps, "reached": list(res.end.reached),
                  "ok": validate(res.trajectories, sc.obstacles(), sc.model).ok, "events": events,
                  "cpu": time.process_time() - t0}))
"""
CPU_LIMIT = 120
"""CPU seconds a scene's whole run may take in its child process (it takes a few; a search that ran on
until killed, as before the step budget, hits it and fails the test)."""


def _run_bounded(name: str, corner_cutting: bool) -> dict[str, Any]:
    """The run in a child process under RLIMIT_CPU (a generous wall-time backstop only; the warm test
    server's fork when it can, ``tests/cli_server.py``)."""

    out = cli_server.run_code(_CHILD, [name, "1" if corner_cutting else "0"], cpu=CPU_LIMIT,
                              timeout=CPU_LIMIT * 20)  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    result: dict[str, Any] = json.loads(out.stdout)
    return result


@pytest.mark.parametrize("corner_cutting", [False, True])
def test_an_unsolvable_pair_is_reported_once_and_parked_while_the_room_is_solved(
    corner_cutting: bool,
) -> None:
    """Two robots that must swap in a walled-off pocket (no joint plan: checked by the oracle) beside a
    dense room: the pair's search exhausts its space once, it is parked for good (status stopped), the
    room's robots all get home, and the run ends (stuck: nobody left to plan) well inside the CPU bound."""
    sc = load_scenario("deadlock/pocket-swap-beside-room")
    pair = (0, 1)
    blocked = sc.truth != 0
    starts = tuple(sc.robots[i].start for i in pair)
    goals = tuple(sc.robots[i].goal for i in pair)
    assert shortest_makespan(blocked[2:5, 8:], tuple((x - 8, y - 2) for x, y in starts),
                             tuple((x - 8, y - 2) for x, y in goals), corner_cutting) is None  # fmt: skip
    r = _run_bounded("deadlock/pocket-swap-beside-room", corner_cutting)
    assert r["ok"]
    unsolvable = [e for e in r["events"] if e[1] == "failed" and e[2].startswith("unsolvable")]
    assert len(unsolvable) == 1 and unsolvable[0][3] == list(pair)
    assert not any(r["reached"][i] for i in pair)
    assert all(r["reached"][i] for i in range(2, len(sc.robots)))
    assert r["status"] == "stuck" and r["steps"] < sc.max_steps


@pytest.mark.parametrize("corner_cutting", [False, True])
@pytest.mark.parametrize("name", ["deadlock/corridor-12-swap-2", "deadlock/corridor-12-swap-3"])
def test_corridor_swaps_between_bays_get_everyone_home_with_short_plans(
    name: str, corner_cutting: bool
) -> None:
    """Before the refinement LaCAM's plan for two robots per end was 21,705 steps long and three per end
    ran out of budget until max_steps; now every plan is within 2x its lower bound (the pair bound, which
    counts that one side must back out; the longest solo distance alone is below half the optimum here),
    and the run stays far inside the CPU bound."""
    r = _run_bounded(name, corner_cutting)
    assert r["ok"] and all(r["reached"]) and r["status"] == "solved"
    plans = [e for e in r["events"] if e[1] in ("start", "replan")]
    assert plans
    for _step, _action, _cause, _group, steps, bound, method in plans:
        assert 0 < bound <= steps <= 2 * bound, (steps, bound, method)


def test_every_escape_plan_of_the_family_records_its_bound() -> None:
    """plan_steps >= lower_bound > 0 for every plan made (a bound above the plan would be wrong), and the
    bound is at least the longest solo distance: recomputed here by a breadth-first search of our own
    (the pair bound can only raise it: tests/test_escape_bounds.py checks it against the exact oracle)."""
    for name in SOLVABLE:
        sc = load_scenario(name)
        res = run(sc, "mrdstar", plans=False)
        traj = res.trajectories
        for rec in res.steps:
            for e in rec.escapes:
                if e.action not in ("start", "replan"):
                    continue
                assert e.method in ("lacam", "sequential") or "+" in e.method
                assert 0 < e.lower_bound <= e.plan_steps, (name, e)
                if "+" in e.method:
                    continue
                inside = set(e.group)
                blocked = sc.obstacles().copy()
                for k, t in enumerate(traj):
                    if k not in inside:
                        x, y = t[rec.step]
                        blocked[y, x] = True
                solo = max(
                    _bfs(blocked, traj[i][rec.step], sc.robots[i].goal, sc.corner_cutting) for i in e.group
                )
                assert solo <= e.lower_bound, (name, rec.step, e)


def _bfs(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int], corner_cutting: bool) -> int:
    h, w = blocked.shape
    dist = {start: 0}
    queue = [start]
    for c in queue:
        if c == goal:
            return dist[c]
        x, y = c
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                nx, ny = x + dx, y + dy
                if (dx, dy) == (0, 0) or not (0 <= nx < w and 0 <= ny < h) or blocked[ny, nx]:
                    continue
                if dx and dy and not corner_cutting and (blocked[y, nx] or blocked[ny, x]):
                    continue
                if (nx, ny) not in dist:
                    dist[(nx, ny)] = dist[c] + 1
                    queue.append((nx, ny))
    return 1 << 40


def test_a_search_stopped_by_the_step_budget_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    """With a step budget too small for the ring's rotation (which no one-robot-at-a-time plan can make),
    every failure names the budget (not a missing plan), no robot is parked, and the run stays
    collision-free."""
    from mrd import escape

    monkeypatch.setattr(escape, "STEP_BUDGET", 1)
    sc = load_scenario("deadlock/ring-rotate")
    res = run(sc, "mrdstar", plans=False)
    failed = [e for rec in res.steps for e in rec.escapes if e.action == "failed"]
    assert failed and all(e.cause.startswith("budget") for e in failed)
    assert res.end.no_path == ()
    assert validate(res.trajectories, sc.obstacles(), sc.model).ok


def test_the_paper_rules_alone_freeze_in_the_open_strip() -> None:
    """What the escape layer is for: mrdstar-paper (Fig. 40 literally) waits until max_steps."""
    sc = load_scenario("deadlock/strip-3-head-on")
    result = run(sc, "mrdstar-paper")
    assert result.end.status == "max_steps"
    assert not validate(result.trajectories, sc.obstacles(), sc.model).collisions()


def test_escape_events_say_who_why_and_what() -> None:
    sc = load_scenario("deadlock/strip-3-head-on")
    result = run(sc, "mrdstar")
    events = [e for rec in result.steps for e in rec.escapes]
    start = next(e for e in events if e.action == "start")
    assert start.group == (0, 1)
    assert start.cause == "cycle" and start.chain[0] == start.chain[-1]  # they wait for each other
    assert start.plan_steps > 0
    done = [e for e in events if e.action == "done"]
    assert len(done) == 1 and done[0].step > start.step
    assert not any(e.action in ("failed", "guard") for e in events)


@pytest.mark.parametrize("detail", ["summary", "standard"])
def test_escapes_are_recorded_and_counted_by_analysis(tmp_path: Path, detail: str) -> None:
    from mrd.analysis.report import analyze_files
    from mrd.recorders import RerunRecorder, record_run

    from mrd.simulate import iter_run

    rrd = tmp_path / "strip.rrd"
    record_run(iter_run(load_scenario("deadlock/strip-3-head-on")), RerunRecorder(rrd, detail=detail))
    a = analyze_files([rrd])
    esc = a.loaded.escapes
    assert list(esc["action"]) == ["start", "done"]
    start = esc.iloc[0]
    assert start["cause"] == "cycle" and start["group_size"] == 2 and start["plan_steps"] > 0
    ids = start["chain"].split(">")
    assert ids[0] == ids[-1] and set(ids) == {"R1", "R2"}
    assert int(a.run_table["escapes"].iloc[0]) == 1
    assert bool(a.run_table["success"].iloc[0])


def test_escape_is_deterministic() -> None:
    sc = load_scenario("deadlock/room-8x8-20")
    a, b = run(sc, "mrdstar"), run(sc, "mrdstar")
    assert a.trajectories == b.trajectories
    assert [r.escapes for r in a.steps] == [r.escapes for r in b.steps]


def test_mrdstar_no_escape_is_mrdstar_with_the_flag_off() -> None:
    from mrd.mrdstar import MRDStarLite
    from mrd.simulate import make_planner

    sc = load_scenario("deadlock/strip-3-head-on")
    p = make_planner("mrdstar-no-escape", sc)
    assert isinstance(p, MRDStarLite) and p.escaper is None and p.recheck and p.avoid_crossings
    result = run(sc, "mrdstar-no-escape")
    assert result.end.status == "max_steps"
    assert not any(rec.escapes for rec in result.steps)


def test_regression_a_robot_parked_since_its_start_senses_before_it_is_moved() -> None:
    """Found by the oracle test: R1 starts on its goal (so it never sensed), R2 stalls beside it, and the
    joint plan sent R1 into the hidden obstacle next to it. The instance has no joint plan (the free
    cells form a path of 3), so the right outcome is no violation and no arrival of R2."""
    truth = np.array([[0, 0, 1], [2, 1, 0]], dtype=np.uint8)
    robots = (RobotSpec("R1", (1, 0), (1, 0)), RobotSpec("R2", (2, 1), (0, 0)))
    sc = Scenario(name="t", truth=truth, robots=robots, corner_cutting=True, sensing_radius=1, max_steps=100)
    assert shortest_makespan(truth != 0, ((1, 0), (2, 1)), ((1, 0), (0, 0)), corner_cutting=True) is None
    result = run(sc, "mrdstar")
    assert validate(result.trajectories, sc.obstacles(), sc.model).ok
    assert any(e.action == "failed" for rec in result.steps for e in rec.escapes)


def test_regression_a_sensed_obstacle_beside_a_diagonal_of_the_plan_forces_a_replan() -> None:
    """Found by test_mrdstar_random: R1's escape plan went (3,1) -> (4,0); at (3,1) it sensed the hidden
    obstacle (4,1), which made that diagonal a corner cut (corner cutting off)."""
    truth = np.array([[0, 0, 2, 0, 0, 0], [0, 0, 0, 0, 2, 0], [0, 0, 0, 0, 0, 0]], dtype=np.uint8)
    robots = (RobotSpec("R1", (0, 0), (5, 0)), RobotSpec("R2", (1, 1), (2, 1)))
    sc = Scenario(name="t", truth=truth, robots=robots, sensing_radius=1, max_steps=60)
    ok, why = _solved_cleanly(sc)
    assert ok, why


# ---- the exact oracle over random small maps ---------------------------------------------------------
@st.composite
def small_instances(draw: st.DrawFn) -> Scenario:
    n = draw(st.integers(2, 3))
    side = 5 if n == 2 else 4
    w, h = draw(st.integers(2, side)), draw(st.integers(2, side))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    truth = np.zeros((h, w), dtype=np.uint8)
    truth[rng.random((h, w)) < draw(st.floats(0.0, 0.35))] = 1
    if draw(st.booleans()):
        truth[(truth == 0) & (rng.random((h, w)) < 0.1)] = 2  # hidden until sensed
    free = [(x, y) for y in range(h) for x in range(w) if truth[y, x] == 0]
    if len(free) < n + 1:
        truth[:] = 0
        free = [(x, y) for y in range(h) for x in range(w)]
    starts = [free[i] for i in rng.permutation(len(free))[:n]]
    goals = [free[i] for i in rng.permutation(len(free))[:n]]
    return Scenario(
        name="oracle",
        truth=truth,
        robots=tuple(
            RobotSpec(f"R{k + 1}", s, g) for k, (s, g) in enumerate(zip(starts, goals, strict=True))
        ),
        cost=draw(st.sampled_from(["unit", "octile"])),
        corner_cutting=draw(st.booleans()),
        connectivity=draw(st.sampled_from([8, 8, 8, 4])),
        sensing_radius=draw(st.integers(1, 3)),
        max_steps=300,
    )


@settings(max_examples=ORACLE_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_instances())
def test_whenever_a_joint_plan_exists_mrdstar_brings_everyone_home(sc: Scenario) -> None:
    blocked = sc.truth != 0
    starts = tuple(r.start for r in sc.robots)
    goals = tuple(r.goal for r in sc.robots)
    best = shortest_makespan(blocked, starts, goals, sc.corner_cutting, sc.connectivity)
    result = run(sc, "mrdstar")
    report = validate(result.trajectories, sc.obstacles(), sc.model)
    assert report.ok, report.violations
    event("solvable" if best is not None else "no joint plan")
    if best is None:
        return
    reached = [t[-1] == g for t, g in zip(result.trajectories, goals, strict=True)]
    assert all(reached), (result.end.status, result.trajectories)
    assert result.end.steps >= best
    event(f"escapes: {'yes' if any(rec.escapes for rec in result.steps) else 'no'}")


MOVINGAI = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"


@pytest.mark.skipif(not (MOVINGAI / "maps").is_dir(), reason="../shared/benchmarks/movingai not present")
@pytest.mark.parametrize("cost", ["unit", "octile"])
def test_the_movingai_sweep_ships_as_a_batch_spec(cost: str, monkeypatch: pytest.MonkeyPatch) -> None:
    from mrd.batch.plan import plan_runs
    from mrd.batch.spec import load_spec

    monkeypatch.setenv("MRD_MOVINGAI", str(MOVINGAI))
    spec = load_spec(f"movingai-{cost}")
    assert spec.cost == cost and spec.corner_cutting is False
    plan = plan_runs(spec, Path("/nonexistent-out"))
    assert len(plan.tasks) == 6 * 4 * 6  # maps x agent counts x planners
