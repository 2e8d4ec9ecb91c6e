"""Connectivity as a run setting: ``--connectivity`` on run/record/path, the batch key (a sweep), the
typed ``RunStart.connectivity`` and the ``connectivity`` recording property analysis reads.

No-diagonal checks are done here on the raw cells (|dx| + |dy| <= 1), not by the validator."""

from __future__ import annotations

import json
import subprocess
import textwrap
from itertools import pairwise
from pathlib import Path

import pytest
from mrd.analysis.load import _connectivity, load_run

from mrd.batch import load_results
from mrd.batch.runner import run_batch
from mrd.batch.spec import SpecError, load_spec
from mrd.scenario_files import load_scenario
from mrd.simulate import iter_run
from tests import cli_server

BENCH = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"


def mrd(*args: str) -> subprocess.CompletedProcess[str]:
    return cli_server.run(list(args), timeout=600)


def steps_of(trajectory: list[list[int]]) -> list[int]:
    """Manhattan length of every step of a trajectory: 0 wait, 1 straight, 2 diagonal."""
    return [abs(a[0] - b[0]) + abs(a[1] - b[1]) for a, b in pairwise(trajectory)]


@pytest.mark.skipif(not (BENCH / "maps").is_dir(), reason="../shared/benchmarks/movingai not present")
def test_run_movingai_4_connected_makes_no_diagonal_move() -> None:
    args = ["--map", str(BENCH / "maps" / "random-32-32-10.map"), "--agents", "20", "--json",
            "--scen", str(BENCH / "scen" / "random-32-32-10-random-1.scen")]  # fmt: skip
    four = mrd("run", *args, "--connectivity", "4")
    assert four.returncode == 0, four.stderr
    data = json.loads(four.stdout)
    assert len(data["robots"]) == 20
    lengths = [d for r in data["robots"] for d in steps_of(r["trajectory"])]
    assert max(lengths) == 1 and lengths.count(1) > 100  # it moved, and only straight
    eight = json.loads(mrd("run", *args).stdout)  # the default is 8: diagonals are used on this map
    assert max(d for r in eight["robots"] for d in steps_of(r["trajectory"])) == 2


def test_run_connectivity_overrides_a_scenario_and_bad_values_are_one_line() -> None:
    out = mrd("run", "paper/demo", "--connectivity", "4", "--json")
    assert out.returncode == 0, out.stderr
    assert max(d for r in json.loads(out.stdout)["robots"] for d in steps_of(r["trajectory"])) == 1
    bad = mrd("run", "paper/demo", "--connectivity", "6")
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.count("\n") == 1 and bad.stderr.startswith("error: ") and "4 or 8" in bad.stderr


def test_path_connectivity_4_is_the_manhattan_distance_on_an_empty_map(tmp_path: Path) -> None:
    m = tmp_path / "empty.map"
    m.write_text("type octile\nheight 5\nwidth 6\nmap\n" + "......\n" * 5)
    out = mrd("path", str(m), "--start", "0,0", "--goal", "4,3", "--connectivity", "4", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["length"] == 7 and data["connectivity"] == 4  # 4 + 3, by hand
    assert max(steps_of(data["path"])) == 1
    assert json.loads(mrd("path", str(m), "--start", "0,0", "--goal", "4,3", "--json").stdout)["length"] == 4


def test_run_start_carries_connectivity_and_the_recording_property_is_read(tmp_path: Path) -> None:
    from dataclasses import replace

    sc = replace(load_scenario("paper/demo"), connectivity=4)
    start = next(iter_run(sc, "mrdstar"))
    assert start.connectivity == 4 and "connectivity" not in start.extra  # typed, not a string in extra
    out = tmp_path / "r.rrd"
    res = mrd("record", "paper/demo", "--connectivity", "4", "-o", str(out), "--detail", "summary")
    assert res.returncode == 0, res.stderr
    run = load_run(out)
    assert int(run.info["connectivity"]) == 4


def test_older_recordings_keep_connectivity_in_extra() -> None:
    assert _connectivity({"extra": ['{"connectivity": "4", "templates": "paper"}']}) == 4
    assert _connectivity({"extra": ["{}"]}) == 8
    assert _connectivity({"connectivity": [4], "extra": ["{}"]}) == 4


def write_spec(folder: Path, body: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "spec.toml"
    p.write_text(textwrap.dedent(body), encoding="utf-8")
    return p


def test_batch_sweeps_connectivity(tmp_path: Path) -> None:
    spec = write_spec(
        tmp_path,
        """\
        scenarios = ["paper/demo", "paper/cst1-ne"]
        planners = ["mrdstar"]
        connectivity = [4, 8]
        detail = "summary"
        """,
    )
    out = tmp_path / "out"
    report = run_batch(load_spec(spec), out, workers=1)
    assert report.exit_code == 0
    df = load_results(out)
    assert sorted(zip(df["scenario"], df["connectivity"], strict=True)) == [
        ("paper/cst1-ne", 4), ("paper/cst1-ne", 8), ("paper/demo", 4), ("paper/demo", 8)
    ]  # fmt: skip
    assert df["run_id"].nunique() == 4
    for f in sorted((out / "runs").glob("*.rrd")):
        run = load_run(f)
        conn = int(run.info["connectivity"])
        moves = run.steps.sort_values(["robot", "step"]).groupby("robot")[["x", "y"]]
        biggest = max(int((g.diff().abs().sum(axis=1)).max()) for _, g in moves)
        assert (biggest == 1) if conn == 4 else (biggest <= 2)


@pytest.mark.parametrize("value", ["6", "[]", "[4, 4]", '"4"', "true"])
def test_batch_connectivity_bad_values(tmp_path: Path, value: str) -> None:
    body = f'scenarios = ["paper/demo"]\nplanners = ["mrdstar"]\nconnectivity = {value}\n'
    spec = write_spec(tmp_path, body)
    with pytest.raises(SpecError, match=r"connectivity: "):
        load_spec(spec)
