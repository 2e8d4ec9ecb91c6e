"""Files of schema 2 written by mrd on rerun-sdk 0.47 (the last writer before schema 3, commit c639d5e)
analyse exactly as that release analysed them (issue 21).

``tests/old_recordings/rerun047/`` holds what the old code wrote (``make.sh`` there says how): the demo at
every detail, the demo at standard detail sent in blocks of 5 steps (every entity split over chunks: the
case the old per-file decoder handled) and a door scene with escapes; xz-compressed. ``expected/`` is every
table ``mrd analyze -o expected --format csv`` of the old release wrote from them: a known answer, not
computed by the code under test.
"""

from __future__ import annotations

import difflib
from pathlib import Path

import pytest
from mrd.analysis.load import load_run

from mrd import schema
from mrd.cli import main
from tests.test_old_recordings import METRICS_SINCE
from tests.test_old_recordings import _dropping as dropping
from tests.test_old_recordings import _unpack as unpack

HERE = Path(__file__).parent / "old_recordings" / "rerun047"
FIXTURES = sorted(HERE.glob("*.rrd.xz"))
EXPECTED = sorted((HERE / "expected").glob("*.csv"))
RERUN_047 = bytes([0, 47])
"""The Rerun version in an ``.rrd`` header (after ``RRF2``): 0.47.x."""


def _unpack(tmp_path: Path) -> list[Path]:
    return unpack(tmp_path, FIXTURES)


def test_the_fixtures_are_schema_2_files_of_rerun_047(tmp_path: Path) -> None:
    assert len(FIXTURES) == 5 and len(EXPECTED) == 13
    for rrd in _unpack(tmp_path):
        head = rrd.read_bytes()[:8]
        assert head[:4] == schema.RRD_HEADER_MAGIC and head[4:6] == RERUN_047, rrd.name
        assert load_run(rrd).info["schema_version"] == 2, rrd.name


def test_schema_2_files_of_rerun_047_analyse_as_the_old_release_did(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    files = _unpack(tmp_path)
    monkeypatch.chdir(tmp_path)  # the tables name the files as given on the command line, as make.sh did
    with pytest.raises(SystemExit) as exc:
        main(["analyze", *(f.name for f in files), "-o", "out", "--format", "csv", "-j", "1"])
    assert exc.value.code == 0, capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "out").glob("*.csv")) == [p.name for p in EXPECTED]
    for want in EXPECTED:
        got, old = (tmp_path / "out" / want.name).read_text(), want.read_text()
        got = dropping(got, METRICS_SINCE)  # computed from positions, with known-answer tests of their own
        lines = difflib.unified_diff(old.splitlines(True), got.splitlines(True), "old", "new")
        diff = "".join(list(lines)[:20])
        assert got == old, f"{want.name} differs from the old release's:\n{diff}"
