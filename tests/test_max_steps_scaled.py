"""MovingAI input's step limit scales with the instance; a run that hits it says what its escapes did."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import pytest

from mrd.events import EscapeAction, EscapeEvent, StepRecord
from mrd.movingai import parse_scen, scaled_max_steps
from mrd.run_outcome import escape_state
from mrd.scenario_files import movingai_scenario
from tests import cli_server

BENCH = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
WAREHOUSE = "warehouse-10-20-10-2-1"


def scen(*lengths: str) -> str:
    rows = [f"0\tm.map\t300\t300\t{k}\t0\t{k}\t1\t{length}" for k, length in enumerate(lengths)]
    return "version 1\n" + "\n".join(rows) + "\n"


@pytest.mark.parametrize(
    ("lengths", "expected"),
    [
        (("3.00000000",), 500),  # the floor: 4 x 3 = 12
        (("125.00000000",), 500),  # 4 x 125 = 500 exactly
        (("125.50000000",), 504),  # ceil 126, 4 x 126
        (("3.0", "200.5", "17.41421356"), 804),  # the longest row counts: ceil(200.5) = 201
        (("200.00000001",), 800),  # a printed length is rounded to 8 decimals, not pushed up a step
    ],
)
def test_scaled_limit_by_hand(lengths: tuple[str, ...], expected: int) -> None:
    assert scaled_max_steps(parse_scen(scen(*lengths))) == expected


def test_only_the_agents_used_count() -> None:
    rows = parse_scen(scen("10.0", "300.0"))
    assert scaled_max_steps(rows[:1]) == 500 and scaled_max_steps(rows) == 1200


@pytest.mark.skipif(not (BENCH / "maps").is_dir(), reason="../shared/benchmarks/movingai not present")
@pytest.mark.parametrize(
    ("name", "agents"), [(WAREHOUSE, 100), ("Berlin_1_256", 1000), ("random-32-32-10", 400)]
)
def test_movingai_scenario_default_from_the_file(name: str, agents: int) -> None:
    path = BENCH / "scen" / f"{name}-random-1.scen"
    longest = max(float(line.split("\t")[8]) for line in path.read_text().splitlines()[1 : agents + 1])
    expected = max(500, 4 * math.ceil(longest))  # warehouse 178.08 -> 716, Berlin 366.72 -> 1468, random 500
    sc = movingai_scenario(BENCH / "maps" / f"{name}.map", path, agents)
    assert sc.max_steps == expected
    assert {WAREHOUSE: 716, "Berlin_1_256": 1468, "random-32-32-10": 500}[name] == expected
    assert movingai_scenario(BENCH / "maps" / f"{name}.map", path, agents, max_steps=50).max_steps == 50


def ev(step: int, action: EscapeAction, group: tuple[int, ...]) -> StepRecord:
    return StepRecord(step, (), escapes=(EscapeEvent(step, action, -1, "", group=group),))


def test_escape_state_by_hand() -> None:
    steps = [
        ev(3, "start", (0, 1)),
        ev(5, "replan", (0, 1, 4)),
        ev(6, "start", (7, 8)),
        ev(8, "failed", (7, 8)),
        ev(9, "start", (2, 3)),
        ev(12, "done", (2, 3)),
    ]
    state = escape_state(steps)
    assert (state.in_escape, state.failed, state.started) == ((0, 1, 4), 1, 3)
    ids = [f"R{k + 1}" for k in range(9)]
    assert state.describe(ids) == "3 robots in an escape (R1, R2, R5), 1 failed escape"
    assert state.as_dict(ids) == {"in_escape": ["R1", "R2", "R5"], "failed": 1, "started": 3}
    assert (
        escape_state([*steps, ev(14, "done", (0, 1, 4))]).describe(ids)
        == "0 robots in an escape, 1 failed escape"
    )


def mrd(*args: str) -> subprocess.CompletedProcess[str]:
    return cli_server.run(list(args), timeout=600)


def test_a_run_that_hits_max_steps_in_an_escape_says_so() -> None:
    """deadlock/corridor-12-swap-3: three robots at each end of a 1-wide, 12-cell corridor swap sides; no
    robot can reach its goal without all six passing each other, so at the first escape every robot is
    in it, and 12 steps (the corridor's length) are too few for any robot to arrive."""
    full = json.loads(mrd("run", "deadlock/corridor-12-swap-3", "--json").stdout)
    assert full["status"] == "solved" and full["escape_state"] == {
        "in_escape": [],
        "failed": 0,
        "started": full["escapes"]["start"],
    }
    out = mrd("run", "deadlock/corridor-12-swap-3", "--max-steps", "12", "--json")
    cut = json.loads(out.stdout)
    assert cut["status"] == "max_steps" and cut["steps"] == 12
    assert not any(r["reached"] for r in cut["robots"])
    assert cut["escapes"].get("start") == 1  # the escape begins at step 9 (stall window)
    assert cut["escape_state"] == {
        "in_escape": ["R1", "R2", "R3", "R4", "R5", "R6"],
        "failed": 0,
        "started": 1,
    }
    text = mrd("run", "deadlock/corridor-12-swap-3", "--max-steps", "12").stdout
    line = [ln for ln in text.splitlines() if ln.startswith("max_steps (12) reached: ")]
    assert len(line) == 1, text
    assert line[0].endswith("6 robots in an escape (R1, R2, R3, R4, R5, R6), 0 failed escapes")
