"""Dense MovingAI runs the escape layer must finish, with a CPU bound (never wall time): room-32-32-4 with
200 agents timed out at 100 s CPU in the scale sweep (the all-robot LaCAM failed at every try), and
maze-32-32-2 with 80 hit max_steps with 47 of 80 home. Judged by the validator from positions alone. Each
run is a child under RLIMIT_CPU (``tests/cli_server.run_code``), so a search that runs on until killed
fails the test instead of hanging the suite."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests import cli_server

MOVINGAI = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
CPU_BOUND = 60
"""CPU seconds a run may take (both ran in under 6 s here with both cores busy)."""

_CHILD = """
import json, sys, time
from pathlib import Path
from mrd.scenario_files import movingai_scenario
from mrd.simulate import run
from mrd.validate import validate
root, name, agents = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
sc = movingai_scenario(root / "maps" / f"{name}.map", root / "scen" / f"{name}-random-1.scen", agents)
t0 = time.process_time()
res = run(sc, "mrdstar", plans=False)
print(json.dumps({"status": res.end.status, "reached": list(res.end.reached), "cpu": time.process_time() - t0,
                  "ok": validate(res.trajectories, sc.obstacles(), sc.model).ok}))
"""


@pytest.mark.skipif(not (MOVINGAI / "maps").is_dir(), reason="needs ../shared/benchmarks/movingai")
@pytest.mark.parametrize(("name", "agents"), [("room-32-32-4", 200), ("maze-32-32-2", 80)])
def test_dense_movingai_runs_bring_everyone_home_within_a_cpu_bound(name: str, agents: int) -> None:
    out = cli_server.run_code(_CHILD, [str(MOVINGAI), name, str(agents)], cpu=CPU_BOUND,
                              timeout=CPU_BOUND * 20)  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    r = json.loads(out.stdout)
    assert r["status"] == "solved", r
    assert all(r["reached"])
    assert r["ok"]
    assert r["cpu"] < CPU_BOUND
