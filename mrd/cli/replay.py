"""``mrd replay`` and ``mrd export``: other solvers' plans in, mrd runs out (docs/replay.md).

``mrd replay`` reads a plan (LaCAM ``result.txt``, a MAPF Tracker row, a plain ``agent,t,x,y`` CSV;
``mrd.plan_formats``), checks it against the map and scen, and records it through the same event stream as
any planner (``mrd.replay.PathReplayer``), so ``mrd analyze``, ``mrd plot``, the validator and the viewer
work on it unchanged. Collisions in the plan are reported, not refused.

``mrd export`` writes a recorded run as LaCAM text or as a Tracker row.
"""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from mrd.cli import app
from mrd.cli.common import ConnectivityOption, DetailOption, outcome_line
from mrd.errors import MrdError
from mrd.grid import Cell
from mrd.plan_files import MOVINGAI_NAME, build_replay, replay_extra
from mrd.plan_formats import PlanFormatError, has_diagonal, lacam_text, tracker_row
from mrd.replay import PathReplayer, trim_parked


class InFormat(StrEnum):
    auto = "auto"
    lacam = "lacam"
    tracker = "tracker"
    csv = "csv"


class OutFormat(StrEnum):
    lacam = "lacam"
    tracker = "tracker"


@app.command("replay")
def replay_command(
    plan_file: Annotated[
        Path,
        typer.Argument(
            metavar="PLAN",
            help="A LaCAM result.txt, a Tracker row (.json, .yaml with PyYAML, .csv) or an agent,t,x,y .csv.",
        ),
    ],
    map_path: Annotated[
        Path | None,
        typer.Option(
            "--map", metavar="MAP.map", help="The map (default: the one the plan names, beside it)."
        ),
    ] = None,
    scen_path: Annotated[
        Path | None,
        typer.Option(
            "--scen",
            metavar="S.scen",
            help="Check starts and goals against its first rows "
            "(a Tracker row needs it; default: the one it names, beside it or the map).",
        ),
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option("--out", "-o", metavar="OUT.rrd", help="The recording (default: ./<plan stem>.rrd)."),
    ] = None,
    fmt: Annotated[
        InFormat, typer.Option("--format", help="The plan's format (auto: by name and content).")
    ] = (InFormat.auto),
    connectivity: ConnectivityOption = None,
    name: Annotated[
        str | None,
        typer.Option("--name", metavar="NAME", help="The planner name to record (default replay-<format>)."),
    ] = None,
    detail: DetailOption = "standard",
) -> None:
    """Record another solver's plan as an mrd run (analyse, plot and view it like any run)."""
    from mrd.analysis.from_events import RunCollector
    from mrd.cli.record import _writable
    from mrd.recorders import RerunRecorder, record_run
    from mrd.recorders.rerun_recorder import records_plans
    from mrd.simulate import iter_planner
    from mrd.validate import validate

    target = output if output is not None else Path(f"{plan_file.stem}.rrd")
    if target.suffix != ".rrd":
        raise MrdError(f"-o {target}: a recording file name must end in .rrd")
    if not target.parent.exists():
        raise MrdError(f"-o {target}: folder {target.parent} does not exist")
    from mrd.cli.path import load_grid

    sc, paths, plan = build_replay(plan_file, map_path, scen_path, fmt.value, connectivity, load_grid)
    _writable(target)
    planner = name or f"replay-{plan.format}"
    replayer = PathReplayer(sc, paths, extra=replay_extra(plan, plan_file))
    collector = RunCollector()
    events = collector.observe(iter_planner(sc, replayer, planner, plans=records_plans(detail)))
    end = record_run(events, RerunRecorder(target, detail=detail))
    trajs = [list(t) for t in zip(*collector.positions, strict=True)]
    report = validate(trajs, sc.obstacles(), sc.model)
    typer.echo(outcome_line(sc.name, planner, end.status, end.steps, sum(end.reached), len(end.reached)))
    bad = {k: v for k, v in report.counts().items() if v}
    typer.echo("validation: " + (", ".join(f"{k} {v}" for k, v in bad.items()) if bad else "no violations"))
    typer.echo(f"wrote {target}")


# ---- export --------------------------------------------------------------------------------------------
def _run_paths(run: Any) -> tuple[list[tuple[Cell, ...]], list[Cell], list[Cell]]:
    """Per robot its cells up to where it parks for good, starts and goals, from a loaded run."""
    robots = run.robots.sort_values("robot")
    starts = [(int(x), int(y)) for x, y in zip(robots["start_x"], robots["start_y"], strict=True)]
    goals = [(int(x), int(y)) for x, y in zip(robots["goal_x"], robots["goal_y"], strict=True)]
    steps = run.steps.sort_values(["robot", "step"])
    paths = []
    for i, g in enumerate(goals):
        own = steps[steps["robot"] == i]
        cells = [(int(x), int(y)) for x, y in zip(own["x"], own["y"], strict=True)]
        paths.append(trim_parked(cells, g))
    return paths, starts, goals


def export_text(path: Path, fmt: str) -> tuple[str, dict[str, Any] | None]:
    """One recording as LaCAM text, or as a Tracker row (a dict); raises MrdError with one line."""
    from mrd.analysis.load import load_run

    run = load_run(path)
    info = run.info
    paths, starts, goals = _run_paths(run)
    solved = all(p[-1] == g for p, g in zip(paths, goals, strict=True))
    soc = sum(len(p) - 1 for p in paths)
    makespan = max(len(p) - 1 for p in paths)
    scenario = str(info["scenario"])
    desc = str(info.get("description") or "")
    if fmt == "tracker":
        m = MOVINGAI_NAME.match(scenario)
        if m is None or not desc.startswith("MovingAI "):
            raise MrdError(
                f"{path}: scenario {scenario!r} is not a MovingAI map + scen: the Tracker needs one"
            )
        if not solved:
            raise MrdError(
                f"{path}: the run is not solved ({info['status']}): the Tracker takes solutions only"
            )
        try:
            row = tracker_row(m["map"], m["type"], int(m["id"]), paths, {})
        except PlanFormatError as exc:
            raise MrdError(f"{path}: {exc}") from None
        return json.dumps(row, indent=1) + "\n", row
    mfile = desc.split()[1].rstrip(",") if desc.startswith("MovingAI ") else f"{scenario}.map"
    fields = {
        "map_file": mfile,
        "solver": str(info["planner"]),
        "solved": "1" if solved else "0",
        "soc": str(soc),
        "makespan": str(makespan),
        "seed": str(info["seed"]),
    }
    if int(info.get("connectivity") or 8) == 8 and has_diagonal(paths):
        fields["connectivity"] = "8"  # not LaCAM's: mrd replay reads it (LaCAM plans are 4-connected)
    return lacam_text(paths, starts, goals, fields), None


def _write(dest: Path, text: str) -> None:
    """Whole or not at all (``mrd.tempfiles.atomic_file``)."""
    from mrd.tempfiles import atomic_file

    if not dest.parent.exists():
        raise MrdError(f"-o {dest}: folder {dest.parent} does not exist")
    with atomic_file(dest) as fh:
        fh.write(text.encode())


@app.command("export")
def export_command(
    source: Annotated[Path, typer.Argument(metavar="RUN.rrd|DIR", help="A recording, or a folder of them.")],
    fmt: Annotated[
        OutFormat, typer.Option("--format", help="lacam: result.txt; tracker: a Tracker JSON row.")
    ],
    output: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            metavar="FILE|DIR",
            help="Where to write (default: stdout). A folder of "
            "recordings as lacam needs a folder: one <stem>.txt each; as tracker, one JSON list.",
        ),
    ] = None,
) -> None:
    """Write a recorded run as LaCAM text (mapf-visualizer) or a MAPF Tracker row."""
    from mrd.analysis.load import find_recordings

    if source.is_dir():
        explicit, found = find_recordings([source])
        files = explicit + found
        if not files:
            raise MrdError(f"{source}: no .rrd files in this folder")
    elif source.is_file():
        files = [source]
    else:
        raise MrdError(f"{source}: no such file or folder")
    results = [export_text(f, fmt.value) for f in files]
    if len(files) == 1 and not source.is_dir():
        text = results[0][0]
        if output is None:
            typer.echo(text, nl=False)
        else:
            _write(output, text)
        return
    if fmt == OutFormat.tracker:
        text = json.dumps([row for _, row in results], indent=1) + "\n"
        if output is None:
            typer.echo(text, nl=False)
        else:
            _write(output, text)
        return
    if output is None or output.is_file():
        raise MrdError("a folder of recordings as lacam needs -o DIR (one <stem>.txt per recording)")
    output.mkdir(parents=True, exist_ok=True)
    for f, (text, _) in zip(files, results, strict=True):
        _write(output / f"{f.stem}.txt", text)
    typer.echo(f"wrote {len(files)} files to {output}/")
