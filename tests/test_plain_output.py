"""Plain output when not a terminal, and ``mrd run --time-limit`` (issue 20): no progress frames on a
redirected stdout, no wrapped lines; a run past its wall-clock limit ends cleanly with ``timeout``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from tests import cli_server

REPO = Path(__file__).resolve().parents[1]


def _mrd(
    *args: str, cwd: Path, env: dict[str, str] | None = None, module: str = "mrd.cli"
) -> subprocess.CompletedProcess[str]:
    full = {**os.environ, "PYTHONPATH": str(REPO), "COLUMNS": "80", **(env or {})}
    if module == "mrd.cli":  # the warm test CLI (tests/cli_server.py)
        return cli_server.run(list(args), cwd=cwd, env=full, timeout=600)
    code = f"import runpy; runpy.run_module({module!r}, run_name='__main__')"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600, env=full)  # fmt: skip


def test_record_into_a_file_writes_no_progress_frames(tmp_path: Path) -> None:
    """`mrd record ... > out.txt` used to end with the progress bar's last frame in the file."""
    r = _mrd("record", "paper/cst3-*", "-o", str(tmp_path / "recs"), "--max-steps", "20", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "\x1b" not in r.stdout and "\r" not in r.stdout and "━" not in r.stdout
    assert not any(line.startswith("recording") for line in r.stdout.splitlines()), r.stdout
    assert r.stdout.splitlines()[1].startswith("wrote 8 recordings"), r.stdout
    assert r.stderr == ""


def test_a_failed_batch_run_line_is_not_wrapped_in_a_pipe(tmp_path: Path) -> None:
    """rich wrapped failed-run lines at 80 columns when stderr was not a terminal."""
    spec = tmp_path / "b.toml"
    name = "a-scenario-with-a-rather-long-name-" + "x" * 60
    (tmp_path / "s.toml").write_text(f'name = "{name}"\n[map]\nrows = ["....", "...."]\n'
                                     '[[robots]]\nstart = [0, 0]\ngoal = [3, 1]\n')  # fmt: skip
    spec.write_text('scenarios = ["s.toml"]\nplanners = ["test-raise"]\nplugins = ["tests.batch_plugins"]\n'
                    'detail = "none"\n')  # fmt: skip
    r = _mrd("batch", str(spec), "--out", str(tmp_path / "out"), "--workers", "1", cwd=tmp_path)
    assert r.returncode == 1, r.stderr
    failed = [line for line in r.stderr.splitlines() if line.startswith("error ")]
    assert len(failed) == 1 and name in failed[0] and "boom from test-raise" in failed[0], r.stderr
    assert len(failed[0]) > 80


def test_run_time_limit_zero_stops_before_the_first_step(tmp_path: Path) -> None:
    r = _mrd("run", "paper/demo", "--time-limit", "0", cwd=tmp_path)
    assert r.returncode == 1 and r.stderr == "", r.stderr
    assert r.stdout.strip() == "paper/demo with mrdstar: timeout after 0 steps (time limit 0 s)"
    r = _mrd("run", "paper/demo", "--time-limit", "0", "--json", cwd=tmp_path)
    assert r.returncode == 1 and json.loads(r.stdout)["status"] == "timeout"


def test_run_time_limit_stops_a_slow_run_between_steps(tmp_path: Path) -> None:
    """Every step of tests.slow_cli takes 0.5 s: the demo's 16 steps cannot fit into 1 s, whatever the load
    (timing decides only how many steps are done, not the outcome)."""
    r = _mrd("run", "paper/demo", "--time-limit", "1", cwd=tmp_path, module="tests.slow_cli")
    assert r.returncode == 1, r.stderr
    out = r.stdout.strip()
    assert out.startswith("paper/demo with mrdstar: timeout after ") and out.endswith("(time limit 1 s)")
    assert int(out.split("timeout after ")[1].split()[0]) < 16


def test_run_time_limit_does_not_change_a_run_that_fits(tmp_path: Path) -> None:
    plain = _mrd("run", "paper/demo", "--json", cwd=tmp_path)
    limited = _mrd("run", "paper/demo", "--json", "--time-limit", "3600", cwd=tmp_path)
    assert plain.returncode == limited.returncode == 0
    assert json.loads(plain.stdout) == json.loads(limited.stdout)
