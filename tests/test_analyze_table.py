"""`mrd analyze`'s default output is readable in a 100-column terminal: a compact run table with a success
column, whose status never says `solved` for a run with collisions (`--wide` has every column)."""

from __future__ import annotations

import subprocess
import textwrap
from pathlib import Path

import pandas as pd
from mrd.analysis import names as n
from mrd.analysis.report import compact_table

from tests import cli_server

LONGEST = ["paper/five-robots-one-cell", "paper/five-robots-100x100", "paper/three-robots-choke",
           "paper/crowding-fig38"]  # fmt: skip
"""The paper batch's longest scenario names (the widest rows of its table)."""


def mrd(*args: str) -> subprocess.CompletedProcess[str]:
    return cli_server.run(list(args), timeout=900)


def rows_of(table: str) -> list[dict[str, str]]:
    lines = table.strip("\n").splitlines()
    head = lines[0].split()
    return [dict(zip(head, line.split(), strict=True)) for line in lines[1:]]


def test_default_table_of_a_batch_fits_100_columns(tmp_path: Path) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text(
        textwrap.dedent(f"""\
        scenarios = {LONGEST!r}
        planners = ["mrdstar", "naive"]
        detail = "summary"
    """).replace("'", '"')
    )
    out = mrd("batch", str(spec), "--out", str(tmp_path / "out"), "--workers", "1")
    assert out.returncode == 0, out.stderr
    res = mrd("analyze", str(tmp_path / "out" / "runs"))
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert max(len(line) for line in lines) <= 100, max(lines, key=len)
    table = res.stdout.split("\n\n")[0]
    rows = rows_of(table)
    assert len(rows) == 8 and "success" in rows[0] and "run" not in rows[0]  # 8 runs: no run column
    hit = [r for r in rows if int(r["collisions"]) > 0]
    assert hit, "naive collides on these scenes"
    assert all(r["status"] != "solved" and r["success"] == "no" for r in hit)
    assert all(r["success"] == "yes" for r in rows if r["status"] == "solved")
    wide = mrd("analyze", str(tmp_path / "out" / "runs"), "--wide")
    assert wide.returncode == 0 and "sum_of_lengths" in wide.stdout and "escapes" in wide.stdout


def test_compact_table_shortens_long_names_to_fit() -> None:
    long = "x" * 70 + "-end"
    rt = pd.DataFrame({
        n.RUN: ["a" * 40, "b"], n.SCENARIO: [long, "s"], n.PLANNER: ["p" * 30, "naive"], n.ROBOTS: [1000, 2],
        n.STATUS: ["max_steps", "solved"], n.SUCCESS: [False, True],
        n.MAKESPAN: pd.array([None, 5], dtype="Int64"),
        n.SUM_OF_COSTS: pd.array([None, 123456], dtype="Int64"), n.COLLISIONS: [99999, 0],
        n.UNRESOLVED: [12, 0],
    })  # fmt: skip
    text = compact_table(rt, with_run=True)
    assert max(len(line) for line in text.splitlines()) <= 100
    assert "~" in text and "-end" in text  # shortened in the middle: both ends stay
    assert compact_table(rt.iloc[1:], with_run=True).splitlines()[1].split() == [
        "b", "s", "naive", "2", "solved", "yes", "5", "123456", "0", "0"
    ]  # fmt: skip
