"""``mrd path``: single-robot D* Lite shortest paths on a map, one start/goal pair or a MovingAI .scen file.

Defaults: unit costs (every move, diagonal or not, costs 1: the paper's cost model) and no corner
cutting (MovingAI's rule; the paper's own scenes allow it, docs/decisions.md). MovingAI's optimal
lengths assume ``--cost octile --no-corner-cutting``, so pass ``--cost octile`` to compare with a .scen
file's optimal lengths (corner cutting is already off by default).

MAP is a MovingAI ``.map`` file, or a plain text file of rows in the inline-map characters
(mrd.ascii_map: ``.`` ``@`` ``?`` and ``TOGSW``); ``?`` cells are unknown and planned through (the
freespace assumption), like every UNKNOWN cell.

Options that take values (``--start``, ``--cost``, ``--rows``) are parsed here rather than by click, so
that a bad value is reported on one ``error:`` line like every other input error.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import numpy.typing as npt
import typer

from mrd import memory
from mrd.ascii_map import parse_ascii
from mrd.cli import app
from mrd.cli.common import connectivity_option, setting_check
from mrd.dstar_fast import make_dstar
from mrd.dstar_lite import DStarLite
from mrd.errors import MrdError, NoPathError, quote
from mrd.grid import Cell, Grid
from mrd.moves import MoveModel
from mrd.movingai import ScenRow, parse_map, read_scen, read_text
from mrd.settings import RunSettings

PROGRESS_MIN_ROWS = 20
"""Below this many scen rows the run is over before a progress bar would help."""

MATCH_TOL = 1e-6
"""MovingAI prints optimal lengths with 8 decimals."""

_HEADER_WORDS = ("type", "height", "width", "map")


def load_grid(path: Path) -> Grid:
    """Read MAP: MovingAI if it is a ``.map`` file or starts with a MovingAI header, else an inline map."""
    text = read_text(path)
    words = text.split(maxsplit=1)
    if path.suffix.lower() == ".map" or (words and words[0].lower() in _HEADER_WORDS):
        return parse_map(text, str(path))
    lines = [line.removesuffix("\r") for line in text.split("\n")]
    while lines and not lines[-1].strip():
        lines.pop()
    grid, _hidden = parse_ascii(lines, str(path))
    return grid


@dataclass(frozen=True)
class CellOption:
    """An ``X,Y`` option value (column, row). Not a tuple: typer would read a tuple as two arguments."""

    cell: Cell


def cell_option(text: str) -> CellOption:
    """Parse ``X,Y``; bounds are checked later against the map."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return CellOption((int(parts[0].strip()), int(parts[1].strip())))
    except ValueError:
        raise typer.BadParameter(f"must be X,Y (two integers, column then row), got {quote(text)}") from None


def _fmt_len(length: float | None) -> str:
    if length is None:
        return "-"
    return str(int(length)) if length == int(length) else f"{length:.8f}"


def _fmt_cell(cell: Cell) -> str:
    return f"({cell[0]},{cell[1]})"


def _length(planner: DStarLite) -> float | None:
    return planner.path_cost if planner.has_path else None


def _plan(blocked: npt.NDArray[np.bool_], start: Cell, goal: Cell, model: MoveModel) -> DStarLite:
    planner = make_dstar(blocked, start, goal, model)  # the robots' factory (the kernel when available)
    planner.compute_shortest_path()
    return planner


def _model_words(model: MoveModel) -> str:
    corners = "corner cutting" if model.corner_cutting else "no corner cutting"
    return f"cost {model.cost}, {corners}" + (", 4-connected" if model.connectivity == 4 else "")


@app.command("path")
def path_command(
    map_file: Annotated[Path, typer.Argument(metavar="MAP", help="MovingAI .map file (or inline-map text).")],
    start: Annotated[
        CellOption | None,
        typer.Option("--start", metavar="X,Y", parser=cell_option, help="Start cell: column,row."),
    ] = None,
    goal: Annotated[
        CellOption | None,
        typer.Option("--goal", metavar="X,Y", parser=cell_option, help="Goal cell (column,row)."),
    ] = None,
    scen: Annotated[
        Path | None,
        typer.Option("--scen", metavar="FILE.scen", help="Solve the rows of a MovingAI .scen file."),
    ] = None,
    rows: Annotated[
        int | None, typer.Option("--rows", min=1, metavar="N", help="With --scen: only the first N rows.")
    ] = None,
    cost: Annotated[
        str,
        typer.Option("--cost", metavar="unit|octile", callback=setting_check("cost"),
                     help="Diagonal cost 1 (unit) or sqrt(2) (octile)."),
    ] = "unit",
    corner_cutting: Annotated[
        bool,
        typer.Option(
            "--corner-cutting/--no-corner-cutting",
            help="Allow a diagonal move past a blocked orthogonal neighbour.",
        ),
    ] = False,
    connectivity: Annotated[
        int,
        typer.Option(
            "--connectivity",
            metavar="4|8",
            callback=connectivity_option,
            help="4: moves N, E, S, W only; 8: also the diagonals.",
        ),
    ] = 8,
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable JSON output.")] = False,
) -> None:
    """Shortest path for one robot with D* Lite (default: unit costs, no corner cutting).

    Give --start and --goal, or --scen SCEN to check the rows of a MovingAI scenario file.

    A .scen file's optimal lengths assume --cost octile --no-corner-cutting.
    """
    settings = RunSettings().overridden(cost=cost, corner_cutting=corner_cutting, connectivity=connectivity)
    model = settings.model
    if scen is not None:
        if start is not None or goal is not None:
            raise MrdError("give either --scen or --start/--goal, not both")
        grid = load_grid(map_file)
        memory.check(grid.width * grid.height, 1, "the path search")
        _solve_scen(grid, scen, rows, model, json_out)
        return
    if rows is not None:
        raise MrdError("--rows only makes sense with --scen")
    if start is None or goal is None:
        missing = (
            "--start and --goal"
            if start is None and goal is None
            else "--goal"
            if goal is None
            else "--start"
        )
        raise MrdError(f"missing {missing} (or give --scen SCEN)")
    grid = load_grid(map_file)
    memory.check(grid.width * grid.height, 1, "the path search")  # one robot's search (mrd.memory)
    _solve_one(grid, start.cell, goal.cell, model, json_out)


def _solve_one(grid: Grid, start: Cell, goal: Cell, model: MoveModel, json_out: bool) -> None:
    grid.check_free_cell(start, "start")
    grid.check_free_cell(goal, "goal")
    planner = _plan(grid.obstacles(), start, goal, model)
    length = _length(planner)
    path = planner.path()
    if json_out:
        record: dict[str, Any] = {
            "start": list(start),
            "goal": list(goal),
            "length": length,
            "path": [list(c) for c in path],
            "expansions": planner.expansions,
            "cost": model.cost,
            "corner_cutting": model.corner_cutting,
            "connectivity": model.connectivity,
        }
        typer.echo(json.dumps(record))
    elif length is not None:
        typer.echo(f"length: {_fmt_len(length)} ({_model_words(model)})")
        typer.echo(f"path ({len(path)} cells): {' '.join(_fmt_cell(c) for c in path)}")
        typer.echo(f"expansions: {planner.expansions}")
    if length is None:
        raise NoPathError(f"no path from {_fmt_cell(start)} to {_fmt_cell(goal)} ({_model_words(model)})")


def _check_scen_rows(grid: Grid, scen_rows: Sequence[ScenRow], scen: Path) -> None:
    for row in scen_rows:
        if (row.width, row.height) != (grid.width, grid.height):
            raise MrdError(
                f"{scen}: row {row.index} is for a {row.width}x{row.height} map ({row.map_name}), "
                f"but MAP is {grid.width}x{grid.height}"
            )
        grid.check_free_cell(row.start, f"{scen}: row {row.index} start")
        grid.check_free_cell(row.goal, f"{scen}: row {row.index} goal")


@contextmanager
def _progress(total: int) -> Iterator[Any]:
    """A rich progress bar on stderr when it is a terminal and the run is long; else a no-op advance."""
    if total < PROGRESS_MIN_ROWS or not sys.stderr.isatty():
        yield lambda: None
        return
    from rich.console import Console
    from rich.progress import Progress

    # stdout is redirected through the bar only when it shares the terminal; a piped stdout (JSON to a
    # file) must never receive the bar's output
    with Progress(
        console=Console(stderr=True), transient=True, redirect_stdout=sys.stdout.isatty()
    ) as progress:
        task = progress.add_task("solving scen rows", total=total)
        yield lambda: progress.advance(task)


def _solve_scen(grid: Grid, scen: Path, n_rows: int | None, model: MoveModel, json_out: bool) -> None:
    scen_rows = read_scen(scen)
    if n_rows is not None:
        scen_rows = scen_rows[:n_rows]
    _check_scen_rows(grid, scen_rows, scen)
    blocked = grid.obstacles()
    matched = 0
    if not json_out:
        heads = f"{'row':>5} {'start':>11} {'goal':>11} {'length':>14} {'expected':>14} {'diff':>9}"
        typer.echo(f"{heads} expansions")
    with _progress(len(scen_rows)) as advance:
        for row in scen_rows:
            planner = _plan(blocked, row.start, row.goal, model)
            length = _length(planner)
            diff = math.inf if length is None else length - row.optimal_length
            matched += abs(diff) < MATCH_TOL
            if json_out:
                record = {
                    "row": row.index,
                    "start": list(row.start),
                    "goal": list(row.goal),
                    "length": length,
                    "expected": row.optimal_length,
                    "expansions": planner.expansions,
                }
                typer.echo(json.dumps(record))
            else:
                diff_text = "no path" if length is None else f"{diff:+.2g}" if abs(diff) >= MATCH_TOL else "0"
                typer.echo(
                    f"{row.index:>5} {_fmt_cell(row.start):>11} {_fmt_cell(row.goal):>11} "
                    f"{_fmt_len(length):>14} {row.optimal_length:>14.8f} {diff_text:>9} {planner.expansions}"
                )
            advance()
    if not json_out:
        typer.echo(f"{matched} of {len(scen_rows)} rows match the expected length ({_model_words(model)})")
        if model.cost != "octile" or model.corner_cutting:
            typer.echo("note: MovingAI's optimal lengths assume --cost octile --no-corner-cutting")
