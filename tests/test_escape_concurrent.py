"""Concurrent escapes (mrd/escape.py, mrd/escape_groups.py): independent stuck groups escape at the same
time, each with its own plan; judged by the validator (positions only) and the exact joint oracle."""

from __future__ import annotations

import os

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from mrd.scenario import RobotSpec, Scenario
from mrd.scenario_files import load_scenario
from mrd.simulate import run
from mrd.validate import validate
from tests.joint_oracle import shortest_makespan

EXAMPLES = int(os.environ.get("MRD_ORACLE_EXAMPLES", "150")) // 2


def test_two_distant_deadlocks_escape_at_once_with_their_own_plans() -> None:
    """Two head-on pairs far apart in one part of the map: two escapes start at the same step, one per
    pair (groups of 2, not one group of 4), and everyone gets home without a collision."""
    sc = load_scenario("deadlock/two-strips-apart")
    res = run(sc, "mrdstar", plans=False)
    assert validate(res.trajectories, sc.obstacles(), sc.model).ok
    assert all(t[-1] == r.goal for t, r in zip(res.trajectories, sc.robots, strict=True))
    starts = [(rec.step, e.group) for rec in res.steps for e in rec.escapes if e.action == "start"]
    assert sorted(g for _s, g in starts) == [(0, 1), (2, 3)]
    assert starts[0][0] == starts[1][0]


@st.composite
def regions(draw: st.DrawFn) -> tuple[Scenario, list[tuple[np.ndarray, tuple, tuple]]]:
    """2-3 small random regions side by side (wall columns between), each with 2 robots (often a swap),
    joined through a free row below them (one opening each): one part of the map."""
    k = draw(st.integers(2, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    w, h = draw(st.integers(2, 4)), draw(st.integers(2, 4))
    width = k * (w + 2) - 2
    truth = np.ones((h + 2, width), dtype=np.uint8)
    truth[h + 1, :] = 0  # the connecting row
    robots: list[RobotSpec] = []
    subs = []
    for r in range(k):
        x0 = r * (w + 2)
        sub = (rng.random((h, w)) < draw(st.floats(0.0, 0.3))).astype(np.uint8)
        free = [(x, y) for y in range(h) for x in range(w) if not sub[y, x]]
        if len(free) < 3:
            sub[:] = 0
            free = [(x, y) for y in range(h) for x in range(w)]
        truth[:h, x0 : x0 + w] = sub
        truth[h, x0] = 0 if not sub[h - 1, 0] else 1  # the region's opening onto the connecting row
        pick = [free[i] for i in rng.permutation(len(free))[:2]]
        goals = pick[::-1] if draw(st.booleans()) else [free[i] for i in rng.permutation(len(free))[:2]]
        for s, g in zip(pick, goals, strict=True):
            robots.append(RobotSpec(f"R{len(robots) + 1}", (s[0] + x0, s[1]), (g[0] + x0, g[1])))
        subs.append((sub.astype(bool), tuple(pick), tuple(goals)))
    sc = Scenario(name="regions", truth=truth, robots=tuple(robots), corner_cutting=draw(st.booleans()),
                  sensing_radius=2, max_steps=300)  # fmt: skip
    return sc, subs


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(regions())
def test_several_stuck_groups_escape_without_collisions_and_get_home(
    inst: tuple[Scenario, list[tuple[np.ndarray, tuple, tuple]]],
) -> None:
    """No collision ever; when every region has a joint plan of its own (the oracle: then the whole
    instance has one, the regions being apart), every robot gets home."""
    sc, subs = inst
    res = run(sc, "mrdstar", plans=False)
    report = validate(res.trajectories, sc.obstacles(), sc.model)
    assert report.ok, report.violations
    starts = [rec.step for rec in res.steps for e in rec.escapes if e.action == "start"]
    event(f"escapes started in one step: {max((starts.count(s) for s in starts), default=0)}")
    solvable = all(shortest_makespan(b, s, g, sc.corner_cutting) is not None for b, s, g in subs)
    if solvable:
        reached = [t[-1] == r.goal for t, r in zip(res.trajectories, sc.robots, strict=True)]
        assert all(reached), (res.end.status, res.trajectories)


def test_regression_a_cluster_stopped_by_an_earlier_unsolvable_group_is_not_planned() -> None:
    """Found by the property test: R1's goal is walled in (it stops), so R2 cannot pass it; their group
    grows to the whole part and is proven unsolvable, which stops R3 and R4 too; the next cluster (R3,
    R4, stalled in the same step) was then planned as an empty group (a plan of no step, an IndexError)."""
    truth = np.array(
        [[0, 1, 0, 1, 1, 0, 0, 0], [0, 1, 1, 1, 1, 0, 0, 0], [0, 0, 1, 1, 1, 0, 0, 0],
         [0, 1, 1, 1, 1, 0, 1, 1], [0, 0, 0, 0, 0, 0, 0, 0]], dtype=np.uint8,
    )  # fmt: skip
    robots = (RobotSpec("R1", (0, 1), (2, 0)), RobotSpec("R2", (0, 0), (0, 2)),
              RobotSpec("R3", (5, 2), (7, 2)), RobotSpec("R4", (7, 2), (5, 2)))  # fmt: skip
    sc = Scenario(name="t", truth=truth, robots=robots, sensing_radius=2, max_steps=300)
    res = run(sc, "mrdstar", plans=False)
    assert validate(res.trajectories, sc.obstacles(), sc.model).ok
    failed = [e for rec in res.steps for e in rec.escapes if e.action == "failed"]
    assert len(failed) == 1 and failed[0].cause.startswith("unsolvable")
