"""A write that fails half-way (a full disk) leaves no file under a final name that is not whole, and the
command exits non-zero with one ``error:`` line (issue 14).

Two ways to make writes fail, both real OS failures of ``write(2)``: a file-size limit (``RLIMIT_FSIZE``
with ``SIGXFSZ`` ignored, so a write past the limit fails with EFBIG; works anywhere, no root) and, where
the test may mount one, a tiny tmpfs (ENOSPC, the real full disk).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests import cli_server

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-c", "from mrd.cli import main; main()"]


def _env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(REPO), e.get("PYTHONPATH", "")])
    e["PYTHONDONTWRITEBYTECODE"] = "1"  # no .pyc writes hit the size limit
    return e


def _mrd(args: list[str], fsize: int | None = None) -> subprocess.CompletedProcess[str]:
    return cli_server.run(args, env=_env(), timeout=300, fsize=fsize)


def _one_error(r: subprocess.CompletedProcess[str]) -> str:
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert r.returncode != 0 and len(errors) == 1, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    return errors[0]


def _whole_recordings(folder: Path) -> list[Path]:
    """Every .rrd under ``folder`` opens with its footer (a truncated one raises)."""
    import warnings

    import rerun as rr

    files = sorted(folder.rglob("*.rrd"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for f in files:
            assert len(rr.chunk.RrdReader(f).store()) > 0, f
    return files


def _no_temps(folder: Path) -> None:
    left = [p for p in folder.rglob("*") if p.name.startswith(".mrd-")]
    assert not left, left


@contextlib.contextmanager
def _tmpfs(folder: Path, size: str) -> Iterator[Path]:
    folder.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                       capture_output=True)  # fmt: skip
    if r.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root); the RLIMIT_FSIZE tests cover the same paths")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def test_record_to_a_file_that_cannot_grow_keeps_nothing(tmp_path: Path) -> None:
    out = tmp_path / "demo.rrd"
    msg = _one_error(_mrd(["record", "paper/demo", "-o", str(out), "--detail", "full"], fsize=20_000))
    assert "could not be written whole" in msg
    assert not out.exists()
    _no_temps(tmp_path)
    r = _mrd(["record", "paper/demo", "-o", str(out), "--detail", "full"])  # and without the limit: whole
    assert r.returncode == 0 and _whole_recordings(tmp_path) == [out]


def test_record_folder_mode_keeps_only_whole_recordings(tmp_path: Path) -> None:
    """Folder mode with a file-size limit that the small scenes' recordings fit under and the demo's does
    not (the limit is set between the sizes measured without it, so it does not depend on the format):
    the small ones before the demo are kept whole, the demo leaves nothing, and the command fails."""
    scenes = ["paper/cst3-n", "paper/cst3-s", "paper/demo", "paper/cst3-e"]
    unlimited = tmp_path / "unlimited"
    assert _mrd(["record", *scenes, "-o", str(unlimited), "--detail", "full"]).returncode == 0
    sizes = {p.name: p.stat().st_size for p in unlimited.glob("*.rrd")}
    small = max(v for k, v in sizes.items() if "cst3" in k)
    demo = sizes["mrd-paper-demo.rrd"]
    assert demo > small * 1.1, sizes  # room for a limit between them
    out = tmp_path / "rec"
    _one_error(_mrd(["record", *scenes, "-o", str(out), "--detail", "full"], fsize=(small + demo) // 2))
    kept = {p.name for p in _whole_recordings(out)}
    assert {"mrd-paper-cst3-n.rrd", "mrd-paper-cst3-s.rrd"} <= kept, kept
    assert "mrd-paper-demo.rrd" not in kept
    _no_temps(tmp_path)


def test_batch_stops_with_one_error_and_keeps_whole_runs(tmp_path: Path) -> None:
    spec = tmp_path / "b.toml"
    spec.write_text('scenarios = ["paper/demo", "paper/cst3-n"]\nplanners = ["mrdstar"]\ndetail = "full"\n')
    out = tmp_path / "out"
    msg = _one_error(_mrd(["batch", str(spec), "--out", str(out), "-j", "1"], fsize=30_000))
    assert "resume" in msg
    runs = {p.stem for p in _whole_recordings(out)}
    results = {p.stem for p in (out / "results").glob("*.parquet")}
    assert runs <= results  # a recording without its row would be redone anyway, but none is left
    _no_temps(out)
    r = _mrd(["batch", str(spec), "--out", str(out), "-j", "1"])  # space again: the batch resumes
    assert r.returncode == 0, r.stderr
    assert len(list((out / "results").glob("*.parquet"))) == 2


def test_analyze_tables_are_whole_or_absent(tmp_path: Path) -> None:
    rec = tmp_path / "demo.rrd"
    assert _mrd(["record", "paper/demo", "-o", str(rec)]).returncode == 0
    out = tmp_path / "tables"
    msg = _one_error(_mrd(["analyze", str(rec), "--out", str(out), "--format", "csv"], fsize=1_500))
    assert "--out" in msg
    assert not out.exists()  # some tables fitted, one did not: the set is written whole or not at all
    _no_temps(tmp_path)
    old = tmp_path / "old"
    old.mkdir()
    (old / "notes.txt").write_text("mine")
    _one_error(_mrd(["analyze", str(rec), "--out", str(old), "--format", "csv"], fsize=1_500))
    assert sorted(p.name for p in old.iterdir()) == ["notes.txt"]  # a folder with other files: untouched
    _no_temps(tmp_path)
    full = tmp_path / "full"
    assert _mrd(["analyze", str(rec), "--out", str(full), "--format", "csv"]).returncode == 0
    assert len(list(full.glob("*.csv"))) > 1
    assert _mrd(["analyze", str(rec), "--out", str(old), "--format", "csv"]).returncode == 0
    for f in full.glob("*.csv"):  # into a folder with other files: every table, the other file kept
        assert (old / f.name).read_bytes() == f.read_bytes(), f.name
    assert (old / "notes.txt").read_text() == "mine"
    _no_temps(tmp_path)


def test_plot_that_cannot_be_written_leaves_no_file(tmp_path: Path) -> None:
    rec = tmp_path / "demo.rrd"
    assert _mrd(["record", "paper/demo", "-o", str(rec)]).returncode == 0
    png = tmp_path / "p.png"
    _one_error(_mrd(["plot", str(rec), "-o", str(png)], fsize=5_000))
    assert not png.exists()
    _no_temps(tmp_path)


def test_a_real_full_disk(tmp_path: Path) -> None:
    """ENOSPC on a 200 KiB tmpfs: record, batch and analyze."""
    rec = tmp_path / "demo.rrd"
    assert _mrd(["record", "paper/demo", "-o", str(rec)]).returncode == 0
    with _tmpfs(tmp_path / "disk", "200k") as disk:
        msg = _one_error(_mrd(["record", "paper/demo", "-o", str(disk / "d.rrd"), "--detail", "full"]))
        assert "no space left" in msg.lower() and not (disk / "d.rrd").exists()
        spec = tmp_path / "b.toml"
        spec.write_text('scenarios = ["paper/cst3-*"]\nplanners = ["mrdstar"]\ndetail = "full"\n')
        _one_error(_mrd(["batch", str(spec), "--out", str(disk / "b"), "-j", "1"]))
        _whole_recordings(disk)
        (disk / "filler").write_bytes(b"\0" * (os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize - 2048))
        _one_error(_mrd(["analyze", str(rec), "--out", str(disk / "t"), "--format", "csv"]))
        _no_temps(disk)
