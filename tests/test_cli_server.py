"""The warm test CLI (``tests/cli_server.py``) must answer exactly as a fresh ``mrd`` process does, or the
tests that use it would check something else than the product."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests import cli_server

CASES = [
    ["--version"],
    ["analyze", "/nonexistent.rrd"],
    ["run", "paper/demo", "--json"],
    ["record", "paper/demo", "-o", "demo.rrd"],
    ["analyze", "demo.rrd", "--format", "json"],
    ["run", "paper/demo", "--max-steps", "nope"],
    ["scenarios"],
]


def test_warm_calls_answer_as_fresh_processes(tmp_path: Path) -> None:
    assert cli_server.warm(None), "the server must serve the test process's own environment"
    (tmp_path / "warm").mkdir()
    (tmp_path / "cold").mkdir()
    for args in CASES:
        warm = cli_server.run(args, cwd=tmp_path / "warm")
        cold = subprocess.run([*cli_server.COLD_CLI, *args], cwd=tmp_path / "cold", capture_output=True,
                              text=True, timeout=600)  # fmt: skip
        assert (warm.returncode, warm.stdout, warm.stderr) == (cold.returncode, cold.stdout, cold.stderr), (
            args
        )
    # the two recordings differ only in Rerun's random ids; their analyses (compared above) are equal


SCRIPT = """\
import os, sys
from pathlib import Path
from mrd.scenario_files import load_scenario
print(__name__, Path(sys.argv[0]).name, len(sys.argv), Path(sys.path[0]).name, Path.cwd().name)
print(os.environ.get("MRD_TEST_SCRIPT_VALUE"), load_scenario("paper/demo").name)
print("to stderr", file=sys.stderr)
raise SystemExit(3)
"""


def test_a_warm_python_script_runs_as_python_script_does(tmp_path: Path) -> None:
    """``run_python`` (the docs' Python examples): ``__name__``, ``argv``, ``sys.path[0]``, folder,
    environment, streams and exit status as ``python SCRIPT``."""
    (tmp_path / "here").mkdir()
    script = tmp_path / "here" / "example.py"
    script.write_text(SCRIPT)
    env = {**os.environ, "MRD_TEST_SCRIPT_VALUE": "42"}
    warm = cli_server.run_python(script, cwd=tmp_path, env=env)
    cold = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert cold.returncode == 3 and "__main__ example.py 1 here" in cold.stdout, cold
    assert (warm.returncode, warm.stdout, warm.stderr) == (cold.returncode, cold.stdout, cold.stderr)


def test_warm_code_runs_as_python_c_does_and_its_cpu_limit_ends_it() -> None:
    code = "import sys; print(sys.argv, repr(sys.path[0]), __name__); sys.exit(int(sys.argv[1]))"
    warm = cli_server.run_code(code, ["4", "x"], cpu=60)
    cold = subprocess.run([sys.executable, "-c", code, "4", "x"], capture_output=True, text=True, timeout=600)
    assert cold.returncode == 4 and "['-c', '4', 'x'] '' __main__" in cold.stdout, cold
    assert (warm.returncode, warm.stdout, warm.stderr) == (cold.returncode, cold.stdout, cold.stderr)
    spin = cli_server.run_code("while True: pass", [], cpu=1, timeout=600)  # no wall bound reached first
    assert spin.returncode == -signal.SIGXCPU, spin


def test_an_import_time_setting_runs_cold() -> None:
    other = "" if os.environ.get("MRD_KERNEL") == "python" else "python"
    assert not cli_server.warm({**os.environ, "MRD_KERNEL": other})
    assert cli_server.warm({**os.environ, "MRD_TEST_RUN_LOG": "x"})  # read when a command runs: warm


def test_the_file_size_limit_applies_to_the_command(tmp_path: Path) -> None:
    r = cli_server.run(["record", "paper/demo", "-o", str(tmp_path / "d.rrd")], fsize=2_000)
    assert r.returncode == 2 and r.stderr.startswith("error:"), r.stderr
    assert not (tmp_path / "d.rrd").exists()


def test_a_call_past_its_timeout_is_killed() -> None:
    env = {**os.environ, "MRD_PLANNER_PLUGINS": "tests.batch_plugins"}  # test-hang sleeps an hour in step 0
    with pytest.raises(subprocess.TimeoutExpired):
        cli_server.run(["run", "paper/demo", "--planner", "test-hang"], env=env, timeout=2)


def test_the_shim_runs_the_warm_command(tmp_path: Path) -> None:
    folder, extra = cli_server.shim_dir(tmp_path / "bin")
    assert extra, "the shim must find the server"
    env = {**os.environ, **extra}
    r = subprocess.run([str(folder / "mrd"), "analyze", "/nonexistent.rrd"], capture_output=True, text=True,
                       env=env, timeout=600)  # fmt: skip
    cold = subprocess.run([sys.executable, "-m", "mrd", "analyze", "/nonexistent.rrd"], capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert (r.returncode, r.stdout, r.stderr) == (cold.returncode, cold.stdout, cold.stderr)
