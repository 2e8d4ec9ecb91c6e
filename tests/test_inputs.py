"""Run settings and declarative inputs (issue 22, items 4 and 7).

One rule per run setting (``mrd.settings.RunSettings``) for a TOML scenario, a batch spec, the command line
and code alike; the settings travel from the scenario to the run's start event, the recording's properties
and the batch rows under the same names; the planner help lists the registry, plugins included.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from mrd.batch.plan import plan_runs
from mrd.batch.spec import SpecError, load_spec
from mrd.errors import MrdError, ScenarioError
from mrd.scenario import RobotSpec, Scenario
from mrd.scenario_files import load_scenario, read_scenario
from mrd.settings import SETTING_NAMES, RunSettings, SettingError

REPO = Path(__file__).resolve().parent.parent
PLUGIN_PLANNERS = ("test-slow", "test-raise", "test-sleep", "test-hang", "test-kill")
"""What tests/batch_plugins.py registers (its docstring)."""

# Values each setting must refuse, and values it must take (by hand, from docs/scenario-format.md).
BAD: dict[str, list[Any]] = {
    "cost": ["manhattan", "", 3, True],
    "corner_cutting": ["yes", 1],
    "connectivity": [6, 0, "8", True, 2.0],
    "sensing_radius": [0, -1, 2.5, "3", False],
    "max_steps": [0, -5, 2.5, "10"],
}
GOOD: dict[str, list[Any]] = {
    "cost": ["unit", "octile"],
    "corner_cutting": [True, False],
    "connectivity": [4, 8],
    "sensing_radius": [1, 7],
    "max_steps": [1, 1000],
}
SCENE = """name = "t"
{setting}
[map]
rows = ["....", "....", "...."]
[[robots]]
start = [0, 0]
goal = [3, 2]
"""


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return json.dumps(value) if isinstance(value, str) else repr(value)


def scene_file(tmp_path: Path, key: str, value: Any) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(SCENE.format(setting=f"{key} = {toml_value(value)}"))
    return p


def spec_file(tmp_path: Path, key: str, value: Any) -> Path:
    p = tmp_path / "b.toml"
    p.write_text(f'scenarios = ["paper/cst1-ne"]\nplanners = ["naive"]\n{key} = {toml_value(value)}\n')
    return p


@pytest.mark.parametrize(("key", "value"), [(k, v) for k, vs in BAD.items() for v in vs])
def test_every_input_refuses_a_bad_setting_by_the_same_rule(tmp_path: Path, key: str, value: Any) -> None:
    with pytest.raises(SettingError) as direct:
        RunSettings(**{key: value})
    assert direct.value.key == key
    with pytest.raises(ScenarioError) as scene:
        read_scenario(scene_file(tmp_path, key, value))
    assert str(scene.value).startswith(f"{tmp_path / 's.toml'}: {key} must be "), scene.value
    with pytest.raises(SpecError) as spec:
        load_spec(spec_file(tmp_path, key, value))
    assert spec.value.key == key and str(spec.value).startswith(f"{tmp_path / 'b.toml'}: {key}: must be ")


@pytest.mark.parametrize(("key", "value"), [(k, v) for k, vs in GOOD.items() for v in vs])
def test_every_input_takes_a_good_setting_to_the_same_run(tmp_path: Path, key: str, value: Any) -> None:
    assert getattr(RunSettings(**{key: value}), key) == value
    assert getattr(read_scenario(scene_file(tmp_path, key, value)).settings, key) == value
    tasks = plan_runs(load_spec(spec_file(tmp_path, key, value)), tmp_path / "out").tasks
    assert [getattr(t.scenario.settings, key) for t in tasks] == [value]


def test_settings_given_one_by_one_replace_those_of_settings() -> None:
    base = RunSettings(cost="octile", max_steps=40, seed=2)
    sc = Scenario("t", [[0, 0, 0]], (RobotSpec("R1", (0, 0), (2, 0)),), settings=base, max_steps=60)
    assert sc.settings == RunSettings(cost="octile", max_steps=60, seed=2)
    assert (sc.cost, sc.max_steps, sc.seed, sc.connectivity) == ("octile", 60, 2, 8)
    again = replace(sc, seed=5)  # dataclasses.replace keeps working with a single setting
    assert again.settings == RunSettings(cost="octile", max_steps=60, seed=5)
    assert sc.with_settings(connectivity=4).model.connectivity == 4
    assert sc.with_settings(max_steps=None) is sc  # None: keep


def test_a_bad_setting_names_the_scenario() -> None:
    sc = load_scenario("paper/demo")
    with pytest.raises(ScenarioError, match=r"demo\.toml: max_steps must be at least 1, got 0$"):
        sc.with_settings(max_steps=0)


def test_the_settings_travel_to_the_start_event_the_recording_and_the_batch_rows(tmp_path: Path) -> None:
    from mrd.analysis.load import load_run
    from mrd.recorders import RerunRecorder, record_run

    from mrd.batch.worker import execute
    from mrd.simulate import iter_run

    sc = load_scenario("paper/cst1-ne").with_settings(connectivity=4, max_steps=37, seed=3, cost="octile")
    start = next(iter_run(sc, "naive"))
    assert start.settings == sc.settings
    rrd = tmp_path / "r.rrd"
    record_run(iter_run(sc, "naive"), RerunRecorder(rrd, detail="summary"))
    info = load_run(rrd).info
    assert {k: info[k] for k in SETTING_NAMES} == sc.settings.as_dict()
    spec = tmp_path / "b.toml"
    spec.write_text(
        'scenarios = ["paper/cst1-ne"]\nplanners = ["naive"]\nseeds = [3]\nconnectivity = 4\n'
        'max_steps = 37\ncost = "octile"\ndetail = "none"\n'
    )
    (task,) = plan_runs(load_spec(spec), tmp_path / "out").tasks
    row = execute(task)
    assert row["status"] == "ok"
    assert {k: row[k] for k in SETTING_NAMES} == sc.settings.as_dict()


def _mrd(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    full = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]), **env}
    cmd = [sys.executable, "-m", "mrd", *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=full, timeout=300, check=False)


@pytest.mark.parametrize("command", ["run", "record"])
def test_the_planner_help_lists_the_registry_and_plugins(command: str) -> None:
    from mrd.simulate import PLANNERS

    out = _mrd(command, "--help", MRD_PLANNER_PLUGINS="tests.batch_plugins")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    first = next(k for k, x in enumerate(lines) if x.lstrip().startswith("--planner"))
    text = lines[first].strip()
    for x in lines[first + 1 :]:  # the option's help, wrapped onto indented lines (words split at '-')
        if x.lstrip().startswith("-") or not x.startswith("    "):
            break
        text += x.strip() if text.endswith("-") else " " + x.strip()
    listed = text.split("One of:")[1].split("(plugins")[0]
    # a set: another test in this process may already have registered the plugins into PLANNERS
    assert [n.strip() for n in listed.split(",")] == sorted({*PLANNERS, *PLUGIN_PLANNERS})


def test_scenarios_planners_lists_the_builtin_and_plugin_planners() -> None:
    from mrd.simulate import PLANNERS

    out = _mrd("scenarios", "--planners", MRD_PLANNER_PLUGINS="tests.batch_plugins")
    assert out.returncode == 0, out.stderr
    names = out.stdout.split()  # one per line, sorted: mrd's own (docs/batch.md) and every plugin planner
    assert names == sorted(names) and len(names) == len(set(names))
    assert {"mrdstar", "mrdstar-paper", "mrdstar-no-escape", "naive", *PLUGIN_PLANNERS} <= set(names)
    assert set(PLANNERS) <= set(names)


def test_the_command_line_checks_a_setting_by_the_same_rule() -> None:
    out = _mrd("run", "paper/demo", "--cost", "manhattan")
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "must be 'unit' or 'octile', not 'manhattan'" in out.stderr


def test_an_unknown_planner_reads_the_same_everywhere(tmp_path: Path) -> None:
    from mrd.simulate import make_planner

    with pytest.raises(MrdError) as code:
        make_planner("astar9000", load_scenario("paper/demo"))
    spec = tmp_path / "b.toml"
    spec.write_text('scenarios = ["paper/cst1-ne"]\nplanners = ["astar9000"]\n')
    with pytest.raises(SpecError) as in_spec:
        load_spec(spec)
    cli = _mrd("run", "paper/demo", "--planner", "astar9000")
    expected = "unknown planner 'astar9000' (known: mrdstar, "
    assert str(code.value).startswith(expected)
    assert str(in_spec.value).startswith(f"{spec}: planners[0]: {expected}")
    assert cli.stderr.startswith(f"error: {expected}")
