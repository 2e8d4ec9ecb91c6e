"""``mrd analyze``, ``mrd compare`` and ``mrd plot``: metrics and figures from stored ``.rrd`` runs.

Exit status: 0 on success; 2 for a user error (``error: ...`` on stderr, no traceback), including any
file named explicitly on the command line that is not a readable mrd recording. Unreadable files found
inside a directory are reported as ``warning: skipped ...`` on stderr and the rest is analysed (exit 0),
unless nothing readable is left (exit 2).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NamedTuple, cast

import typer

from mrd import tempfiles

# names imports no pandas (only the detector defaults are needed here; the rest is imported lazily)
from mrd.analysis import names as _names
from mrd.cli import app, fail
from mrd.errors import MrdError, quote

if TYPE_CHECKING:  # imported lazily at run time: `mrd --help` should not load pandas and rerun
    import pandas as pd

    from mrd.analysis.deadlocks import Distance
    from mrd.analysis.report import Analysis, Options


class Format(StrEnum):
    table = "table"
    csv = "csv"
    parquet = "parquet"
    json = "json"


MAX_PLOT_SIDE = 4000
"""Pixels per side of ``mrd plot``: a 4000x4000 figure takes about 1 GiB in matplotlib (measured), and
10000x10000 was killed at 4 GiB."""


def _parse_size(size: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size.lower().split("x"))
    except ValueError:
        raise fail(f"--size must look like 800x600, not {quote(size)}") from None
    if w < 50 or h < 50 or w > MAX_PLOT_SIDE or h > MAX_PLOT_SIDE:
        side = f"{MAX_PLOT_SIDE}x{MAX_PLOT_SIDE}"
        raise fail(f"--size must be between 50x50 and {side} pixels, not {quote(size)}")
    return w, h


def _files(paths: list[Path]) -> tuple[list[Path], set[Path]]:
    """(all .rrd files to read, the ones named explicitly); user errors for missing paths or no files."""
    from mrd.analysis.load import find_recordings

    for p in paths:
        if not p.exists():
            raise fail(f"{p}: no such file or directory")
    explicit, found = find_recordings(paths)
    files: list[Path] = []
    seen: set[Path] = set()
    for f in [*explicit, *found]:
        key = f.resolve()
        if key in seen:
            typer.echo(f"note: {f} is named more than once; analysed once", err=True)
            continue
        seen.add(key)
        files.append(f)
    if not files:
        raise fail(f"no .rrd files in {', '.join(map(str, paths))}")
    return files, set(explicit)


def _run_analysis(
    paths: list[Path], options: Options | None = None, workers: int | None = None, *, solo: bool = True
) -> Analysis:
    """Analyse files with a progress bar on a terminal; explicit bad files are fatal, others are warnings."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from mrd.analysis.report import analyze_files

    files, explicit = _files(paths)
    console = Console(stderr=True)
    show = console.is_terminal and len(files) >= 20
    with Progress(
        TextColumn("analysing"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=True,
        disable=not show,
    ) as bar:
        task = bar.add_task("analyse", total=len(files))
        try:
            analysis = analyze_files(
                files,
                options,
                workers=workers,
                progress=lambda k: bar.advance(task, k),
                solo=solo,
            )
        except MrdError as exc:
            raise fail(str(exc)) from None
    bad_explicit = [e for e in analysis.skipped if Path(e.file) in explicit]
    if bad_explicit:
        more = f" (and {len(bad_explicit) - 1} more)" if len(bad_explicit) > 1 else ""
        raise fail(f"{bad_explicit[0]}{more}")
    for e in analysis.skipped:
        typer.echo(f"warning: skipped {e}", err=True)
    if analysis.run_table.empty:
        raise fail("no readable mrd recordings")
    return analysis


def _check_out(out: Path | None) -> None:
    """A user error, before any work, when ``--out`` names something that is not a folder."""
    if out is not None and out.exists() and not out.is_dir():
        raise fail(f"--out {out}: exists and is not a folder")


def _write_tables(tables: dict[str, pd.DataFrame], out: Path, fmt: Format) -> list[Path]:
    try:
        return _write_tables_into(tables, out, fmt)
    except OSError as exc:  # a file where a folder should be, permissions, a full disk...
        where = Path(exc.filename) if exc.filename else out
        why = "exists and is not a folder" if isinstance(exc, FileExistsError) else exc.strerror or str(exc)
        raise fail(f"--out {out}: {why}" if where == out else f"--out {out}: {where}: {why}") from None


def _write_tables_into(tables: dict[str, pd.DataFrame], out: Path, fmt: Format) -> list[Path]:
    """The whole set of tables, or none: written into a hidden temp folder beside ``out`` (an mrd temp
    name, so a killed run's folder is removed by the next one), fsynced, then renamed to ``out`` in one
    step when ``out`` does not exist (or is empty); into an ``out`` that holds other files, each table is
    renamed in only once all of them are written. A full disk leaves ``out`` as it was."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tempfiles.remove_stale(out.parent, out)
    tmp = tempfiles.temp_for(out)
    tmp.mkdir()
    try:
        names = _write_table_files(tables, tmp, fmt)
        tempfiles.fsync_dir(tmp)
        if out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        if not out.exists():
            os.rename(tmp, out)
        else:
            for name in names:
                os.replace(tmp / name, out / name)
            tmp.rmdir()
        tempfiles.fsync_dir(out)
        tempfiles.fsync_dir(out.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [out / name for name in names]


def _write_table_files(tables: dict[str, pd.DataFrame], out: Path, fmt: Format) -> list[str]:
    written = []
    for name, df in tables.items():
        path = out / f"{name}.{'csv' if fmt == Format.csv else 'parquet'}"
        if fmt == Format.csv:
            with tempfiles.atomic_file(path) as fh:
                df.to_csv(fh, index=False)
        else:
            flat = df.copy()
            for (
                c
            ) in flat.columns:  # Parquet needs one type per column: object columns of mixed content -> str
                if flat[c].dtype == object and not flat[c].map(lambda v: isinstance(v, list)).all():
                    flat[c] = flat[c].map(lambda v: v if v is None else str(v))
            with tempfiles.atomic_file(path) as fh:
                flat.to_parquet(fh, index=False)
        written.append(path.name)
    return written


@app.command("analyze")
def analyze_command(
    paths: Annotated[
        list[Path], typer.Argument(metavar="RUN.rrd|DIR...", help="Recordings, or folders of them.")
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            metavar="DIR",
            help="Write every table into this folder (Parquet; CSV with --format csv).",
        ),
    ] = None,
    fmt: Annotated[
        Format,
        typer.Option(
            "--format",
            help="What to print: table, csv (run metrics), json (one object with a runs "
            "list) or parquet (needs --out).",
        ),
    ] = Format.table,
    stall_k: Annotated[
        int, typer.Option("--stall-k", min=1, metavar="K", help="Moves without progress that make a stall.")
    ] = _names.DEFAULT_K,
    stall_distance: Annotated[
        str,
        typer.Option(
            "--stall-distance",
            metavar="KIND",
            help="Distance to the goal for stalls: octile, chebyshev, geodesic.",
        ),
    ] = "octile",
    max_period: Annotated[
        int, typer.Option("--max-period", min=2, metavar="P", help="Longest livelock cycle looked for.")
    ] = _names.DEFAULT_MAX_PERIOD,
    min_visits: Annotated[
        int,
        typer.Option(
            "--min-visits",
            min=2,
            metavar="V",
            help="Separate visits of one cell that make a revisit deadlock.",
        ),
    ] = _names.DEFAULT_MIN_VISITS,
    workers: Annotated[
        int | None,
        typer.Option("--workers", "-j", min=1, metavar="N", help="Worker processes (default: auto)."),
    ] = None,
    wide: Annotated[
        bool,
        typer.Option("--wide", help="Every run column in the table (default: a compact one, 100 wide)."),
    ] = False,
) -> None:
    """Metrics of recorded runs: success, makespan, lengths, deviations, collisions, deadlocks."""
    from mrd.analysis.report import PER_ROBOT_LIMIT, Options, analyze, text_report, to_json

    if stall_distance not in ("octile", "chebyshev", "geodesic"):
        raise fail(f"--stall-distance must be octile, chebyshev or geodesic, not {quote(stall_distance)}")
    if fmt == Format.parquet and out is None:
        raise fail("--format parquet needs --out DIR")
    _check_out(out)
    options = Options(
        k=stall_k, distance=cast("Distance", stall_distance), max_period=max_period, min_visits=min_visits
    )
    # The single-robot optimum (a Dijkstra per robot and goal) only shows in the tables written by --out,
    # in the JSON and in the per-run robot tables of a short text report: the other outputs skip it.
    solo = out is not None or fmt == Format.json
    analysis = _run_analysis(paths, options, workers, solo=solo)
    if not solo and fmt == Format.table and len(analysis.run_table) <= PER_ROBOT_LIMIT:
        analysis = analyze(analysis.loaded, options)
    if out is not None:
        written = _write_tables(analysis.tables(), out, fmt)
        if fmt in (Format.parquet, Format.csv):
            typer.echo(f"wrote {len(written)} tables to {out}")
    if fmt == Format.json:
        typer.echo(json.dumps(to_json(analysis), indent=2))
    elif fmt == Format.csv and out is None:
        analysis.run_table.to_csv(sys.stdout, index=False)
    elif fmt == Format.table:
        typer.echo(text_report(analysis, wide=wide))


@app.command("compare")
def compare_command(
    dir_a: Annotated[Path, typer.Argument(metavar="DIR_A", help="Runs of the first planner.")],
    dir_b: Annotated[
        Path | None,
        typer.Argument(metavar="[DIR_B]", help="Runs of the second planner, same scenarios."),
    ] = None,
    planners: Annotated[
        str | None,
        typer.Option(
            "--planners",
            metavar="A,B",
            help="A,B: compare these two planners' runs found in DIR_A (e.g. a `mrd batch` runs/ folder).",
        ),
    ] = None,
    fmt: Annotated[
        Format, typer.Option("--format", help="table, csv, json, or parquet (needs --out).")
    ] = Format.table,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", metavar="DIR", help="Write the comparison tables into this folder."),
    ] = None,
) -> None:
    """Two planners side by side (the paper's Tables 3 and 4), plus collisions and deadlocks."""
    from mrd.analysis.report import compare, compare_text, plain_value

    if fmt == Format.parquet and out is None:
        raise fail("--format parquet needs --out DIR")
    _check_out(out)
    if planners is not None:
        from mrd.analysis.report import select_planner

        pair = [p.strip() for p in planners.split(",")]
        if len(pair) != 2 or not all(pair) or pair[0] == pair[1]:
            raise fail(f"--planners takes two different planner names, A,B; got {quote(planners)}")
        if dir_b is not None:
            raise fail("with --planners give one folder (DIR_A) holding both planners' runs")
        from mrd.analysis import names as n

        both = _run_analysis([dir_a])
        found = set(both.run_table[n.PLANNER].astype(str)) if not both.run_table.empty else set()
        missing = [p for p in pair if p not in found]
        if missing:
            raise fail(
                f"no runs of {', '.join(missing)} in {dir_a} (found: {', '.join(sorted(found)) or 'none'})"
            )
        a, b = (select_planner(both, p) for p in pair)
        names = (pair[0], pair[1])
        where = f"{dir_a} ({pair[0]} vs {pair[1]})"
    else:
        if dir_b is None:
            raise fail("give two folders DIR_A DIR_B, or one folder and --planners A,B")
        a = _run_analysis([dir_a])
        b = _run_analysis([dir_b])
        names = (dir_a.name or str(dir_a), dir_b.name or str(dir_b))
        where = f"{dir_a} and {dir_b}"
    try:
        tables = compare(a, b, names=names)
    except MrdError as exc:  # a side with several planners, or several runs of one scenario and seed
        raise fail(str(exc)) from None
    if all(tables[k].empty for k in ("length", "runs")):
        raise fail(f"{where}: no scenario (and seed) in common")
    if out is not None:
        written = _write_tables(tables, out, fmt)
        typer.echo(f"wrote {len(written)} tables to {out}", err=fmt == Format.json)
    if fmt == Format.json:
        payload = {
            k: [{c: plain_value(v) for c, v in row.items()} for row in t.to_dict("records")]
            for k, t in tables.items()
        }
        typer.echo(json.dumps(payload, indent=2))
    elif fmt == Format.csv and out is None:
        for name, t in tables.items():
            typer.echo(f"# {name}")
            typer.echo(t.to_csv(index=False), nl=False)
    elif fmt == Format.table:
        typer.echo(compare_text(tables))


class _Drawing(NamedTuple):
    truth: Any
    trajectories: list[Any]
    goals: list[tuple[int, int]]
    robot_ids: list[str]
    sensed: Any
    title: str


def _run_drawing(path: Path) -> _Drawing:
    """The arguments of a trajectory figure (or animation) of one run (like the paper's Figs. 43-54)."""
    from mrd.analysis.load import RecordingError, load_run
    from mrd.analysis.metrics import trajectories

    try:
        run = load_run(path)
    except RecordingError as exc:
        raise fail(str(exc)) from None
    trajs = trajectories(run.steps).get(run.run, [])
    goals = list(zip(run.robots["goal_x"].tolist(), run.robots["goal_y"].tolist(), strict=True))
    i = run.info
    title = (
        f"{i['scenario']} · {i['planner']} · seed {i['seed']}\n"
        f"{i['status']} after {i['steps']} steps, {i['robots']} robots"
    )
    return _Drawing(run.truth, trajs, goals, run.robots["robot_id"].tolist(), run.sensed, title)


def _plot_run(path: Path, output: Path | None, animate: Path | None, wh: tuple[int, int], dpi: int,
              fps: int) -> list[Path]:  # fmt: skip
    """A run's still figure to ``output`` and/or its animation to ``animate``; the files written."""
    from mrd.analysis import animation as an
    from mrd.analysis import plot as pl

    writer = an.writer_for(animate, fps) if animate is not None else None  # before anything is written
    drawing = _run_drawing(path)
    written = []
    if output is not None:
        output.parent.mkdir(parents=True, exist_ok=True)
        pl.save(pl.trajectory_figure(*drawing, wh, dpi), output)
        written.append(output)
    if animate is not None and writer is not None:
        animate.parent.mkdir(parents=True, exist_ok=True)
        _, anim = an.animation_figure(*drawing, wh, dpi)
        an.save_animation(anim, animate, writer)
        written.append(animate)
    return written


@app.command("plot")
def plot_command(
    path: Annotated[Path, typer.Argument(metavar="RUN.rrd|DIR", help="One recording, or a folder of them.")],
    output: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", "--output", metavar="FILE", help="Image file to write (.png, .svg, .pdf)."
        ),
    ] = None,
    animate: Annotated[
        Path | None,
        typer.Option(
            "--animate",
            metavar="FILE",
            help="Also (or instead) write one run's animation, a frame per step: .gif, or .mp4 when an "
            "ffmpeg binary is on the PATH.",
        ),
    ] = None,
    fps: Annotated[
        int, typer.Option("--fps", metavar="N", min=1, max=60, help="Frames (steps) per second of --animate.")
    ] = 4,
    metric: Annotated[
        str | None,
        typer.Option(
            "--metric",
            metavar="METRIC",
            help="Plot this metric across runs against the number of robots (default for a "
            "folder: success_rate).",
        ),
    ] = None,
    size: Annotated[
        str | None,
        typer.Option(
            "--size",
            metavar="WxH",
            help="Image size in pixels, WIDTHxHEIGHT, at most 4000x4000 (default 800x800 for a run, 900x600"
            " for a metric).",
        ),
    ] = None,
    dpi: Annotated[
        int,
        typer.Option(
            "--dpi",
            metavar="DPI",
            min=20,
            max=600,
            help="Dots per inch: --size is in pixels, so this sets text and line size.",
        ),
    ] = 100,
) -> None:
    """Draw a run's trajectories (like the paper's Figs. 43-54) or a metric across runs."""
    from mrd.analysis import plot as pl

    if not path.exists():
        raise fail(f"{path}: no such file or directory")
    if metric is not None and metric not in pl.METRIC_CHOICES:
        raise fail(f"unknown metric {quote(metric)}; choose from {', '.join(pl.METRIC_CHOICES)}")
    one_run = path.is_file() and metric is None
    _check_plot_outputs(output, animate, one_run)
    try:
        if one_run:
            wh = _parse_size(size) if size else pl.DEFAULT_SIZE
            written = _plot_run(path, output, animate, wh, dpi, fps)
        else:
            if output is None:
                raise fail("a metric plot is an image: give -o FILE")
            wh = _parse_size(size) if size else (900, 600)
            analysis = _run_analysis([path])
            fig = pl.metric_figure(
                analysis.run_table, analysis.robot_table, metric or "success_rate", size=wh, dpi=dpi
            )
            output.parent.mkdir(parents=True, exist_ok=True)
            pl.save(fig, output)
            written = [output]
    except OSError as exc:  # a full disk, a read-only folder...: nothing is left under the name
        raise fail(f"{exc.filename or output or animate}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise fail(str(exc)) from None
    for f in written:
        typer.echo(f"wrote {f}")


def _check_plot_outputs(output: Path | None, animate: Path | None, one_run: bool) -> None:
    """One ``error:`` line for outputs that cannot be written as asked, before anything is read."""
    from mrd.analysis.animation import ANIMATION_FORMATS

    if output is None and animate is None:
        raise fail("say where to write: -o FILE (an image) and/or --animate FILE (.gif, .mp4)")
    if output is not None and output.suffix.lower() in ANIMATION_FORMATS:
        raise fail(f"-o {output}: a still image would be a single frame; write an animation with "
                   f"--animate {output}")  # fmt: skip
    if animate is not None and not one_run:
        raise fail("--animate draws one run: give a .rrd file, without --metric")
    if animate is not None and animate.suffix.lower() not in ANIMATION_FORMATS:
        raise fail(f"--animate {animate}: write a .gif or an .mp4, not {animate.suffix or 'no suffix'}")
