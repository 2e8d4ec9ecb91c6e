"""Reproducers of inputs that used to crash (tracebacks), each now one ``error:`` line and exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mrd.cli import main

SCENE = """{head}
[map]
rows = ["...", "..."]
{map_extra}
[[robots]]
start = [0, 0]
goal = [2, 1]
"""


def _one_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    _out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert exc.value.code == 2 and len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def test_a_map_header_asking_for_an_absurd_size_is_refused_before_allocating(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    m = tmp_path / "huge.map"
    m.write_text("type octile\nheight 1\nwidth 99999999999999999999\nmap\n.\n")
    assert "cells mrd supports" in _one_error(["path", str(m), "--start", "0,0", "--goal", "0,0"], capsys)


def test_map_hidden_must_be_a_list(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "s.toml"
    f.write_text(SCENE.format(head="", map_extra="hidden = 5"))
    assert "map.hidden must be a list" in _one_error(["run", str(f)], capsys)


@pytest.mark.parametrize("key", ["seed", "max_steps", "sensing_radius"])
def test_integers_beyond_int64_are_refused(
    key: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "s.toml"
    f.write_text(SCENE.format(head=f"{key} = 9223372036854775808", map_extra=""))
    assert key in _one_error(["record", str(f), "-o", str(tmp_path / "x.rrd")], capsys)
    assert not list(tmp_path.glob("*.rrd"))


def test_a_batch_seed_beyond_int64_fails_in_the_dry_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "b.toml"
    spec.write_text('scenarios = ["paper/demo"]\nplanners = ["mrdstar"]\nseeds = [9223372036854775808]\n')
    assert "seed" in _one_error(["batch", str(spec), "--out", str(tmp_path / "out"), "--dry-run"], capsys)


def test_deeply_nested_toml_is_a_clean_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "deep.toml"
    f.write_text("a = " + "[" * 10_000 + "]" * 10_000 + "\n")
    assert "nested too deeply" in _one_error(["run", str(f)], capsys)
    assert "nested too deeply" in _one_error(
        ["batch", str(f), "--out", str(tmp_path / "o"), "--dry-run"], capsys
    )


def test_the_same_recording_twice_is_analysed_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rrd = tmp_path / "d.rrd"
    with pytest.raises(SystemExit) as exc:
        main(["record", "paper/worked-example", "-o", str(rrd)])
    assert exc.value.code == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["analyze", str(rrd), str(rrd), str(tmp_path), "--format", "json"])
    out, err = capsys.readouterr()
    assert exc.value.code == 0 and "analysed once" in err
    assert len(json.loads(out)["runs"]) == 1


def test_a_builtin_name_cannot_reach_outside_the_datasets_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import os

    from mrd.builtin import datasets_root

    outside = tmp_path / "outside.toml"
    outside.write_text(SCENE.format(head="", map_extra=""))
    name = os.path.relpath(outside.with_suffix(""), datasets_root())  # ../../.../outside, no .toml
    assert name.startswith("..")
    assert "no scenario file or built-in scenario" in _one_error(["run", name], capsys)
    assert "no scenario file or built-in scenario" in _one_error(["run", "batches/paper"], capsys)


def test_view_passes_the_file_after_a_double_dash(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import subprocess

    rrd = tmp_path / "--version"  # a file named like an option
    with pytest.raises(SystemExit):
        main(["record", "paper/worked-example", "-o", str(tmp_path / "w.rrd")])
    (tmp_path / "w.rrd").rename(rrd)
    calls: list[list[str]] = []
    envs: list[dict[str, str]] = []

    def call(cmd: list[str], env: dict[str, str]) -> int:
        calls.append([str(c) for c in cmd])
        envs.append(env)
        return 0

    monkeypatch.setattr(subprocess, "call", call)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["view", "--web", str(rrd)])
    assert exc.value.code == 0
    (cmd,) = calls
    assert cmd[-2:] == ["--", str(rrd)] and "127.0.0.1" in cmd
    assert "127.0.0.1 only" in capsys.readouterr().err
    assert envs[0].get("BROWSER") == "true"  # no display: no browser is started


@pytest.mark.skipif(
    not Path("/proc/self").exists(), reason="needs Linux /proc (root can write anywhere else)"
)
@pytest.mark.parametrize("target", ["/proc/x.rrd", "/proc/recordings"])
def test_record_checks_the_destination_can_be_written_before_running(
    target: str, capsys: pytest.CaptureFixture[str]
) -> None:
    args = (
        ["record", "paper/worked-example", "-o", target]
        if target.endswith(".rrd")
        else ["record", "paper/cst3-*", "-o", target]
    )
    assert target in _one_error(args, capsys)


def test_unknown_names_get_suggestions(capsys: pytest.CaptureFixture[str]) -> None:
    assert "did you mean 'paper/cst3-*'" in _one_error(["record", "paper/cst3"], capsys)
    assert "did you mean 'paper/worked-example'" in _one_error(["run", "paper/worked-exampel"], capsys)


def test_a_map_given_as_a_scenario_says_how_to_run_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    m = tmp_path / "tiny.map"
    m.write_text("type octile\nheight 1\nwidth 2\nmap\n..\n")
    line = _one_error(["record", str(m)], capsys)
    assert "is a MovingAI map" in line and "--map" in line and "--scen" in line and "--agents" in line


def test_view_of_a_folder_opens_every_recording_in_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import subprocess

    with pytest.raises(SystemExit):
        main(["record", "paper/cst3-*", "-o", str(tmp_path / "runs")])
    calls: list[list[str]] = []
    monkeypatch.setattr(subprocess, "call", lambda cmd, **kw: calls.append([str(c) for c in cmd]) or 0)
    with pytest.raises(SystemExit) as exc:
        main(["view", "--web", str(tmp_path / "runs")])
    assert exc.value.code == 0
    (cmd,) = calls
    files = cmd[cmd.index("--") + 1 :]
    assert len(files) == 8 and all(f.endswith(".rrd") for f in files)
    capsys.readouterr()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "no .rrd files" in _one_error(["view", str(empty)], capsys)
