"""``mrd batch`` (issue 6): spec validation, run ids, resumability after SIGKILL, fault isolation, Dask.

Fault tests use the misbehaving planners of ``tests/batch_plugins.py``, loaded as a spec plugin.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from mrd.analysis.from_events import RunCollector
from typer.testing import CliRunner

from mrd.batch.frames import run_metrics_row
from mrd.batch.plan import plan_runs, run_id
from mrd.batch.results import ERROR, OK, TIMING_COLUMNS, load_results, result_path, write_result
from mrd.batch.runner import run_batch
from mrd.batch.spec import SpecError, load_spec
from mrd.errors import MrdError
from mrd.scenario_files import load_scenario, movingai_scenario

REPO = Path(__file__).resolve().parents[1]
MOVINGAI = REPO.parent / "shared" / "benchmarks" / "movingai"
SCENES = ["paper/cst1-ne", "paper/cst2-e", "paper/demo"]
CLI = [sys.executable, "-c", "from mrd.cli import main; main()"]


def write_spec(folder: Path, body: str, name: str = "spec.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    p.write_text(textwrap.dedent(body), encoding="utf-8")
    return p


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(REPO), e.get("PYTHONPATH", "")])
    return e


def invoke(*args: str) -> Any:
    from mrd.cli import _register, app

    _register()
    return CliRunner().invoke(app, list(args))


# ---- spec validation -----------------------------------------------------------------------------------
GOOD = 'scenarios = ["paper/cst1-ne"]\nplanners = ["mrdstar"]\n'

BAD_SPECS = [
    ('scenarios = ["paper/cst1-ne"]\nplanners = ["mrdstar"]\ncolour = 3\n', "colour", "unknown key"),
    ('scenarios = ["paper/cst1-ne"]\n', "planners", "missing"),
    ('planners = ["mrdstar"]\n', "scenarios", "missing"),
    ('scenarios = ["paper/cst1-ne"]\nplanners = "mrdstar"\n', "planners", "must be a list"),
    (
        'scenarios = ["paper/cst1-ne"]\nplanners = ["mrdstar", "astar9000"]\n',
        "planners[1]",
        "unknown planner 'astar9000'",
    ),
    ('scenarios = ["paper/cst1-ne"]\nplanners = ["naive", "naive"]\n', "planners[1]", "twice"),
    (GOOD + "seeds = [1, true]\n", "seeds", "must be a list of integers"),
    (GOOD + "seeds = [1, 1]\n", "seeds", "duplicates"),
    (GOOD + 'cost = "manhattan"\n', "cost", "'unit' or 'octile'"),
    (GOOD + 'corner_cutting = "yes"\n', "corner_cutting", "true or false"),
    (GOOD + "sensing_radius = 0\n", "sensing_radius", "integer >= 1"),
    (GOOD + "max_steps = 2.5\n", "max_steps", "integer >= 1"),
    (GOOD + "time_limit = 0\n", "time_limit", "seconds > 0"),
    (GOOD + 'time_limit = "1m"\n', "time_limit", "seconds > 0"),
    (GOOD + 'detail = "verbose"\n', "detail", "'none' or 'summary'"),
    (GOOD + 'plugins = ["no_such_plugin_module_xyz"]\n', "plugins[0]", "cannot import plugin"),
    (GOOD + 'plugins = ["missing_plugin.py"]\n', "plugins[0]", "no such plugin file"),
    (
        'scenarios = ["nosuchsuite"]\nplanners = ["mrdstar"]\n',
        "scenarios[0]",
        "no built-in scenario or suite",
    ),
    (
        'scenarios = ["paper/cst9-*"]\nplanners = ["mrdstar"]\n',
        "scenarios[0]",
        "no built-in scenario or suite",
    ),
    (
        'scenarios = ["scenes/missing.toml"]\nplanners = ["mrdstar"]\n',
        "scenarios[0]",
        "no such scenario file",
    ),
    ('scenarios = ["scenes/*.toml"]\nplanners = ["mrdstar"]\n', "scenarios[0]", "no scenario file matches"),
    ('scenarios = []\nplanners = ["mrdstar"]\n', "scenarios", "non-empty list"),
    ('scenarios = [3]\nplanners = ["mrdstar"]\n', "scenarios[0]", "a string or a table"),
    (
        'scenarios = [{builtin = "paper", file = "a.toml"}]\nplanners = ["mrdstar"]\n',
        "scenarios[0]",
        "exactly one",
    ),
    (
        'scenarios = [{builtin = "paper", seed = 3}]\nplanners = ["mrdstar"]\n',
        "scenarios[0].seed",
        "unknown key",
    ),
    (
        'scenarios = [{map = "m.map", scen = "s.scen"}]\nplanners = ["mrdstar"]\n',
        "scenarios[0]",
        "missing agents",
    ),
    (
        'scenarios = [{map = "nope.map", scen = "s.scen", agents = 2}]\nplanners = ["mrdstar"]\n',
        "scenarios[0].map",
        "no such file",
    ),
    (
        'scenarios = [{map = "m.map", scen = "s.scen", agents = [2, 0]}]\nplanners = ["mrdstar"]\n',
        "scenarios[0].agents",
        "positive integer",
    ),
    (
        'scenarios = [{map = "m.map", scen = "s.scen", agents = [2, 50]}]\nplanners = ["mrdstar"]\n',
        "scenarios[0].agents",
        "asks for 50 agents but",
    ),
    (
        'scenarios = [{map = "$MRD_TEST_UNSET_VAR/m.map", scen = "s.scen", agents = 1}]\n'
        'planners = ["mrdstar"]\n',
        "scenarios[0].map",
        "not set",
    ),
    ("scenarios = [\n", "", "not valid TOML"),
    ('scenarios = ["broken.toml"]\nplanners = ["mrdstar"]\n', "scenarios[0]", "robots"),
]


def _movingai_files(folder: Path) -> None:
    (folder / "m.map").write_text("type octile\nheight 3\nwidth 4\nmap\n....\n.@..\n....\n")
    rows = ["version 1"] + [f"0\tm.map\t4\t3\t{x}\t0\t{x}\t2\t2" for x in (0, 2, 3)]
    (folder / "s.scen").write_text("\n".join(rows) + "\n")
    (folder / "broken.toml").write_text('[map]\nrows = ["..."]\n')


@pytest.mark.parametrize(("body", "key", "message"), BAD_SPECS)
def test_spec_errors_name_the_file_and_the_key(tmp_path: Path, body: str, key: str, message: str) -> None:
    _movingai_files(tmp_path)
    (tmp_path / "scenes").mkdir()
    path = write_spec(tmp_path, body)
    os.environ.pop("MRD_TEST_UNSET_VAR", None)
    with pytest.raises(SpecError) as info:
        plan_runs(load_spec(path), tmp_path / "out")
    text = str(info.value)
    assert text.startswith(f"{path}: "), text
    if key:
        assert f": {key}: " in text, text
    assert message in text, text


def test_unknown_planner_error_lists_known_planners_and_cli_exits_2(tmp_path: Path) -> None:
    path = write_spec(tmp_path, 'scenarios = ["paper/cst1-ne"]\nplanners = ["pymapf-nonexistent"]\n')
    result = invoke("batch", str(path), "--out", str(tmp_path / "out"))
    assert result.exit_code == 2
    assert "planners[0]: unknown planner 'pymapf-nonexistent' (known: " in result.output
    assert "mrdstar" in result.output
    assert not (tmp_path / "out").exists()  # nothing ran, nothing was created


def test_spec_sources_expand_relative_to_the_spec_file(tmp_path: Path) -> None:
    _movingai_files(tmp_path)
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    for i in range(2):
        (scenes / f"s{i}.toml").write_text(
            f'name = "mine/s{i}"\n[map]\nrows = ["....", "...."]\n'
            f"[[robots]]\nstart = [0, {i}]\ngoal = [3, {i}]\n"
        )
    path = write_spec(
        tmp_path / "specs",
        """\
        scenarios = ["paper/cst1-n*", "../scenes/*.toml",
                     {map = "../m.map", scen = "../s.scen", agents = [1, 3]}]
        planners = ["mrdstar", "naive"]
        seeds = [1, 2]
        max_steps = 50
        detail = "none"
    """,
    )
    plan = plan_runs(load_spec(path), tmp_path / "out")
    names = sorted({t.scenario.name for t in plan.tasks})
    assert names == ["mine/s0", "mine/s1", "paper/cst1-ne", "paper/cst1-nw", "s-1", "s-3"]
    assert len(plan.tasks) == 6 * 2 * 2
    assert {t.scenario.max_steps for t in plan.tasks} == {50}
    assert {t.scenario.seed for t in plan.tasks} == {1, 2}
    assert all(t.rrd is None for t in plan.tasks)
    assert {t.map_name for t in plan.tasks if t.scenario.name.startswith("s-")} == {"m"}


# ---- ids -----------------------------------------------------------------------------------------------
def test_run_ids_are_stable_and_depend_on_every_input() -> None:
    sc = load_scenario("paper/cst1-ne")
    a = run_id(sc, "mrdstar")
    assert a == run_id(load_scenario("paper/cst1-ne"), "mrdstar")
    assert len(a) == 12 and int(a, 16) >= 0
    from dataclasses import replace

    others = {
        run_id(sc, "naive"),
        run_id(replace(sc, seed=sc.seed + 1), "mrdstar"),
        run_id(replace(sc, max_steps=sc.max_steps + 1), "mrdstar"),
        run_id(replace(sc, name="paper/other"), "mrdstar"),
        run_id(sc, "mrdstar", version="9.9.9"),
    }
    assert a not in others and len(others) == 5
    # it does not depend on the process (no hash(), no dict order)
    code = (
        "from mrd.batch.plan import run_id; from mrd.scenario_files import load_scenario; "
        "print(run_id(load_scenario('paper/cst1-ne'), 'mrdstar'))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**env(), "PYTHONHASHSEED": "12345"},
    )
    assert out.stdout.strip() == a


def test_run_id_follows_the_documented_recipe() -> None:
    # docs/batch.md "Run ids": the canonical JSON is written out by hand here (sorted keys, no spaces),
    # so that changing the recipe silently (which would make every old result look new) fails this test
    import hashlib

    import numpy as np

    from mrd.scenario import RobotSpec, Scenario

    sc = Scenario(
        name="test/inline",
        truth=np.array([[0, 1, 0], [0, 0, 2]], dtype=np.uint8),
        robots=(RobotSpec("R1", (0, 0), (2, 0)), RobotSpec("R2", (0, 1), (1, 1))),
        cost="octile",
        corner_cutting=True,
        connectivity=4,
        sensing_radius=2,
        max_steps=40,
        seed=7,
    )
    cells = hashlib.sha256(bytes([0, 1, 0, 0, 0, 2])).hexdigest()  # uint8 cells, row by row ([y, x])
    canonical = (
        '{"connectivity":4,"corner_cutting":true,"cost":"octile","extra":{},'
        '"max_steps":40,"mrd":"0.0.0-test","planner":"mrdstar",'
        '"robots":[["R1",0,0,2,0],["R2",0,1,1,1]],"scenario":"test/inline","seed":7,"sensing_radius":2,'
        f'"truth":[2,3,"{cells}"]}}'
    )
    want = hashlib.sha256(canonical.encode("utf-8")).hexdigest()[:12]
    assert run_id(sc, "mrdstar", version="0.0.0-test") == want


def test_movingai_ids_depend_on_agents(tmp_path: Path) -> None:
    m, s = MOVINGAI / "maps" / "random-32-32-10.map", MOVINGAI / "scen" / "random-32-32-10-random-1.scen"
    if not m.is_file():
        pytest.skip("MovingAI benchmark files not present")
    ids = {run_id(movingai_scenario(m, s, k), "mrdstar") for k in (10, 20, 40)}
    assert len(ids) == 3


# ---- the tables a batch row is computed from ------------------------------------------------------------
@pytest.mark.parametrize(
    ("scene", "planner"),
    [
        ("paper/demo", "naive"),
        ("paper/five-robots-one-cell", "mrdstar"),
        ("deadlock/strip-3-head-on", "mrdstar"),
    ],
)
def test_event_tables_equal_what_analysis_reads_from_the_recording(
    tmp_path: Path, scene: str, planner: str
) -> None:
    from mrd.analysis.load import load_many
    from mrd.analysis.report import analyze_files
    from mrd.recorders.base import record_run
    from mrd.recorders.rerun_recorder import RerunRecorder

    from mrd.simulate import iter_run

    sc = load_scenario(scene)
    rrd = tmp_path / "r.rrd"
    c = RunCollector()
    record_run(c.observe(iter_run(sc, planner)), RerunRecorder(rrd, detail="standard"))
    lo = c.tables("r", sc.connectivity, str(rrd))
    back = load_many([rrd])
    assert not back.skipped
    pd.testing.assert_frame_equal(lo.steps, back.steps)
    pd.testing.assert_frame_equal(lo.robots, back.robots)
    pd.testing.assert_frame_equal(lo.conflicts, back.conflicts)
    pd.testing.assert_frame_equal(lo.escapes, back.escapes)
    row = run_metrics_row(lo)
    want = analyze_files([rrd]).run_table.iloc[0].to_dict()
    compared = 0
    for k, v in row.items():
        if k in want:
            w = None if pd.isna(want[k]) else want[k]
            assert v == w or (isinstance(v, float) and abs(v - w) < 1e-9), (k, v, w)
            compared += 1
    assert compared >= 20
    if planner == "naive":
        assert row["collisions"] > 0  # demo with the naive planner collides: the comparison is not vacuous


# ---- a small batch -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_batch(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("small")
    spec = write_spec(
        folder,
        f"""\
        name = "small"
        scenarios = {SCENES!r}
        planners = ["mrdstar", "naive"]
        detail = "summary"
    """.replace("'", '"'),
    )
    out = folder / "out"
    report = run_batch(load_spec(spec), out, workers=2)
    assert report.exit_code == 0, report.results[["scenario", "planner", "status", "error"]]
    return spec, out


def test_small_batch_writes_one_row_and_one_recording_per_run(small_batch: tuple[Path, Path]) -> None:
    from mrd.analysis.report import analyze_files

    _, out = small_batch
    df = load_results(out)
    assert len(df) == len(SCENES) * 2
    assert sorted(df["scenario"].unique()) == sorted(SCENES)
    assert set(df["status"]) == {OK}
    assert set(df["outcome"]) <= {"solved", "max_steps", "stuck"}
    assert df["run_id"].is_unique
    assert sorted(p.stem for p in (out / "results").glob("*.parquet")) == sorted(df["run_id"])
    # recordings are named <scenario>-<planner>-s<seed>-<run id>.rrd
    names = {f"{r.scenario.replace('/', '-')}-{r.planner}-s{r.seed}-{r.run_id}.rrd" for r in df.itertuples()}
    assert {p.name for p in (out / "runs").glob("*.rrd")} == names
    assert set(df["rrd"]) == {f"runs/{name}" for name in names}
    assert (df["wall_time_s"] > 0).all()
    # a batch row agrees with `mrd analyze` on its recording
    a = analyze_files(sorted((out / "runs").glob("*.rrd"))).run_table
    a = a.set_index(a["run"].str.rsplit("-", n=1).str[1])  # the run id ends the file name
    for row in df.to_dict("records"):
        got = a.loc[row["run_id"]]
        for col in (
            "success",
            "steps",
            "makespan",
            "sum_of_costs",
            "collisions",
            "collisions_vertex",
            "collisions_diagonal_crossing",
            "stalls",
            "livelocks",
            "revisits",
        ):
            assert (pd.isna(row[col]) and pd.isna(got[col])) or row[col] == got[col], (row["scenario"], col)
        assert row["deadlocks"] == row["stalls"] + row["livelocks"] + row["revisits"]
    naive_demo = df[(df["scenario"] == "paper/demo") & (df["planner"] == "naive")].iloc[0]
    assert naive_demo["collisions"] > 0


def test_rerun_skips_done_runs_and_retry_failed_redoes_only_failed(small_batch: tuple[Path, Path]) -> None:
    spec, out = small_batch
    parts = sorted((out / "results").glob("*.parquet"))
    before = {p.name: p.stat().st_mtime_ns for p in parts}
    result = invoke("batch", str(spec), "--out", str(out))
    assert result.exit_code == 0, result.output
    assert "ran 0 now, 6 were already done" in result.output
    assert {p.name: p.stat().st_mtime_ns for p in parts} == before
    # mark one run failed: a plain rerun keeps it (exit 1), --retry-failed redoes only it
    victim = load_results(out).iloc[0].to_dict()
    write_result(out, {**victim, "status": ERROR, "error": "simulated", "success": None})
    before = {p.name: p.stat().st_mtime_ns for p in parts}
    result = invoke("batch", str(spec), "--out", str(out))
    assert result.exit_code == 1
    assert {p.name: p.stat().st_mtime_ns for p in parts} == before
    result = invoke("batch", str(spec), "--out", str(out), "--retry-failed", "--workers", "1")
    assert result.exit_code == 0, result.output
    assert "ran 1 now, 5 were already done" in result.output
    after = {p.name: p.stat().st_mtime_ns for p in parts}
    changed = [k for k in after if after[k] != before[k]]
    assert changed == [f"{victim['run_id']}.parquet"]
    assert load_results(out).set_index("run_id").loc[victim["run_id"], "status"] == OK


# ---- SIGKILL mid-batch, then resume --------------------------------------------------------------------
def test_killed_batch_resumes_without_redoing_finished_runs(tmp_path: Path) -> None:
    scenes = [f"paper/cst{k}-{d}" for k in (2, 3) for d in ("n", "s", "e", "w", "ne", "nw")]
    spec = write_spec(
        tmp_path,
        f"""\
        scenarios = {scenes!r}
        planners = ["test-slow"]
        plugins = ["tests.batch_plugins"]
        detail = "summary"
    """.replace("'", '"'),
    )
    out, log = tmp_path / "out", tmp_path / "runs.log"
    e = {**env(), "MRD_TEST_RUN_LOG": str(log), "MRD_TEST_SLOW_DELAY": "0.08"}
    proc = subprocess.Popen(
        [*CLI, "batch", str(spec), "--out", str(out), "--workers", "2"],
        env=e,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 300  # a backstop for a loaded machine
        while len(list((out / "results").glob("*.parquet"))) < 3:
            assert proc.poll() is None, "the batch ended before it could be killed"
            assert time.monotonic() < deadline, "no result parts appeared"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (out / "results").glob("*.parquet")}
    assert 3 <= len(done) < len(scenes), "kill the batch mid-way"
    done_scenes = set(load_results(out)["scenario"])
    log.write_text("")
    r = subprocess.run(
        [*CLI, "batch", str(spec), "--out", str(out), "--workers", "2"],
        env=e,
        capture_output=True,
        text=True,
        timeout=900,  # a backstop: the resumed batch takes minutes on a saturated machine
    )
    assert r.returncode == 0, r.stdout + r.stderr
    df = load_results(out)
    assert len(df) == len(scenes) and set(df["status"]) == {OK}
    for name, (mtime, data) in done.items():  # finished parts were not rewritten
        p = out / "results" / name
        assert p.stat().st_mtime_ns == mtime and p.read_bytes() == data
    rerun = {line.split("\t")[0] for line in log.read_text().splitlines()}
    assert rerun == set(scenes) - done_scenes  # every unfinished run, and nothing else, ran again
    left = [*(out / "results").glob(".*.tmp"), *(out / "runs").glob(".*.tmp")]
    assert not left, left


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        out.extend(int(c) for c in text)
    return out


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[-1].split()[0]
    except OSError:
        return True
    return state == "Z"


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc to find the workers")
def test_workers_exit_when_the_driver_alone_is_killed(tmp_path: Path) -> None:
    """SIGKILL of the driver (not its process group) used to leave both workers running for minutes."""
    spec = write_spec(
        tmp_path,
        """\
        scenarios = ["paper/cst2-n", "paper/cst2-s", "paper/cst2-e", "paper/cst2-w"]
        planners = ["test-slow"]
        plugins = ["tests.batch_plugins"]
        detail = "summary"
    """,
    )
    e = {**env(), "MRD_TEST_SLOW_DELAY": "5"}
    proc = subprocess.Popen(
        [*CLI, "batch", str(spec), "--out", str(tmp_path / "out"), "--workers", "2"],
        env=e,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60
        while len(workers) < 2:
            assert proc.poll() is None, "the batch ended before it could be killed"
            assert time.monotonic() < deadline, "the workers did not start"
            kids = _children(proc.pid)
            workers = [c for c in kids if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text()]
            time.sleep(0.1)
        time.sleep(0.5)
        proc.kill()  # the driver only
        proc.wait()
        deadline = time.monotonic() + 10
        while not all(_gone(w) for w in workers):
            assert time.monotonic() < deadline, f"workers {workers} outlived their driver"
            time.sleep(0.1)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


# ---- faults --------------------------------------------------------------------------------------------
def test_failing_runs_are_isolated_and_reported(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the limit is wall time (the product's); 4 s leaves the two real runs room on a saturated machine,
    # and test-sleep's first step alone (6 s) goes past it
    monkeypatch.setenv("MRD_TEST_SLEEP_SECONDS", "6")
    spec = write_spec(
        tmp_path,
        """\
        scenarios = ["paper/cst1-ne"]
        planners = ["test-kill", "test-hang", "naive", "test-raise", "test-sleep", "mrdstar"]
        plugins = ["tests.batch_plugins"]
        time_limit = 4.0
        detail = "summary"
    """,
    )
    out = tmp_path / "out"
    report = run_batch(load_spec(spec), out, workers=2, hard_grace=2.0)
    assert report.exit_code == 1
    df = load_results(out).set_index("planner")
    assert df.loc["naive", "status"] == OK and df.loc["mrdstar", "status"] == OK
    assert df.loc["test-raise", "status"] == "error"
    assert "RuntimeError: boom from test-raise" in df.loc["test-raise", "error"]
    assert "batch_plugins.py" in df.loc["test-raise", "traceback"]
    assert df.loc["test-sleep", "status"] == "timeout"
    assert "time limit of 4 s" in df.loc["test-sleep", "error"]
    assert df.loc["test-hang", "status"] == "timeout"
    assert "worker was killed" in df.loc["test-hang", "error"]
    assert df.loc["test-kill", "status"] == "crashed"
    assert "exit code 17" in df.loc["test-kill", "error"]
    failed = df[df["status"] != OK]
    assert failed["success"].isna().all() and failed["makespan"].isna().all()
    assert report.counts == {"ok": 2, "error": 1, "timeout": 2, "crashed": 1}
    # failed runs leave no recording behind; ok runs do
    assert sorted(p.stem.rsplit("-", 1)[1] for p in (out / "runs").glob("*.rrd")) == sorted(
        df.loc[["naive", "mrdstar"], "run_id"]
    )


def test_a_run_whose_metrics_fail_after_recording_leaves_no_recording(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mrd.batch.frames as frames
    from mrd.batch.worker import execute

    spec = write_spec(tmp_path, 'scenarios = ["paper/cst1-ne"]\nplanners = ["naive"]\ndetail = "summary"\n')
    (task,) = plan_runs(load_spec(spec), tmp_path / "out").tasks
    assert task.rrd is not None
    rrd = Path(task.rrd)
    rrd.parent.mkdir(parents=True)
    seen: list[bool] = []

    def failing_metrics(lo: Any) -> dict[str, Any]:  # an injected fault in our own metrics step
        seen.append(rrd.is_file())
        raise ValueError("metrics exploded")

    monkeypatch.setattr(frames, "run_metrics_row", failing_metrics)
    row = execute(task)
    assert seen == [True]  # the recording was already renamed into place when the metrics failed
    assert row["status"] == ERROR and row["error"] == "ValueError: metrics exploded"
    assert row.get("rrd") is None and "failing_metrics" in row["traceback"]
    assert not rrd.exists() and list(rrd.parent.iterdir()) == []


def test_batch_out_naming_a_file_is_a_one_line_error(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, GOOD)
    target = tmp_path / "taken"
    target.write_text("not a folder")
    for out in (target, target / "sub"):
        for extra in ([], ["--dry-run"]) if out == target else ([],):
            r = subprocess.run(
                [*CLI, "batch", str(spec), "--out", str(out), "--workers", "1", *extra],
                env=env(),
                capture_output=True,
                text=True,
                timeout=120,
            )
            assert r.returncode == 2, r.stdout + r.stderr
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: ") and str(target) in lines[0], r.stderr
            assert "Traceback" not in r.stdout + r.stderr
    assert target.read_text() == "not a folder"
    with pytest.raises(MrdError, match="cannot create the output folder"):
        run_batch(load_spec(spec), target, workers=1)


def test_without_a_terminal_batch_prints_plain_progress_lines(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, GOOD)
    r = subprocess.run(
        [*CLI, "batch", str(spec), "--out", str(tmp_path / "out"), "--workers", "1"],
        env=env(),
        capture_output=True,  # stderr is a pipe, not a terminal: no progress bar
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    last = [line for line in r.stderr.splitlines() if line.startswith("progress: ")][-1]
    total = int(last.split()[1].split("/")[1])
    assert last.startswith(f"progress: {total}/{total} runs (ok {total}, failed 0)")


# ---- Dask ----------------------------------------------------------------------------------------------
def test_dask_cluster_gives_the_same_rows_as_the_local_pool(
    small_batch: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Dask's nannies set PYTHONHASHSEED in this process's own environment before they start a worker;
    # restored after the test, or every later warm-CLI call of this worker would differ from the server and
    # run cold. (setenv records the value before it, also "unset"; a delenv of an unset name records nothing.
    # "0" is what Dask treats as unset.)
    monkeypatch.setenv("PYTHONHASHSEED", os.environ.get("PYTHONHASHSEED", "0"))
    # CI installs mrd[cluster] and sets CI=...: there a missing Dask fails this test instead of skipping it
    if os.environ.get("CI"):
        import distributed
    else:
        distributed = pytest.importorskip("distributed")
    spec, local_out = small_batch
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=40,
    ) as cluster:
        report = run_batch(load_spec(spec), tmp_path / "out", scheduler=cluster.scheduler_address)
    assert report.exit_code == 0
    cols = [c for c in load_results(local_out).columns if c not in TIMING_COLUMNS]
    a = load_results(local_out)[cols].sort_values("run_id").reset_index(drop=True)
    b = load_results(tmp_path / "out")[cols].sort_values("run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)
    assert all(result_path(tmp_path / "out", i).is_file() for i in b["run_id"])
    assert len(list((tmp_path / "out" / "runs").glob("*.rrd"))) == len(b)


def test_workers_that_cannot_start_stop_the_batch_with_one_line(tmp_path: Path) -> None:
    plugin = tmp_path / "dies_in_workers.py"
    plugin.write_text(
        "import multiprocessing, os\n"
        "if multiprocessing.current_process().name != 'MainProcess':\n"
        "    os._exit(5)\n"
    )
    body = f'scenarios = ["paper/demo"]\nplanners = ["mrdstar"]\nplugins = ["{plugin}"]\n'
    spec = write_spec(tmp_path, body)
    r = subprocess.run([*CLI, "batch", str(spec), "--out", str(tmp_path / "o"), "-j", "1"],
                       env=env(), capture_output=True, text=True, timeout=300)  # fmt: skip
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    want = "error: worker processes fail to start: a worker exited with code 5 during its warm-up"
    assert r.returncode == 2 and errors == [want], r.stderr
