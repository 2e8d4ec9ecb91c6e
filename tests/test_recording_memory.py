"""No leak across recordings (issue 14): 300 recordings in one process grow its RSS by < 50 KiB each.

Rerun 0.41 and 0.47 leak a blueprint stream (2 threads, ~1.2-1.6 MiB) per recording through every public
call that sends a ``BlueprintLike``; ``recorders/blueprint_send.py`` says why and sends it another public
way. The measurement runs in a fresh process (``benchmarks/bench_memory.py``'s child), after a warm-up, so
that other tests' allocations do not count.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BOUND_KIB = 50


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="reads RSS from /proc")
def test_rss_growth_per_recording_stays_small() -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_memory.py"), "--variant", "recorder",
         "--runs", "300", "--warmup", "30", "--scenario", "paper/cst3-n"],
        capture_output=True, text=True, env=env, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout.strip().splitlines()[-1])
    assert m["kib_per_run"] < BOUND_KIB, m
