"""`mrd run` and `mrd scenarios` end to end (a real subprocess: exit codes, one-line errors)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tests import cli_server

BENCH = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"


def mrd(*args: str) -> subprocess.CompletedProcess[str]:
    return cli_server.run(list(args), timeout=120)  # the warm test CLI (tests/cli_server.py)


def test_run_json_worked_example() -> None:
    out = mrd("run", "paper/worked-example", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["scenario"] == "paper/worked-example" and data["planner"] == "mrdstar"
    assert data["steps"] == 4
    r1, r2 = data["robots"]
    assert r1["id"] == "R1" and r1["start"] == [0, 2] and r1["goal"] == [4, 2] and r1["reached"]
    assert r1["trajectory"] == [[0, 2], [1, 2], [2, 2], [3, 2], [4, 2]]
    assert len(r2["trajectory"]) == data["steps"] + 1
    assert set(data["validation"]) >= {"vertex", "swap", "diagonal_crossing", "obstacle"}
    assert sum(data["validation"].values()) == 0


def test_run_naive_reports_collisions() -> None:
    data = json.loads(mrd("run", "paper/worked-example", "--planner", "naive", "--json").stdout)
    assert data["validation"]["vertex"] >= 1


def test_run_scenario_file(tmp_path: Path) -> None:
    p = tmp_path / "two.toml"
    p.write_text('[map]\nrows = ["....", "...."]\n[[robots]]\nstart = [0, 0]\ngoal = [3, 0]\n')
    data = json.loads(mrd("run", str(p), "--json").stdout)
    assert data["robots"][0]["trajectory"][-1] == [3, 0] and data["steps"] == 3


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("run", "paper/nope"), "no scenario file or built-in scenario"),
        (("run", "paper"), "names"),
        (("run", "paper/demo", "--planner", "astar"), "unknown planner"),
        (("run",), "give a SCENARIO"),
        (("run", "--map", "x.map"), "needs all of --map, --scen and --agents"),
        (("scenarios", "nothing-*"), "no built-in scenario matches"),
    ],
)
def test_bad_input_one_line_no_traceback(args: tuple[str, ...], message: str) -> None:
    out = mrd(*args)
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_bad_scenario_file_one_line(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text('[map]\nrows = ["..", "@"]\n[[robots]]\nstart = [0, 0]\ngoal = [1, 0]\n')
    out = mrd("run", str(p))
    assert out.returncode == 2 and "bad.toml" in out.stderr and "Traceback" not in out.stderr


def test_scenarios_lists_the_paper_suite() -> None:
    names = mrd("scenarios", "paper").stdout.split()
    assert "paper/worked-example" in names and "paper/demo" in names and len(names) >= 43


@pytest.mark.skipif(not (BENCH / "maps").is_dir(), reason="../shared/benchmarks/movingai not present")
def test_run_movingai_agents() -> None:
    out = mrd(
        "run",
        "--map", str(BENCH / "maps" / "empty-8-8.map"),
        "--scen", str(BENCH / "scen" / "empty-8-8-random-1.scen"),
        "--agents", "3", "--json",
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert len(data["robots"]) == 3 and data["scenario"] == "empty-8-8-random-1-3"
    rows = (BENCH / "scen" / "empty-8-8-random-1.scen").read_text().splitlines()[1:4]
    for robot, row in zip(data["robots"], rows, strict=True):
        f = row.split("\t")
        assert robot["start"] == [int(f[4]), int(f[5])] and robot["goal"] == [int(f[6]), int(f[7])]


def test_settings_override_a_scenario() -> None:
    data = json.loads(mrd("run", "paper/demo", "--max-steps", "3", "--json").stdout)
    assert data["steps"] == 3 and data["status"] == "max_steps"
    out = mrd("run", "paper/demo", "--sensing-radius", "0")
    assert out.returncode == 2 and "sensing_radius must be at least 1" in out.stderr


def test_record_prints_the_run_outcome_like_run(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from mrd.cli import _register, app

    _register()
    out = tmp_path / "w.rrd"
    r = CliRunner().invoke(app, ["record", "paper/worked-example", "-o", str(out)])
    assert r.exit_code == 0, r.output
    first = r.output.splitlines()[0]
    assert first == "paper/worked-example with mrdstar: solved after 4 steps (2/2 robots at their goal)"
    run_first = CliRunner().invoke(app, ["run", "paper/worked-example"]).output.splitlines()[0]
    assert run_first == first
