"""Golden runs: the planners give exactly the trajectories, conflicts and escapes recorded in
tests/golden/runs.json (written by tools/make_golden.py). Speed work must not change a single move; a
behaviour change regenerates the file in the same commit and says why."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from mrd.events import StepRecord
from mrd.scenario import Scenario
from mrd.scenario_files import list_scenarios, load_scenario, movingai_scenario
from mrd.simulate import run

GOLDEN = Path(__file__).parent / "golden" / "runs.json"
MOVINGAI = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
PLANNERS = ("mrdstar", "mrdstar-paper", "naive")
MOVINGAI_CASES = (("random-32-32-10", 40), ("room-32-32-4", 40), ("maze-32-32-2", 20), ("den312d", 40))


def golden_cases(include_movingai: bool) -> Iterator[tuple[str, Scenario, str]]:
    for name in list_scenarios("paper/*") + list_scenarios("deadlock/*"):
        for planner in PLANNERS:
            yield f"{name} {planner}", load_scenario(name), planner
    if include_movingai:
        for m, agents in MOVINGAI_CASES:
            sc = movingai_scenario(
                MOVINGAI / "maps" / f"{m}.map", MOVINGAI / "scen" / f"{m}-random-1.scen", agents
            )
            yield f"movingai/{m}-{agents} mrdstar", sc, "mrdstar"


def fingerprint(sc: Scenario, planner: str) -> str:
    res = run(sc, planner)
    data = {
        "trajectories": res.trajectories,
        "conflicts": [
            [c.step, c.kind, c.higher, c.lower, c.target, c.template, c.cells]
            for s in res.steps
            for c in s.conflicts
        ],
        "escapes": [
            [e.step, e.action, e.trigger, e.cause, e.chain, e.group, e.plan_steps]
            for s in res.steps
            for e in s.escapes
        ],
        "status": res.end.status,
    }
    return hashlib.sha256(json.dumps(data, separators=(",", ":")).encode()).hexdigest()[:16]


EXPECTED: dict[str, str] = json.loads(GOLDEN.read_text()) if GOLDEN.is_file() else {}
CASES = list(golden_cases(include_movingai=(MOVINGAI / "maps").is_dir()))


def test_every_case_has_a_golden_fingerprint() -> None:
    assert EXPECTED, f"{GOLDEN} is missing: run tools/make_golden.py"
    assert {k for k, _sc, _p in CASES} <= set(EXPECTED)


@pytest.mark.parametrize(("key", "sc", "planner"), CASES, ids=[c[0] for c in CASES])
def test_runs_are_exactly_the_golden_ones(key: str, sc: Scenario, planner: str) -> None:
    assert fingerprint(sc, planner) == EXPECTED[key]


def test_a_fixed_clock_makes_every_event_deterministic() -> None:
    """The step loop owns the clock: with one that stands still, two runs give equal events throughout
    (replan times included), and the trajectories are those of the wall-clock run."""
    from mrd.simulate import iter_run

    sc = load_scenario("paper/demo")
    a, b = (list(iter_run(sc, "mrdstar", clock=lambda: 0.0))[1:] for _ in range(2))  # RunStart holds arrays
    assert a == b
    assert all(rs.replan_us == 0.0 for ev in a if isinstance(ev, StepRecord) for rs in ev.robots)
    timed = list(iter_run(sc, "mrdstar"))[1:]
    assert [ev.robots for ev in timed if isinstance(ev, StepRecord)] != [
        ev.robots for ev in a if isinstance(ev, StepRecord)
    ]  # the wall clock shows up in replan_us...
    assert run(sc, "mrdstar").trajectories == [  # ...and nowhere else
        [sc.robots[i].start] + [ev.robots[i].next_position for ev in a if isinstance(ev, StepRecord)]
        for i in range(len(sc.robots))
    ]
