"""Scenario files: the documented format, and a clear error for each kind of bad input."""

from __future__ import annotations

from pathlib import Path

import pytest

from mrd.errors import MrdError, ScenarioError
from mrd.scenario import TRUTH_HIDDEN, TRUTH_KNOWN
from mrd.scenario_files import load_scenario, read_scenario

GOOD = """
name = "t"
cost = "octile"
[map]
rows = ["....", ".@?.", "...."]
[[robots]]
start = [0, 0]
goal = [3, 2]
[[robots]]
id = "B"
start = [3, 0]
goal = [0, 2]
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_good_scenario(tmp_path: Path) -> None:
    sc = read_scenario(write(tmp_path, GOOD))
    assert sc.name == "t" and sc.cost == "octile" and sc.sensing_radius == 3
    assert [r.id for r in sc.robots] == ["R1", "B"]
    assert sc.truth[1, 1] == TRUTH_KNOWN and sc.truth[1, 2] == TRUTH_HIDDEN
    assert sc.robots[0].start == (0, 0)  # [x, y]


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("goal = [3, 2]", "goal = [1, 1]", "on an obstacle"),
        ("goal = [3, 2]", "goal = [1, 2]\nstart = [9, 0]", ""),  # duplicate key: TOML error
        ("start = [3, 0]", "start = [4, 0]", "outside"),
        ("start = [3, 0]", "start = [0, 0]", "same start"),
        ("goal = [0, 2]", "goal = [3, 2]", "same goal"),
        ('cost = "octile"', 'cost = "octile"\ncolour = 1', "unknown key 'colour'"),
        ('cost = "octile"', "cost = 3", "cost must be a string"),
        ('cost = "octile"', 'cost = "manhattan"', "cost must be 'unit' or 'octile'"),
        ('rows = ["....", ".@?.", "...."]', 'rows = ["....", ".@.", "...."]', "row"),
        ("start = [0, 0]", "start = [0]", "[x, y]"),
        ('cost = "octile"', "sensing_radius = 0", "sensing_radius"),
    ],
)
def test_bad_scenarios_name_the_problem(tmp_path: Path, old: str, new: str, message: str) -> None:
    assert old in GOOD
    with pytest.raises(MrdError) as err:
        read_scenario(write(tmp_path, GOOD.replace(old, new, 1)))
    assert message in str(err.value)
    assert "s.toml" in str(err.value)


def test_unknown_scenario_name() -> None:
    with pytest.raises(MrdError, match="no scenario file or built-in"):
        load_scenario("paper/no-such-scene")


def test_missing_robots(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="robots"):
        read_scenario(write(tmp_path, '[map]\nrows = [".."]\n'))


def test_every_builtin_scenario_loads() -> None:
    from mrd.scenario_files import list_scenarios

    names = list_scenarios()
    assert names and all(not n.startswith("batches/") for n in names)
    for name in names:
        assert load_scenario(name).robots
