"""Random small maps and robot sets: the planners never crash or run past max_steps, robots only ever
make legal moves, and whatever collisions the validator finds are reported (hypothesis events), not
hidden."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from mrd.scenario import RobotSpec, Scenario
from mrd.simulate import run
from mrd.validate import validate


@st.composite
def scenarios(draw: st.DrawFn) -> Scenario:
    w = draw(st.integers(3, 9))
    h = draw(st.integers(3, 9))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    truth = np.zeros((h, w), dtype=np.uint8)
    truth[rng.random((h, w)) < draw(st.floats(0.0, 0.3))] = 1
    truth[(truth == 0) & (rng.random((h, w)) < 0.05)] = 2  # some hidden obstacles
    free = [(x, y) for y in range(h) for x in range(w) if truth[y, x] == 0]
    n = draw(st.integers(1, min(5, len(free) // 2))) if len(free) >= 2 else 0
    if n == 0:
        truth[:] = 0
        free = [(x, y) for y in range(h) for x in range(w)]
        n = 1
    order = rng.permutation(len(free))
    starts = [free[i] for i in order[:n]]
    goals = [free[i] for i in rng.permutation(len(free))[:n]]
    robots = tuple(RobotSpec(f"R{k + 1}", s, g) for k, (s, g) in enumerate(zip(starts, goals, strict=True)))
    return Scenario(
        name="random",
        truth=truth,
        robots=robots,
        cost=draw(st.sampled_from(["unit", "octile"])),
        corner_cutting=draw(st.booleans()),
        sensing_radius=draw(st.integers(1, 3)),
        max_steps=60,
    )


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(), st.sampled_from(["mrdstar", "mrdstar-paper", "naive"]))
def test_random_runs_end_and_moves_are_legal(sc: Scenario, planner: str) -> None:
    result = run(sc, planner)
    assert result.end.steps <= sc.max_steps
    trajs = result.trajectories
    assert all(len(t) == result.end.steps + 1 for t in trajs)
    report = validate(trajs, sc.obstacles(), sc.model)
    counts = report.counts()
    # hard invariants of every planner: no jumps, no obstacle entry, no corner cutting when disallowed
    assert counts["jump"] == 0 and counts["obstacle"] == 0 and counts["out_of_bounds"] == 0
    assert counts["corner_cutting"] == 0
    for t, spec, reached in zip(trajs, sc.robots, result.end.reached, strict=True):
        assert reached == (t[-1] == spec.goal)
    if planner == "mrdstar":
        # not a claim of the paper for every map (it has no completeness proof), but what we find:
        # if hypothesis ever shows a collision, the example is the bug report
        assert report.collisions() == 0, report.violations
    event(f"{planner}: {result.end.status}")
    event(f"{planner}: collisions={'yes' if report.collisions() else 'no'}")
