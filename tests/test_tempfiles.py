"""Temp files: names independent of the user's file name; only mrd's own temps of dead processes are
ever removed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from mrd import tempfiles


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()  # reaped: the pid is free (and in practice not reused within this test)
    return p.pid


def test_a_temp_name_does_not_contain_the_destination_name(tmp_path: Path) -> None:
    dest = tmp_path / ("x" * 250 + ".rrd")
    tmp = tempfiles.temp_for(dest)
    assert tmp.parent == tmp_path and "xxxx" not in tmp.name and len(tmp.name) < 60
    tmp.write_bytes(b"")  # a valid file name even where the destination's would be too long with a prefix


def test_only_mrd_temps_of_dead_processes_are_stale(tmp_path: Path) -> None:
    dest = tmp_path / "run.rrd"
    mine = tempfiles.temp_for(dest)
    mine.write_bytes(b"")
    dead = tmp_path / mine.name.replace(f"-{os.getpid()}-", f"-{_dead_pid()}-", 1)
    dead.write_bytes(b"")
    foreign = tmp_path / ".user.rrd.1234.tmp"
    foreign.write_bytes(b"")
    other_dest = tmp_path / tempfiles.temp_for(tmp_path / "other.rrd").name.replace(
        f"-{os.getpid()}-", f"-{_dead_pid()}-", 1
    )
    other_dest.write_bytes(b"")
    assert tempfiles.stale(tmp_path, dest) == [dead]
    assert set(tempfiles.stale(tmp_path)) == {dead, other_dest}
    assert tempfiles.remove_stale(tmp_path, dest) == 1
    assert mine.exists() and foreign.exists() and other_dest.exists() and not dead.exists()


def test_recording_again_removes_the_temp_a_killed_recording_left(tmp_path: Path) -> None:
    from mrd.cli import main

    dest = tmp_path / "w.rrd"
    left = tmp_path / tempfiles.temp_for(dest).name.replace(f"-{os.getpid()}-", f"-{_dead_pid()}-", 1)
    left.write_bytes(b"half a recording")
    try:
        main(["record", "paper/worked-example", "-o", str(dest)])
    except SystemExit as exc:
        assert exc.code == 0
    assert dest.is_file() and not left.exists()
    assert not list(tmp_path.glob(".mrd-*.tmp"))
