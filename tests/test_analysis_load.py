"""End-to-end: record paper scenes, load them with mrd.analysis, compare with what the planner yielded.

The oracles are the planner's own RunResult (kept aside while recording) and ``mrd.validate.validate``
run on the planner's trajectories; analysis only ever sees the .rrd files.
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from mrd.analysis import names as n
from mrd.analysis.load import RecordingError, load_many, load_run
from mrd.analysis.report import analyze, analyze_files
from mrd.recorders.base import record_run
from mrd.recorders.rerun_recorder import RerunRecorder
from typer.testing import CliRunner

from mrd.cli import _register, app
from mrd.scenario_files import load_scenario
from mrd.simulate import RunResult, run
from mrd.validate import VIOLATION_KINDS, validate

SCENES = [
    ("paper/demo", "mrdstar"),
    ("paper/cst1-ne", "mrdstar"),
    ("paper/five-robots-one-cell", "mrdstar"),
    ("paper/cst1-ne", "naive"),
    ("paper/crowding-fig38", "naive"),
    ("paper/four-robots-cross", "naive"),
]
runner = CliRunner()
_register()


def _record(res: RunResult, path: Path) -> None:
    record_run([res.start, *res.steps, res.end], RerunRecorder(path))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, RunResult]]:
    root = tmp_path_factory.mktemp("runs")
    results: dict[str, RunResult] = {}
    for name, planner in SCENES:
        res = run(load_scenario(name), planner)
        stem = f"{name.replace('/', '_')}-{planner}"
        _record(res, root / f"{stem}.rrd")
        results[stem] = res
    return root, results


def _trajectories(steps, run_key: str) -> list[list[tuple[int, int]]]:
    s = steps[steps[n.RUN] == run_key].sort_values([n.ROBOT, n.STEP])
    return [
        list(zip(g[n.X].tolist(), g[n.Y].tolist(), strict=True)) for _, g in s.groupby(n.ROBOT, sort=True)
    ]


def test_steps_equal_the_planners_trajectories(recorded) -> None:
    root, results = recorded
    loaded = load_many([root])
    assert loaded.skipped == []
    assert sorted(loaded.runs[n.RUN]) == sorted(results)
    for key, res in results.items():
        assert _trajectories(loaded.steps, key) == [list(t) for t in res.trajectories]
        info = loaded.runs.set_index(n.RUN).loc[key]
        assert (info[n.SCENARIO], info[n.PLANNER], info[n.ROBOTS]) == (
            res.start.scenario,
            res.start.planner,
            len(res.start.robot_ids),
        )
        assert info[n.STEPS_TAKEN] == res.end.steps and info[n.STATUS] == res.end.status
        assert np.array_equal(loaded.maps[key], res.start.truth)
        robots = loaded.robots[loaded.robots[n.RUN] == key].sort_values(n.ROBOT)
        assert list(zip(robots[n.GOAL_X], robots[n.GOAL_Y], strict=True)) == list(res.start.goals)
        assert robots[n.ROBOT_ID].tolist() == list(res.start.robot_ids)
        # actions at steps 0..T-1 as yielded; none at T
        s = loaded.steps[loaded.steps[n.RUN] == key]
        for rec in res.steps:
            for rs in rec.robots:
                row = s[(s[n.STEP] == rec.step) & (s[n.ROBOT] == rs.robot)]
                assert row[n.ACTION].iloc[0] == rs.action
        assert s[s[n.STEP] == res.end.steps][n.ACTION].isna().all()


def test_conflicts_and_planner_tables_match_the_events(recorded) -> None:
    root, results = recorded
    loaded = load_many([root])
    for key, res in results.items():
        c = loaded.conflicts[loaded.conflicts[n.RUN] == key]
        want = [(rec.step, e.kind, e.higher, e.lower, e.target) for rec in res.steps for e in rec.conflicts]
        got = list(zip(c[n.STEP], c[n.TYPE], c[n.HIGHER], c[n.LOWER], c[n.TARGET], strict=True))
        assert got == want
        p = loaded.planner[loaded.planner[n.RUN] == key].set_index([n.STEP, n.ROBOT])
        for rec in res.steps:
            for rs in rec.robots:
                if rs.keys is not None:
                    assert p.loc[(rec.step, rs.robot), n.EXPANSIONS] == rs.keys.expansions
                    assert p.loc[(rec.step, rs.robot), n.KM] == rs.keys.km


def test_collision_counts_equal_the_validator_on_the_planners_trajectories(recorded) -> None:
    root, results = recorded
    a = analyze(load_many([root]))
    rt = a.run_table.set_index(n.RUN)
    total = 0
    for key, res in results.items():
        sc = load_scenario(res.start.scenario)
        want = validate(res.trajectories, sc.obstacles(), sc.model).counts()
        got = {k: int(rt.loc[key, n.collision_col(k)]) for k in VIOLATION_KINDS}
        assert got == want, key
        total += sum(want.values())
    assert total > 0, "the scenes should include some collisions (naive planner), or this test proves little"


def test_robot_metrics_of_a_recorded_run_by_hand(recorded) -> None:
    root, results = recorded
    a = analyze(load_many([root / "paper_demo-mrdstar.rrd"]))
    res = results["paper_demo-mrdstar"]
    for i, traj in enumerate(res.trajectories):
        row = a.robot_table[a.robot_table[n.ROBOT] == i].iloc[0]
        length = sum(float(np.hypot(b[0] - c[0], b[1] - c[1])) for c, b in itertools.pairwise(traj))
        goal = res.start.goals[i]
        assert row[n.LENGTH] == pytest.approx(length)
        assert row[n.DEVIATION] == pytest.approx(
            length - float(np.hypot(goal[0] - traj[0][0], goal[1] - traj[0][1]))
        )
        assert row[n.MOVES] == sum(1 for c, b in itertools.pairwise(traj) if c != b)
    assert bool(a.run_table.iloc[0][n.SUCCESS]) == (res.end.status == "solved")


# ---- bad inputs ----------------------------------------------------------------------------------------
def _plain_rerun(path: Path) -> None:
    rec = rr.RecordingStream("someone-else", recording_id="plain")
    rec.save(str(path))
    rec.set_time("step", sequence=0)
    rec.log("/world/robots", rr.Points2D([[1.5, 2.5]]))
    rec.disconnect()


def _future_schema(path: Path) -> None:
    rec = rr.RecordingStream("mrd", recording_id="future")
    rec.save(str(path))
    rec.send_property("mrd", rr.AnyValues(schema_version=np.int64(99), scenario="x", status="solved"))
    rec.disconnect()


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda p, good: p.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2]), "truncated"),
        (lambda p, good: p.write_bytes(good.read_bytes()[:-40]), "truncated"),
        (lambda p, good: p.write_bytes(np.random.default_rng(0).bytes(4096)), "not a readable"),
        (lambda p, good: p.write_bytes(b""), "not a readable"),
        (lambda p, good: _plain_rerun(p), "not an mrd recording"),
        (lambda p, good: _future_schema(p), "schema version 99"),
    ],
)
def test_bad_files_raise_a_recording_error_naming_the_file(
    recorded, tmp_path: Path, make, reason: str
) -> None:
    root, _ = recorded
    bad = tmp_path / "bad.rrd"
    make(bad, root / "paper_cst1-ne-mrdstar.rrd")
    with pytest.raises(RecordingError, match=reason) as info:
        load_run(bad)
    assert str(bad) in str(info.value) and info.value.file == str(bad)


def test_a_directory_with_one_bad_file_skips_and_reports_it(recorded, tmp_path: Path) -> None:
    root, results = recorded
    for f in root.glob("*.rrd"):
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "broken.rrd").write_bytes(b"RRF2" + os.urandom(300))
    loaded = load_many([tmp_path])
    assert len(loaded) == len(results)
    assert [e.file for e in loaded.skipped] == [str(tmp_path / "broken.rrd")]
    a = analyze_files([*sorted(tmp_path.glob("*.rrd"))], workers=2, batch_size=4)  # parallel path too
    assert len(a.run_table) == len(results) and len(a.skipped) == 1


# ---- command line --------------------------------------------------------------------------------------
def test_cli_json_has_the_promised_fields(recorded) -> None:
    root, results = recorded
    r = runner.invoke(app, ["analyze", str(root / "paper_cst1-ne-naive.rrd"), "--format", "json"])
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    (one,) = doc["runs"]
    for key in (
        "file",
        "scenario",
        "planner",
        "success",
        "makespan",
        "sum_of_costs",
        "collisions",
        "deadlocks",
        "robots",
    ):
        assert key in one
    res = results["paper_cst1-ne-naive"]
    sc = load_scenario("paper/cst1-ne")
    want = validate(res.trajectories, sc.obstacles(), sc.model).counts()
    assert {k: one["collisions"][k] for k in ("vertex", "swap", "diagonal_crossing", "obstacle")} == {
        k: want[k] for k in ("vertex", "swap", "diagonal_crossing", "obstacle")
    }
    assert [rb["id"] for rb in one["robots"]] == list(res.start.robot_ids)
    assert all({"id", "reached", "moves", "waits", "length", "deviation"} <= set(rb) for rb in one["robots"])
    assert all({"kind", "step", "robots"} <= set(d) for d in one["deadlocks"])


def test_cli_single_corrupt_file_is_a_one_line_error(tmp_path: Path) -> None:
    bad = tmp_path / "x.rrd"
    bad.write_bytes(os.urandom(1000))
    r = runner.invoke(app, ["analyze", str(bad)])
    assert r.exit_code == 2
    assert r.stderr.startswith("error: ") and str(bad) in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr + r.stdout


def test_cli_directory_with_a_corrupt_file_warns_and_analyses_the_rest(recorded, tmp_path: Path) -> None:
    root, results = recorded
    for f in root.glob("*.rrd"):
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "broken.rrd").write_bytes(os.urandom(1000))
    out = tmp_path / "tables"
    r = runner.invoke(app, ["analyze", str(tmp_path), "--format", "json", "--out", str(out)])
    assert r.exit_code == 0, r.stderr
    assert "warning: skipped" in r.stderr and "broken.rrd" in r.stderr
    doc = json.loads(r.stdout)
    assert len(doc["runs"]) == len(results) and doc["skipped"][0]["file"].endswith("broken.rrd")
    import pandas as pd

    runs = pd.read_parquet(out / "run_metrics.parquet")
    assert len(runs) == len(results)
    assert {"steps", "robot_metrics", "deadlocks", "collisions"} <= {p.stem for p in out.glob("*.parquet")}


def test_cli_compare_shows_both_planners(recorded, tmp_path: Path) -> None:
    root, _ = recorded
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    shutil.copy(root / "paper_cst1-ne-mrdstar.rrd", a)
    shutil.copy(root / "paper_cst1-ne-naive.rrd", b)
    r = runner.invoke(app, ["compare", str(a), str(b)])
    assert r.exit_code == 0, r.stderr
    assert "Table 3" in r.stdout and "Table 4" in r.stdout and "mrdstar" in r.stdout and "naive" in r.stdout
    r = runner.invoke(app, ["compare", str(a), str(b), "--format", "json"])
    doc = json.loads(r.stdout)
    assert {row["robot"] for row in doc["length"]} == {"R1", "R2"}


def test_compare_refuses_a_side_with_several_planners_or_repeated_runs(recorded, tmp_path: Path) -> None:
    from mrd.analysis.report import compare

    from mrd.errors import MrdError

    root, _ = recorded
    both = analyze_files(sorted(root.glob("*.rrd")))  # mrdstar and naive runs
    one = analyze_files([root / "paper_cst1-ne-mrdstar.rrd"])
    with pytest.raises(MrdError, match=r"all holds runs of 2 planners \(mrdstar, naive\).*--planners A,B"):
        compare(both, one, names=("all", "one"))
    with pytest.raises(MrdError, match=r"all holds runs of 2 planners"):
        compare(one, both, names=("one", "all"))
    # the same recording twice: one planner, but two runs of one scenario and seed
    twice = tmp_path / "twice"
    twice.mkdir()
    for stem in ("a", "b"):
        shutil.copy(root / "paper_cst1-ne-naive.rrd", twice / f"{stem}.rrd")
    dup = analyze_files(sorted(twice.glob("*.rrd")))
    seed = load_scenario("paper/cst1-ne").seed
    with pytest.raises(MrdError, match=rf"twice holds 2 runs of scenario paper/cst1-ne seed {seed}:"):
        compare(one, dup, names=("one", "twice"))
    # the command line: one line, exit 2, pointing to --planners
    r = runner.invoke(app, ["compare", str(root), str(twice)])
    assert r.exit_code == 2
    assert r.stderr.startswith("error: ") and len(r.stderr.strip().splitlines()) == 1
    assert "--planners A,B" in r.stderr and "Traceback" not in r.stderr + r.stdout


@pytest.mark.parametrize("command", ["analyze", "compare"])
def test_cli_out_naming_a_file_is_a_one_line_error(recorded, tmp_path: Path, command: str) -> None:
    import subprocess
    import sys

    root, _ = recorded
    a, b = tmp_path / "a", tmp_path / "b"
    for folder, planner in ((a, "mrdstar"), (b, "naive")):
        folder.mkdir()
        shutil.copy(root / f"paper_cst1-ne-{planner}.rrd", folder)
    target = tmp_path / "taken.txt"
    target.write_text("not a folder")
    args = [str(a)] if command == "analyze" else [str(a), str(b)]
    for out in (target, target / "sub"):  # the folder itself, or a parent of it, is a file
        r = subprocess.run(
            [sys.executable, "-c", "from mrd.cli import main; main()", command, *args, "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and str(target) in lines[0], r.stderr
        assert "Traceback" not in r.stderr + r.stdout
    assert target.read_text() == "not a folder"
