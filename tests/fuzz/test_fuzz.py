"""A bounded sample of the fuzz corpus in CI: every case ends in success or one clean ``error:`` line,
within the time and memory bounds (``python -m tests.fuzz --cases 10000`` is the long run)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzz.harness import OK_KINDS, Case, classify, run_case, warm_up
from tests.fuzz.save import save_case
from tests.fuzz.surfaces import SURFACES, case_for

EXAMPLES = int(os.environ.get("MRD_FUZZ_EXAMPLES", "300"))
SHARDS = 6  # the sample as six tests of EXAMPLES/6, so that both xdist workers share it
SPREAD_OVER_WORKERS = True  # tests/conftest.py: each worker builds `_warm` once, none runs the file whole
SAVE = Path(os.environ.get("MRD_FUZZ_SAVE", ".fuzz-failures"))


@pytest.fixture(scope="module", autouse=True)
def _warm(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Imports and the kernel's compile are paid here, not by the first bounded case."""
    warm_up(tmp_path_factory.mktemp("warm"))


@pytest.mark.parametrize("shard", range(SHARDS))
@settings(max_examples=-(-EXAMPLES // SHARDS), deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])  # fmt: skip
@given(seed=st.integers(min_value=0, max_value=2**31 - 1))
def test_fuzz_case_ends_cleanly(shard: int, seed: int, tmp_path_factory: pytest.TempPathFactory) -> None:
    case = case_for(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = run_case(case, tmp_path_factory.mktemp("case"))
    if out.kind not in OK_KINDS:
        where = save_case(case, out, SAVE)
        pytest.fail(f"{case.surface} {seed}: {out.kind}: {list(case.argv)}\n{out.detail}\nsaved: {where}")


@pytest.mark.parametrize("surface", sorted(SURFACES))
def test_every_surface_builds_cases(surface: str) -> None:
    seeds = [s for s in range(60) if case_for(s).surface == surface]
    assert seeds, surface


def test_the_classifier_fails_what_it_must() -> None:
    """The harness itself: a traceback, a bare exit 2 and a wordy error are not clean."""
    assert classify(2, "error: x\n", None)[0] == "clean-error"
    assert classify(0, "", None)[0] == "success"
    assert classify(2, "oops\n", None)[0] == "bad-exit"
    assert classify(2, "error: a\nerror: b\n", None)[0] == "bad-exit"
    assert classify(3, "", None)[0] == "bad-exit"
    assert classify(0, "Traceback (most recent call last):\n", None)[0] == "traceback"
    assert classify(None, "", ValueError("x"))[0] == "traceback"


def test_the_harness_catches_hangs_memory_and_escaped_exceptions(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The harness's own bounds, with stand-ins for ``mrd.cli.main`` that misbehave on purpose.

    Each stand-in misbehaves until the harness stops it, so no outcome depends on how fast the machine
    is: the spinner burns CPU until the CPU bound fires, the sleeper uses none until the wall backstop
    fires, the hog holds its memory until the RSS watch fires."""
    import time

    import numpy as np

    import mrd.cli

    def spins(argv: list[str]) -> None:
        while True:
            pass

    def sleeps(argv: list[str]) -> None:
        time.sleep(3600)

    def hogs(argv: list[str]) -> None:
        block = np.ones(40_000_000)  # 320 MB, written: resident
        while True:
            time.sleep(0.01)
        del block

    def raises(argv: list[str]) -> None:
        raise KeyError("boom")

    # (stand-in, expected kind, CPU bound, wall backstop): only the bound under test can fire
    cases = ((spins, "hang", 1.0, 600.0), (sleeps, "hang", 600.0, 1.0), (hogs, "memory", 600.0, 600.0),
             (raises, "traceback", 600.0, 600.0))  # fmt: skip
    for stand_in, kind, cpu, wall in cases:
        monkeypatch.setattr(mrd.cli, "main", stand_in)
        out = run_case(Case("t", ("x",)), tmp_path, time_limit=cpu, memory_limit=100 << 20, wall_limit=wall)
        assert out.kind == kind, (stand_in.__name__, out)


def test_a_fifo_is_refused_not_read(tmp_path: Path) -> None:
    """It used to hang the run forever."""
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    import mrd.cli.run  # noqa: F401  (the command is registered before the case)

    out = run_case(Case("t", ("path", str(fifo), "--start", "0,0", "--goal", "0,0")), tmp_path, time_limit=5)
    assert out.kind == "clean-error", out


def test_a_damaged_recording_that_made_rerun_abort_the_process(tmp_path: Path) -> None:
    """A damaged .rrd from the long fuzz run (cases/rerun-abort.rrd) killed `mrd analyze` with SIGABRT inside
    Rerun's Arrow decoder, which no Python handler can catch; analysis now decodes only the chunks it
    reads. Run in a subprocess, so that an abort fails this test instead of killing the test session."""
    import subprocess
    import sys

    repo = Path(__file__).resolve().parents[2]
    case = Path(__file__).parent / "cases" / "rerun-abort.rrd"
    r = subprocess.run([sys.executable, "-c", "from mrd.cli import main; main()", "analyze", str(case)],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300,
                       env={**os.environ, "PYTHONPATH": str(repo)})  # fmt: skip
    assert r.returncode in (0, 2), (r.returncode, r.stderr[-2000:])
