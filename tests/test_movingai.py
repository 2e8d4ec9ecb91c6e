"""MovingAI .map/.scen readers and inline ASCII maps: hand-written texts with known parse results, every
map character, every error case, and a few checks against the real benchmark files."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from mrd.ascii_map import parse_ascii
from mrd.errors import MapFormatError
from mrd.grid import FREE, OBSTACLE, UNKNOWN
from mrd.movingai import ScenRow, parse_map, parse_scen, read_map, read_scen

BENCH = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
needs_bench = pytest.mark.skipif(
    not BENCH.is_dir(), reason=f"MovingAI benchmark files not found at {BENCH} (../shared next to the repo)"
)

F, B = int(FREE), int(OBSTACLE)

SMALL = "type octile\nheight 3\nwidth 4\nmap\n.@T.\nGSWO\n....\n"
SMALL_STATES = [
    [F, B, B, F],
    [F, F, B, B],
    [F, F, F, F],
]


def map_text(rows: list[str], header: list[str] | None = None) -> str:
    header = header or ["type octile", f"height {len(rows)}", f"width {len(rows[0]) if rows else 0}"]
    return "\n".join([*header, "map", *rows]) + "\n"


def error(text: str, fn: Callable[[str, str], object] = parse_map) -> MapFormatError:
    with pytest.raises(MapFormatError) as info:
        fn(text, "test.map")
    assert info.value.source == "test.map"
    assert str(info.value).startswith(f"test.map:{info.value.line}: ")
    return info.value


# ---- .map ------------------------------------------------------------------------------------------


def test_small_map() -> None:
    grid = parse_map(SMALL)
    assert (grid.width, grid.height) == (4, 3)
    assert grid.states.tolist() == SMALL_STATES
    # cell (x, y) = (column, row): '@' is column 1 of row 0, 'O' column 3 of row 1
    assert grid.is_obstacle((1, 0)) and grid.is_obstacle((3, 1))
    assert not grid.is_obstacle((0, 1))


@pytest.mark.parametrize(
    ("char", "state"),
    # movingai.com/benchmarks/formats.html: . G passable; @ O out of bounds; T trees (unpassable);
    # S swamp (passable from regular terrain); W water (not passable from terrain) - blocked for us
    [(".", F), ("G", F), ("S", F), ("@", B), ("O", B), ("T", B), ("W", B)],
)
def test_every_map_character(char: str, state: int) -> None:
    grid = parse_map(map_text([f".{char}"]))
    assert grid.states.tolist() == [[F, state]]


@pytest.mark.parametrize("order", list(itertools.permutations(["type octile", "height 3", "width 4"])))
def test_header_lines_in_any_order(order: tuple[str, ...]) -> None:
    text = "\n".join([*order, "map", ".@T.", "GSWO", "...."]) + "\n"
    assert parse_map(text).states.tolist() == SMALL_STATES


@pytest.mark.parametrize(
    "text",
    [
        SMALL.replace("\n", "\r\n"),
        SMALL + "\n\n\n",
        SMALL.replace("\n", "\r\n") + "\r\n  \r\n",
        SMALL.rstrip("\n"),  # no final newline
    ],
    ids=["crlf", "trailing-blank", "crlf-trailing-blank", "no-final-newline"],
)
def test_tolerated_line_endings(text: str) -> None:
    assert parse_map(text).states.tolist() == SMALL_STATES


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("", 1, "no 'map' line"),
        ("type octile\nheight 1\nwidth 1\n", 3, "no 'map' line"),
        ("type octile\nwidth 1\nmap\n.\n", 3, "no 'height' line"),
        ("type octile\nheight 1\nmap\n.\n", 3, "no 'width' line"),
        ("height 1\nwidth 1\nmap\n.\n", 3, "no 'type' line"),
        ("typ octile\nheight 1\nwidth 1\nmap\n.\n", 1, "expected a header line"),
        ("type octile\nheight 1\nwidth 1\n.\n", 4, "expected a header line"),
        (".\n", 1, "expected a header line"),
        ("type octile\nheight\nwidth 1\nmap\n.\n", 2, "expected 'height <value>'"),
        ("type octile\nheight 1 2\nwidth 1\nmap\n.\n", 2, "expected 'height <value>'"),
        ("type octile\n\nheight 1\nwidth 1\nmap\n.\n", 2, "blank line in the header"),
        ("type octile\nheight 1\nheight 1\nwidth 1\nmap\n.\n", 3, "duplicate 'height' line"),
        ("type hex\nheight 1\nwidth 1\nmap\n.\n", 1, "unsupported map type 'hex'"),
        ("type octile\nheight 1\nwidth 1\nmap 1\n.\n", 4, "'map' alone"),
        ("type octile\nheight abc\nwidth 1\nmap\n.\n", 2, "height must be an integer, got 'abc'"),
        ("type octile\nheight 1\nwidth 3.5\nmap\n.\n", 3, "width must be an integer, got '3.5'"),
        ("type octile\nheight 0\nwidth 1\nmap\n", 2, "height must be positive"),
        ("type octile\nheight 1\nwidth -2\nmap\n.\n", 3, "width must be positive"),
    ],
)
def test_header_errors(text: str, line: int, words: str) -> None:
    exc = error(text)
    assert exc.line == line
    assert words in str(exc)


def test_too_few_rows() -> None:
    exc = error("type octile\nheight 3\nwidth 2\nmap\n..\n..\n")
    assert "expected 3 map rows (height 3), found 2" in str(exc)
    assert exc.line == 7  # where the missing row should be


def test_too_many_rows() -> None:
    exc = error("type octile\nheight 1\nwidth 2\nmap\n..\n..\n")
    assert "expected 1 map rows (height 1), found 2" in str(exc)
    assert exc.line == 6  # the first extra row


def test_wrong_row_length() -> None:
    exc = error("type octile\nheight 3\nwidth 3\nmap\n...\n....\n...\n")
    assert exc.line == 6
    assert "map row 1 has 4 characters, expected 3" in str(exc)


def test_short_row_blank() -> None:
    exc = error("type octile\nheight 2\nwidth 2\nmap\n\n..\n")
    assert exc.line == 5
    assert "map row 0 has 0 characters" in str(exc)


@pytest.mark.parametrize("char", ["x", "?", " ", "\t", "g", "1"])
def test_unknown_character(char: str) -> None:
    exc = error(f"type octile\nheight 2\nwidth 3\nmap\n...\n.{char}.\n")
    assert exc.line == 6
    assert f"unknown map character {char!r} at column 2 (x=1, y=1)" in str(exc)


def test_read_map_file(tmp_path: Path) -> None:
    p = tmp_path / "small.map"
    p.write_bytes(SMALL.encode())
    assert read_map(p).states.tolist() == SMALL_STATES


def test_read_map_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(MapFormatError, match="no such file") as info:
        read_map(tmp_path / "missing.map")
    assert info.value.source == str(tmp_path / "missing.map")
    with pytest.raises(MapFormatError, match="directory"):
        read_map(tmp_path)
    bad = tmp_path / "binary.map"
    bad.write_bytes(b"type octile\xff\n")
    with pytest.raises(MapFormatError, match="not a text file"):
        read_map(bad)
    p = tmp_path / "bad.map"
    p.write_text("type octile\nheight 1\nwidth 2\nmap\n.\n")
    with pytest.raises(MapFormatError, match=rf"^{p}:5: map row 0 has 1 characters"):
        read_map(p)


@needs_bench
@pytest.mark.parametrize("name", ["empty-8-8", "random-32-32-20", "den312d", "warehouse-10-20-10-2-1"])
def test_real_maps(name: str) -> None:
    """Sizes from the benchmark README; obstacle counts from the raw characters of the file itself."""
    sizes = {"empty-8-8": (8, 8), "random-32-32-20": (32, 32), "den312d": (65, 81)}
    sizes["warehouse-10-20-10-2-1"] = (161, 63)
    path = BENCH / "maps" / f"{name}.map"
    grid = read_map(path)
    assert (grid.width, grid.height) == sizes[name]
    body = path.read_text().split("\nmap\n", 1)[1]
    assert int(grid.obstacles().sum()) == body.count("@") + body.count("T")
    assert int((grid.states == FREE).sum()) == body.count(".")


# ---- .scen -----------------------------------------------------------------------------------------

SCEN = "version 1\n0\tsmall.map\t4\t3\t0\t0\t3\t2\t3.41421356\n1\tsmall.map\t4\t3\t3\t0\t0\t2\t4.82842712\n"


def test_small_scen() -> None:
    rows = parse_scen(SCEN)
    assert rows == [
        ScenRow(0, 0, "small.map", 4, 3, (0, 0), (3, 2), 3.41421356),
        ScenRow(1, 1, "small.map", 4, 3, (3, 0), (0, 2), 4.82842712),
    ]


@pytest.mark.parametrize(
    "text",
    [
        SCEN.replace("version 1\n", "version 1.0\n"),
        SCEN.replace("\n", "\r\n"),
        SCEN + "\n\n",
        SCEN.replace("\n1\t", "\n\n1\t"),  # a blank line between rows is skipped
    ],
    ids=["version-1.0", "crlf", "trailing-blank", "inner-blank"],
)
def test_scen_tolerated_variants(text: str) -> None:
    rows = parse_scen(text)
    assert [(r.index, r.start, r.goal) for r in rows] == [(0, (0, 0), (3, 2)), (1, (3, 0), (0, 2))]


def test_scen_with_no_rows() -> None:
    assert parse_scen("version 1\n") == []


ROW = ["0", "small.map", "4", "3", "0", "0", "3", "2", "3.5"]


def scen_with(fields: list[str]) -> str:
    return "version 1\n" + "\t".join(ROW) + "\n" + "\t".join(fields) + "\n"


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("", 1, "expected 'version 1'"),
        ("version 2\n", 1, "expected 'version 1'"),
        ("\t".join(ROW) + "\n", 1, "expected 'version 1'"),
        (scen_with(ROW[:8]), 3, "expected 9 tab-separated fields"),
        (scen_with([*ROW, "9"]), 3, "found 10"),
        ("version 1\n" + " ".join(ROW) + "\n", 2, "found 1"),
        (scen_with(["a", *ROW[1:]]), 3, "bucket must be an integer, got 'a'"),
        (scen_with([*ROW[:2], "x", *ROW[3:]]), 3, "map width must be an integer"),
        (scen_with([*ROW[:3], "3.0", *ROW[4:]]), 3, "map height must be an integer"),
        (scen_with([*ROW[:2], "0", *ROW[3:]]), 3, "map size must be positive"),
        (scen_with([*ROW[:4], "1.5", *ROW[5:]]), 3, "start x must be an integer"),
        (scen_with([*ROW[:5], "", *ROW[6:]]), 3, "start y must be an integer"),
        (scen_with([*ROW[:6], "g", *ROW[7:]]), 3, "goal x must be an integer"),
        (scen_with([*ROW[:7], "?", *ROW[8:]]), 3, "goal y must be an integer"),
        (scen_with([*ROW[:8], "long"]), 3, "optimal length must be a number"),
        (scen_with([*ROW[:8], "nan"]), 3, "must be finite and non-negative"),
        (scen_with([*ROW[:8], "-1"]), 3, "must be finite and non-negative"),
        (scen_with([*ROW[:4], "4", *ROW[5:]]), 3, "start (4,0) is outside the stated 4x3 map"),
        (scen_with([*ROW[:5], "3", *ROW[6:]]), 3, "start (0,3) is outside"),
        (scen_with([*ROW[:4], "-1", *ROW[5:]]), 3, "start (-1,0) is outside"),
        (scen_with([*ROW[:6], "4", *ROW[7:]]), 3, "goal (4,2) is outside"),
        (scen_with([*ROW[:7], "3", *ROW[8:]]), 3, "goal (3,3) is outside"),
    ],
)
def test_scen_errors(text: str, line: int, words: str) -> None:
    exc = error(text, parse_scen)
    assert exc.line == line
    assert words in str(exc)


def test_read_scen_missing(tmp_path: Path) -> None:
    with pytest.raises(MapFormatError, match="no such file"):
        read_scen(tmp_path / "missing.scen")


@needs_bench
def test_real_scen() -> None:
    """First row of den312d-random-1.scen as printed in the file (and in the benchmark README's check)."""
    rows = read_scen(BENCH / "scen" / "den312d-random-1.scen")
    assert len(rows) == 1000
    assert rows[0] == ScenRow(0, 16, "den312d.map", 65, 81, (61, 40), (8, 14), 66.69848480)
    assert rows[-1].index == 999
    grid = read_map(BENCH / "maps" / "den312d.map")
    for r in rows:
        assert math.floor(r.optimal_length / 4) == r.bucket
        assert not grid.is_obstacle(r.start) and not grid.is_obstacle(r.goal)


# ---- inline ASCII maps -----------------------------------------------------------------------------


def test_parse_ascii() -> None:
    grid, hidden = parse_ascii([".@?", "TOG", "SW."])
    U = int(UNKNOWN)
    assert grid.states.tolist() == [[F, B, U], [B, B, F], [F, B, F]]
    assert hidden.tolist() == [[False, False, True], [False, False, False], [False, False, False]]
    assert hidden.dtype == np.bool_
    # the true world: known obstacles plus hidden ones
    assert (grid.obstacles() | hidden).tolist() == [
        [False, True, True],
        [True, True, False],
        [False, True, False],
    ]


def test_parse_ascii_ragged_rows_name_the_row() -> None:
    with pytest.raises(MapFormatError) as info:
        parse_ascii(["...", "...", ".."], "scenario.toml", first_line=10)
    assert info.value.line == 12
    assert "map row 2 has 2 characters, but row 0 has 3" in str(info.value)
    assert str(info.value).startswith("scenario.toml:12: ")


@pytest.mark.parametrize(
    ("rows", "words"), [([], "no rows"), ([""], "row 0 is empty"), ([".", "x"], "'x' in row 1")]
)
def test_parse_ascii_errors(rows: list[str], words: str) -> None:
    with pytest.raises(MapFormatError, match=words):
        parse_ascii(rows)


def test_parse_ascii_rejects_one_string() -> None:
    with pytest.raises(TypeError):
        parse_ascii("...")
