"""README's promise: bad input gives one ``error: ...`` line and exit status 2, never a traceback, for
every command and every option that takes a typed value, and for usage mistakes."""

from __future__ import annotations

import re

import pytest

from mrd.cli import main

# every option that takes a typed or checked value, with a bad one (and a positional where one is needed)
BAD_OPTIONS = [
    ["analyze", "--format", "nope", "x.rrd"],
    ["analyze", "--stall-k", "abc", "x.rrd"],
    ["analyze", "--stall-distance", "nope", "x.rrd"],
    ["analyze", "--max-period", "abc", "x.rrd"],
    ["analyze", "--min-visits", "abc", "x.rrd"],
    ["analyze", "--workers", "abc", "x.rrd"],
    ["batch", "--workers", "abc", "paper"],
    ["batch", "--scheduler", "garbage", "paper"],
    ["compare", "--format", "nope", "a", "b"],
    ["path", "--cost", "nope", "x.map"],
    ["path", "--rows", "abc", "x.map"],
    ["plot", "--size", "abc", "x.rrd"],
    ["plot", "--dpi", "abc", "x.rrd"],
    ["record", "--detail", "nope", "paper/demo"],
    ["record", "--planner", "nope", "paper/demo"],
    ["record", "--agents", "abc"],
    ["record", "--cost", "nope", "paper/demo"],
    ["record", "--sensing-radius", "abc", "paper/demo"],
    ["record", "--max-steps", "abc", "paper/demo"],
    ["run", "--planner", "nope", "paper/demo"],
    ["run", "--agents", "abc"],
    ["run", "--cost", "nope", "paper/demo"],
    ["run", "--sensing-radius", "abc", "paper/demo"],
    ["run", "--max-steps", "abc", "paper/demo"],
]


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    return int(exc.value.code or 0), out, err


@pytest.mark.parametrize("argv", BAD_OPTIONS, ids=lambda a: " ".join(a[:3]))
def test_a_bad_option_value_is_one_error_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(argv, capsys)
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and out == ""
    assert len(lines) == 1 and lines[0].startswith("error: "), err


@pytest.mark.parametrize(
    "argv",
    [["no-such-command"], ["run", "--no-such-option"], ["path"], ["record", "--no-such-option"], ["batch"]],
)
def test_usage_mistakes_are_one_error_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(argv, capsys)
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and out == ""
    assert len(lines) == 1 and lines[0].startswith("error: "), err


def _has_flag(help_text: str, flag: str) -> bool:
    return re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", help_text) is not None


def test_short_help_works(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _err = _run(["run", "-h"], capsys)
    assert code == 0 and "Usage" in out


@pytest.mark.parametrize("command", ["record", "plot", "analyze", "compare", "batch"])
def test_every_command_that_writes_takes_dash_o_and_out(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _err = _run([command, "-h"], capsys)
    assert code == 0 and "--out" in out and _has_flag(out, "-o")  # "-o" alone, not inside "--out"


@pytest.mark.parametrize("command", ["analyze", "batch"])
def test_every_command_with_workers_takes_dash_j(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _err = _run([command, "-h"], capsys)
    assert code == 0 and "--workers" in out and _has_flag(out, "-j")
