"""Readers for MovingAI benchmark files: ``.map`` grids and ``.scen`` scenario lists.

Format: movingai.com/benchmarks/formats.html (summarised, and checked against real files, in
docs/map-formats.md). A map is a header (``type octile``, ``height H``, ``width W`` in any order, then
``map``) followed by H rows of W characters; row 0 is the top, a cell is ``(x, y)`` = (column, row).

Map characters and what they become here:

* ``.`` ground and ``G`` ground: passable -> FREE.
* ``@`` and ``O`` out of bounds -> OBSTACLE.
* ``T`` trees (unpassable) -> OBSTACLE.
* ``S`` swamp, "passable from regular terrain" -> FREE.
* ``W`` water, "not passable from terrain" -> OBSTACLE. MovingAI's terrain classes matter only to agents
  that change terrain type; our robots are ground robots with a single terrain class, so water is simply
  a cell they cannot enter.

Readers are strict (a truncated or hand-edited file is reported, not guessed at) but tolerate what
editors and other operating systems add: CRLF line endings and trailing blank lines. Every error is a
MapFormatError naming the file and the 1-based line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrd.errors import MapFormatError, quote
from mrd.grid import FREE, MAX_MAP_CELLS, OBSTACLE, Cell, CellState, Grid
from mrd.inputs import read_input_text
from mrd.settings import DEFAULT_MAX_STEPS, MOVINGAI_STEPS_PER_OPTIMAL

MAP_CHARS: dict[str, CellState] = {
    ".": FREE,
    "G": FREE,
    "S": FREE,
    "@": OBSTACLE,
    "O": OBSTACLE,
    "T": OBSTACLE,
    "W": OBSTACLE,
}
"""MovingAI map character -> cell state (see the module docstring for why S is free and W blocked)."""

SCEN_FIELDS = 9
"""bucket, map, map_width, map_height, start_x, start_y, goal_x, goal_y, optimal_length."""


def read_text(path: str | Path) -> str:
    """A text file's contents (size-limited, regular files only), errors as MapFormatError."""
    return read_input_text(path)


def _lines(text: str) -> list[str]:
    """Lines without their LF/CRLF endings, trailing blank lines dropped.

    ``str.splitlines`` is not used: it also splits on form feeds and Unicode separators, which would
    shift line numbers and hide stray characters from the row checks.
    """
    lines = [line.removesuffix("\r") for line in text.split("\n")]
    while lines and not lines[-1].strip():
        lines.pop()
    return lines


def _positive_int(value: str, what: str, source: str, line: int) -> int:
    try:
        n = int(value)
    except ValueError:
        raise MapFormatError(f"{what} must be an integer, got {quote(value)}", source, line) from None
    if n <= 0:
        raise MapFormatError(f"{what} must be positive, got {n}", source, line)
    return n


def parse_map(text: str, source: str = "<string>") -> Grid:
    """Parse the text of a MovingAI ``.map`` file into a fully known Grid."""
    lines = _lines(text)
    header: dict[str, tuple[str, int]] = {}
    map_line = None
    for i, line in enumerate(lines):
        lineno = i + 1
        words = line.split()
        if not words:
            raise MapFormatError("blank line in the header", source, lineno)
        key = words[0].lower()
        if key == "map":
            if len(words) != 1:
                raise MapFormatError(
                    f"expected 'map' alone on its line, got {quote(line.strip())}", source, lineno
                )
            map_line = lineno
            break
        if key not in ("type", "height", "width"):
            raise MapFormatError(
                f"expected a header line 'type', 'height', 'width' or 'map', got {quote(line.strip())}",
                source,
                lineno,
            )
        if len(words) != 2:
            raise MapFormatError(f"expected '{key} <value>', got {quote(line.strip())}", source, lineno)
        if key in header:
            raise MapFormatError(f"duplicate '{key}' line (first on line {header[key][1]})", source, lineno)
        header[key] = (words[1], lineno)
    if map_line is None:
        raise MapFormatError("the header never ends: no 'map' line", source, max(len(lines), 1))
    for key in ("type", "height", "width"):
        if key not in header:
            raise MapFormatError(f"the header has no '{key}' line", source, map_line)
    type_value, type_line = header["type"]
    if type_value != "octile":
        why = f"unsupported map type {quote(type_value)} (only 'octile' exists)"
        raise MapFormatError(why, source, type_line)
    height = _positive_int(header["height"][0], "height", source, header["height"][1])
    width = _positive_int(header["width"][0], "width", source, header["width"][1])
    if width * height > MAX_MAP_CELLS:
        raise MapFormatError(
            f"a {width} x {height} map has more than the {MAX_MAP_CELLS:,} cells mrd supports",
            source,
            header["width"][1],
        )

    rows = lines[map_line:]
    if len(rows) != height:
        where = map_line + min(len(rows), height) + 1
        raise MapFormatError(
            f"expected {height} map rows (height {height}), found {len(rows)}", source, where
        )
    states = np.empty((height, width), dtype=np.uint8)
    for y, row in enumerate(rows):
        lineno = map_line + y + 1
        if len(row) != width:
            raise MapFormatError(
                f"map row {y} has {len(row)} characters, expected {width} (width {width})", source, lineno
            )
        for x, ch in enumerate(row):
            state = MAP_CHARS.get(ch)
            if state is None:
                raise MapFormatError(
                    f"unknown map character {quote(ch)} at column {x + 1} (x={x}, y={y})", source, lineno
                )
            states[y, x] = state
    return Grid(states)


def read_map(path: str | Path) -> Grid:
    """Read a MovingAI ``.map`` file."""
    return parse_map(read_text(path), str(path))


@dataclass(frozen=True)
class ScenRow:
    """One row of a ``.scen`` file. ``index`` is its 0-based position among the data rows (the agent)."""

    index: int
    bucket: int
    map_name: str
    width: int
    height: int
    start: Cell
    goal: Cell
    optimal_length: float


def _int_field(value: str, what: str, source: str, line: int) -> int:
    try:
        return int(value)
    except ValueError:
        raise MapFormatError(f"{what} must be an integer, got {quote(value)}", source, line) from None


def parse_scen(text: str, source: str = "<string>") -> list[ScenRow]:
    """Parse the text of a MovingAI ``.scen`` file (version 1)."""
    lines = _lines(text)
    if not lines or lines[0].split() not in (["version", "1"], ["version", "1.0"]):
        got = lines[0].strip() if lines else ""
        raise MapFormatError(f"expected 'version 1' as the first line, got {quote(got)}", source, 1)
    out: list[ScenRow] = []
    for i, line in enumerate(lines[1:]):
        lineno = i + 2
        if not line.strip():
            continue
        fields = line.split("\t")
        if len(fields) != SCEN_FIELDS:
            raise MapFormatError(
                f"expected {SCEN_FIELDS} tab-separated fields "
                "(bucket, map, width, height, start x, start y, goal x, goal y, optimal length), "
                f"found {len(fields)}",
                source,
                lineno,
            )
        fields = [f.strip() for f in fields]
        bucket = _int_field(fields[0], "bucket", source, lineno)
        map_name = fields[1]
        width = _int_field(fields[2], "map width", source, lineno)
        height = _int_field(fields[3], "map height", source, lineno)
        if width <= 0 or height <= 0:
            raise MapFormatError(f"map size must be positive, got {width}x{height}", source, lineno)
        sx, sy, gx, gy = (
            _int_field(fields[k], name, source, lineno)
            for k, name in ((4, "start x"), (5, "start y"), (6, "goal x"), (7, "goal y"))
        )
        for what, (x, y) in (("start", (sx, sy)), ("goal", (gx, gy))):
            if not (0 <= x < width and 0 <= y < height):
                raise MapFormatError(
                    f"{what} ({x},{y}) is outside the stated {width}x{height} map", source, lineno
                )
        try:
            length = float(fields[8])
        except ValueError:
            raise MapFormatError(
                f"optimal length must be a number, got {quote(fields[8])}", source, lineno
            ) from None
        if not math.isfinite(length) or length < 0:
            raise MapFormatError(
                f"optimal length must be finite and non-negative, got {quote(fields[8])}", source, lineno
            )
        out.append(ScenRow(len(out), bucket, map_name, width, height, (sx, sy), (gx, gy), length))
    return out


def read_scen(path: str | Path) -> list[ScenRow]:
    """Read a MovingAI ``.scen`` file."""
    return parse_scen(read_text(path), str(path))


def scaled_max_steps(rows: list[ScenRow]) -> int:
    """The default step limit for a MovingAI instance of these rows (the agents used):
    ``max(DEFAULT_MAX_STEPS, MOVINGAI_STEPS_PER_OPTIMAL * ceil(longest optimal_length))``.

    The longest solo optimum bounds the makespan from below; four times it leaves room for the waits and
    escapes of a crowded run, and the floor of 500 keeps every small instance's limit as it was.
    ``optimal_length`` is octile (a diagonal counts sqrt(2)), at least the 8-connected step count, and
    at least 1/sqrt(2) of the 4-connected one, so the limit is at least 2.8x the solo steps either way.
    """
    longest = max((r.optimal_length for r in rows), default=0.0)
    return max(DEFAULT_MAX_STEPS, MOVINGAI_STEPS_PER_OPTIMAL * math.ceil(longest - 1e-6))
