"""Files written by older releases keep working (issue 21): recordings that mrd 0.1.0 wrote with rerun-sdk
0.41 (schema 2, and schema 1 from before the per-robot entities) are read by this mrd and its Rerun and
analysed with exactly the results the old release computed from them.

The fixtures in ``tests/old_recordings/`` were written by the old code (``make.sh`` there says how): the
``.rrd`` files xz-compressed (byte-for-byte what Rerun 0.41 encoded; 234 KB instead of 0.9 MB), and
``expected/`` is every table ``mrd analyze -o expected --format csv`` of the old release wrote from them.
"""

from __future__ import annotations

import difflib
import lzma
from pathlib import Path

import pytest
from mrd.analysis.load import RecordingError, load_run

from mrd import schema
from mrd.cli import main

HERE = Path(__file__).parent / "old_recordings"
FIXTURES = sorted(HERE.glob("*.rrd.xz"))
EXPECTED = sorted((HERE / "expected").glob("*.csv"))
RERUN_041 = bytes([0, 41, 0, 0])
"""The Rerun version in an ``.rrd`` header (after ``RRF2``): 0.41.0."""


def _unpack(tmp_path: Path, fixtures: list[Path] = FIXTURES) -> list[Path]:
    """The ``.rrd.xz`` fixtures decompressed into ``tmp_path``."""
    out = []
    for xz in fixtures:
        rrd = tmp_path / xz.name.removesuffix(".xz")
        rrd.write_bytes(lzma.decompress(xz.read_bytes()))
        out.append(rrd)
    return out


def test_the_fixtures_are_old_files() -> None:
    """What the fixtures claim to be: Rerun 0.41 encodings of both schema versions, and all three details
    of schema 2 (a fixture rewritten by a newer writer would not test anything)."""
    assert len(FIXTURES) == 4 and len(EXPECTED) == 13
    for xz in FIXTURES:
        head = lzma.decompress(xz.read_bytes())[:8]
        assert head[:4] == schema.RRD_HEADER_MAGIC and head[4:8] == RERUN_041, xz.name


def test_old_files_read_with_their_schema_version(tmp_path: Path) -> None:
    versions = {}
    for rrd in _unpack(tmp_path):
        r = load_run(rrd)
        versions[rrd.stem] = r.info["schema_version"]
        assert r.info["status"] == "solved" and len(r.steps) == (r.info["steps"] + 1) * r.info["robots"]
    want = {"demo-full": 2, "demo-standard": 2, "demo-summary": 2, "schema1-junction-4-summary": 1}
    assert versions == want


def test_old_files_analyse_exactly_as_the_old_release_did(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every table of ``mrd analyze`` (the loaded steps, robots, conflicts, escapes and planner rows, and
    the metrics), byte for byte as the old release wrote it from the same files."""
    files = _unpack(tmp_path)
    monkeypatch.chdir(tmp_path)  # the tables name the files as given on the command line, as make.sh did
    with pytest.raises(SystemExit) as exc:
        main(["analyze", *(f.name for f in files), "-o", "out", "--format", "csv", "-j", "1"])
    assert exc.value.code == 0, capsys.readouterr().err
    written = sorted(p.name for p in (tmp_path / "out").glob("*.csv"))
    assert written == [p.name for p in EXPECTED]
    for want in EXPECTED:
        got = (tmp_path / "out" / want.name).read_text()
        old = want.read_text()
        added = ADDED_SINCE.get(want.name, {})
        if added:  # columns added since: the old columns byte for byte, the new ones at "unknown"
            got = _without(got, added, want.name)
        got = _dropping(got, METRICS_SINCE)
        lines = difflib.unified_diff(old.splitlines(True), got.splitlines(True), "old", "new")
        diff = "".join(list(lines)[:20])
        assert got == old, f"{want.name} differs from the old release's:\n{diff}"


ADDED_SINCE = {"escapes.csv": {"lower_bound": "-1", "method": ""}}
"""Columns a later release added to a table, with the value a file from before them must show (the escape
plan's lower bound and method are not in old recordings: docs/recording-schema.md)."""


METRICS_SINCE = frozenset(("isr", "csr", "soc_lb", "makespan_lb", "soc_ratio", "makespan_ratio"))
"""Metrics added since (issue 23), computed from the old files' positions: tested with known answers in
tests/test_community_metrics.py; dropped here, so every old column is still compared byte for byte."""


def _dropping(text: str, names: frozenset[str]) -> str:
    import csv
    import io

    rows = list(csv.reader(io.StringIO(text)))
    if not rows or not names & set(rows[0]):
        return text
    keep = [i for i, h in enumerate(rows[0]) if h not in names]
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerows([r[i] for i in keep] for r in rows)
    return out.getvalue()


def _without(text: str, added: dict[str, str], name: str) -> str:
    """``text`` (a CSV table) with the ``added`` columns, which must come last, checked and dropped."""
    import csv
    import io

    rows = list(csv.reader(io.StringIO(text)))
    header, body = rows[0], rows[1:]
    k = len(header) - len(added)
    assert header[k:] == list(added), (name, header)
    for row in body:
        assert row[k:] == list(added.values()), (name, row)
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerows(r[:k] for r in rows)
    return out.getvalue()


def test_an_unreadable_rrd_names_the_migration_command(tmp_path: Path) -> None:
    """A file that starts like an ``.rrd`` but that the SDK cannot read (here: an old file's header and
    footer around a damaged body) is refused with the command that rewrites old files; other files are not
    sent there."""
    old = lzma.decompress(FIXTURES[0].read_bytes())
    damaged = tmp_path / "damaged.rrd"
    damaged.write_bytes(old[:16] + old[5000:20000] + old[-12:])
    named = r"not a readable \.rrd file .*`rerun rrd migrate .*damaged\.rrd`"
    with pytest.raises(RecordingError, match=named):
        load_run(damaged)
    other = tmp_path / "other.rrd"
    other.write_bytes(b"PK\x03\x04" + old[4:20000])
    with pytest.raises(RecordingError, match="not a readable") as exc:
        load_run(other)
    assert "migrate" not in str(exc.value)
