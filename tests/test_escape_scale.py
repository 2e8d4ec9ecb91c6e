"""Dense MovingAI runs the escape layer must finish, with a CPU bound (never wall time): room-32-32-4 with
200 agents timed out at 100 s CPU in the scale sweep (the all-robot LaCAM failed at every try), and
maze-32-32-2 with 80 hit max_steps with 47 of 80 home. Judged by the validator from positions alone."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from mrd.scenario_files import movingai_scenario
from mrd.simulate import run
from mrd.validate import validate

MOVINGAI = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
CPU_BOUND = 60.0
"""CPU seconds a run may take (both ran in under 6 s here with both cores busy)."""


@pytest.mark.skipif(not (MOVINGAI / "maps").is_dir(), reason="needs ../shared/benchmarks/movingai")
@pytest.mark.parametrize(("name", "agents"), [("room-32-32-4", 200), ("maze-32-32-2", 80)])
def test_dense_movingai_runs_bring_everyone_home_within_a_cpu_bound(name: str, agents: int) -> None:
    sc = movingai_scenario(
        MOVINGAI / "maps" / f"{name}.map", MOVINGAI / "scen" / f"{name}-random-1.scen", agents
    )
    t0 = time.process_time()
    res = run(sc, "mrdstar", plans=False)
    cpu = time.process_time() - t0
    assert res.end.status == "solved", res.end
    assert all(res.end.reached)
    assert validate(res.trajectories, sc.obstacles(), sc.model).ok
    assert cpu < CPU_BOUND
