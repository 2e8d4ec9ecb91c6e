"""``mrd record`` and ``mrd view``: run scenarios into Rerun ``.rrd`` files, and open them.

A recording is written whole when its run ends (``mrd.recorders``), so whatever stops a run (an error,
Ctrl-C, a full disk) leaves no file under the final name.
"""

from __future__ import annotations

import importlib.util
import ipaddress
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import urllib.parse
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from mrd import parent_death, schema
from mrd.cli import app, fail
from mrd.cli.common import (
    AgentsOption,
    AllowOutsideOption,
    ConnectivityOption,
    CornerOption,
    CostOption,
    DetailOption,
    MapOption,
    MaxMemoryOption,
    PlannerOption,
    ScenOption,
    SensingOption,
    StepsOption,
    check_memory,
    check_planner,
    is_pattern,
    movingai_from_options,
    outcome_line,
    scenarios_from_names,
    settings_given,
    with_overrides,
)
from mrd.errors import MrdError
from mrd.events import Event, RunEnd
from mrd.scenario import Scenario

DEFAULT_SCENARIO = "paper/demo"
DEFAULT_FOLDER = "mrd-recordings"
VIEWER_BIND = "127.0.0.1"
"""Where ``mrd view`` listens unless ``--bind`` says otherwise."""


def output_name(scenario_name: str) -> str:
    """``paper/cst3-n`` -> ``mrd-paper-cst3-n.rrd``."""
    return f"mrd-{scenario_name.replace('/', '-').replace(os.sep, '-')}.rrd"


def _record_one(sc: Scenario, out: Path, planner: str, detail: str) -> RunEnd:
    from mrd.recorders import RerunRecorder, record_run
    from mrd.recorders.rerun_recorder import FIELD_CELL_LIMIT, records_plans
    from mrd.simulate import iter_run

    capture = detail == "full" and sc.width * sc.height <= FIELD_CELL_LIMIT
    events: Iterator[Event] = iter_run(sc, planner, capture_fields=capture, plans=records_plans(detail))
    return record_run(events, RerunRecorder(out, detail=detail))


def _jobs(
    names: list[str], map_path: Path | None, scen_path: Path | None, agents: int | None,
    given: dict[str, Any], allow_outside: bool,
) -> tuple[list[Scenario], bool]:
    """The scenarios to record, and whether they go into a folder (several, or a pattern)."""
    sc = movingai_from_options(map_path, scen_path, agents, given)
    if sc is not None:
        if names:
            raise MrdError("give either scenario names or --map/--scen/--agents, not both")
        return [sc], False
    names = names or [DEFAULT_SCENARIO]
    jobs = scenarios_from_names(names, allow_outside or None)
    folder_mode = len(jobs) > 1 or any(is_pattern(n) for n in names)
    return [with_overrides(j, given) for j in jobs], folder_mode


def _record_folder(jobs: list[Scenario], targets: list[Path], planner: str, detail: str, written: list[Path],
                   current: list[Scenario]) -> None:
    """Record every job into its target with a progress bar on a terminal; ``written`` and ``current``
    (the job being recorded) are kept up to date for the messages of an interruption or an error."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)  # the bar on stderr, and only on a terminal: stdout stays plain text
    with Progress(
        TextColumn("[bold]recording[/bold]"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.description}"),
        console=console,
        disable=not console.is_terminal,
    ) as progress:
        task = progress.add_task("", total=len(jobs))
        statuses: dict[str, int] = {}
        for job, target in zip(jobs, targets, strict=True):
            current[:] = [job]
            progress.update(task, description=job.name)
            end = _record_one(job, target, planner, detail)
            written.append(target)
            statuses[end.status] = statuses.get(end.status, 0) + 1
            progress.advance(task)
        progress.update(task, description="done")
    folder = targets[0].parent
    typer.echo(f"{planner}: " + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())))
    typer.echo(f"wrote {len(written)} recordings to {folder}/")
    typer.echo(f"open one with: mrd view {targets[0]} (or rerun {folder}/*.rrd)")


@app.command("record")
def record_command(
    scenarios: Annotated[
        list[str] | None,
        typer.Argument(
            help="Built-in names (paper/cst3-n), globs (paper/cst3-*), suites (paper) or .toml files. "
            f"Default: the demo {DEFAULT_SCENARIO}.",
            show_default=False,
        ),
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            "--output",
            metavar="FILE.rrd|DIR",
            help="A .rrd file (one scenario) or a folder (default: ./mrd-<scenario>.rrd for one scenario, "
            f"./{DEFAULT_FOLDER}/ for several).",
        ),
    ] = None,
    planner: PlannerOption = "mrdstar",
    detail: DetailOption = "standard",
    map_path: MapOption = None,
    scen_path: ScenOption = None,
    agents: AgentsOption = None,
    cost: CostOption = None,
    corner_cutting: CornerOption = None,
    connectivity: ConnectivityOption = None,
    sensing_radius: SensingOption = None,
    max_steps: StepsOption = None,
    max_memory: MaxMemoryOption = None,
    allow_outside: AllowOutsideOption = False,
) -> None:
    """Run scenarios and record every step into Rerun .rrd files (open them with `mrd view FILE`)."""
    written: list[Path] = []
    current: list[Scenario] = []  # the job being recorded, if any
    folder_mode = False
    try:
        check_planner(planner)
        given = settings_given(cost, corner_cutting, sensing_radius, max_steps, connectivity)
        jobs, folder_mode = _jobs(list(scenarios or []), map_path, scen_path, agents, given, allow_outside)
        check_memory(jobs, max_memory)
        targets = _targets([j.name for j in jobs], output, folder_mode)
        if folder_mode:
            _record_folder(jobs, targets, planner, detail, written, current)
            return
        current[:] = [jobs[0]]
        end = _record_one(jobs[0], targets[0], planner, detail)
        written.append(targets[0])
        reached = sum(end.reached)
        typer.echo(outcome_line(jobs[0].name, planner, end.status, end.steps, reached, len(end.reached)))
        typer.echo(f"wrote {targets[0]}")
        typer.echo(f"open it with: mrd view {targets[0]} (or rerun {targets[0]})")
    except KeyboardInterrupt:
        message = "interrupted: no recording written"
        if written and current:
            message += f" for {current[0].name}; {len(written)} finished recordings kept"
        typer.echo(message, err=True)
        raise typer.Exit(130) from None
    except MrdError as exc:
        where = f"{current[0].name}: " if folder_mode and current else ""
        tail = "; no recording written" if current else ""
        raise fail(f"{where}{exc}{tail}") from None
    except OSError as exc:
        raise fail(f"cannot write the recording: {exc}") from None


def _targets(names: list[str], output: Path | None, folder_mode: bool) -> list[Path]:
    """Where each recording goes; checks the destination before any planning starts."""
    files = [output_name(n) for n in names]
    if folder_mode:
        folder = output if output is not None else Path(DEFAULT_FOLDER)
        if folder.suffix == ".rrd" or folder.is_file():
            raise MrdError(f"-o {folder}: several scenarios need a folder, not a file")
        if len(set(files)) != len(files):
            raise MrdError("two scenarios would write the same file name")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise MrdError(f"-o {folder}: cannot create the folder: {exc.strerror or exc}") from None
        _writable(folder / files[0])  # one probe: every target is in this folder
        return [folder / f for f in files]
    if output is None:
        return [_writable(Path(files[0]))]
    if output.is_dir():
        return [_writable(output / files[0])]
    if output.suffix != ".rrd":
        raise MrdError(f"-o {output}: a recording file name must end in .rrd (or give an existing folder)")
    if not output.parent.exists():
        raise MrdError(f"-o {output}: folder {output.parent} does not exist")
    return [_writable(output)]


def _writable(target: Path) -> Path:
    """Prove that a file can be created beside ``target`` (its temp file goes there) before any run:
    permissions alone do not tell (root, read-only mounts, /proc)."""
    try:
        with tempfile.NamedTemporaryFile(dir=target.parent, prefix=".mrd-probe-", suffix=".tmp"):
            pass
    except OSError as exc:
        raise MrdError(f"-o {target}: cannot write in {target.parent}: {exc.strerror or exc}") from None
    return target


def _rerun_binary() -> str:
    """The viewer binary shipped with rerun-sdk (the ``rerun`` script is a wrapper that spawns it)."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        exe = Path(spec.origin).parent / ("rerun.exe" if sys.platform == "win32" else "rerun")
        if exe.is_file():
            return str(exe)
    found = shutil.which("rerun")
    if found is None:
        raise MrdError("the Rerun viewer binary is missing: reinstall rerun-sdk")
    return found


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def web_viewer_url(http_port: int, grpc_port: int) -> str:
    """The address to open: the web viewer's page, told where the recordings are served."""
    proxy = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/relay", safe="")
    return f"http://127.0.0.1:{http_port}/?url={proxy}"


def _free_port(preferred: int) -> int:
    """``preferred`` if nothing listens on it on loopback, else a free port the system picks, so a second
    ``mrd view --web`` works beside the first, and the printed URL is the one served."""
    for port in (preferred, 0):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                continue
            return int(sock.getsockname()[1])
    raise MrdError("no free port on 127.0.0.1 for the web viewer")


def _is_rrd(path: Path) -> bool:
    """The file starts like an encoded recording: checked before a viewer starts on it, so a wrong file
    is named at once rather than after a window (or a missing display) is dealt with."""
    try:
        with open(path, "rb") as fh:
            return fh.read(len(schema.RRD_HEADER_MAGIC)) == schema.RRD_HEADER_MAGIC
    except OSError:
        return False


SERVE_HINT_FILES = 50
"""Above this many files `mrd view DIR` suggests `mrd serve DIR` (the viewer holds every file in memory)."""


@app.command("view")
def view_command(
    file: Path = typer.Argument(..., help="A .rrd recording, or a folder: every .rrd in it."),  # noqa: B008
    web: bool = typer.Option(
        False, "--web", help="Serve the web viewer on 127.0.0.1 instead of a window, and print its address."
    ),
    bind: str = typer.Option(
        VIEWER_BIND, "--bind", metavar="ADDR",
        help="Address the viewer's ports listen on (unauthenticated: another address than loopback lets "
        "anyone who can reach it read the recordings).",
    ),
) -> None:
    """Open recordings in the Rerun viewer shipped with rerun-sdk (listening on 127.0.0.1 unless --bind)."""
    try:
        loopback = ipaddress.ip_address(bind).is_loopback
    except ValueError:
        raise fail(f"--bind {bind!r} is not an IP address (127.0.0.1, 0.0.0.0, ::)") from None
    if file.is_dir():
        files = sorted(p for p in file.glob("*.rrd") if p.is_file() and not p.name.startswith("."))
        if not files:
            raise fail(f"{file}: no .rrd files in this folder")
    elif file.is_file():
        files = [file]
    else:
        raise fail(f"{file}: no such file or folder")
    for f in files:
        if not _is_rrd(f):
            raise fail(f"{f}: not a Rerun recording (an .rrd file starts with {schema.RRD_HEADER_MAGIC!r})")
    if len(files) > SERVE_HINT_FILES:
        typer.echo(
            f"note: {len(files)} recordings are all loaded at once; `mrd serve {file}` lists them and opens"
            " each on demand (docs/batch.md)",
            err=True,
        )
    try:
        exe = _rerun_binary()
    except MrdError as exc:
        raise fail(str(exc)) from None
    # options first, then `--`: a file named like an option (./--version) stays a file
    paths = [str(f) for f in files]
    env = dict(os.environ)
    if not web and not _has_display():
        raise fail(f"no display to open a viewer window on; try: mrd view --web {file} (serves on 127.0.0.1)")
    if not loopback:
        typer.echo(
            f"warning: --bind {bind}: the viewer's ports are unauthenticated; anyone who can reach {bind} "
            "can read these recordings and send data to the viewer",
            err=True,
        )
    # the native viewer's gRPC server too (rerun binds 0.0.0.0 unless told); a free port, so that a
    # second `mrd view` does not hand its files to the first viewer's window
    grpc_port = _free_port(9876)
    if web:
        http_port = _free_port(9090)
        cmd = [exe, "--web-viewer", "--bind", bind, "--port", str(grpc_port)]
        cmd += ["--web-viewer-port", str(http_port), "--", *paths]
        if not _has_display():
            env["BROWSER"] = "true"  # no display: the viewer must not try to start a browser
        typer.echo(f"open {web_viewer_url(http_port, grpc_port)}", err=True)
        typer.echo(f"(served on {bind}{' only' if loopback else ''}; Ctrl-C stops)", err=True)
    else:
        cmd = [exe, "--bind", bind, "--port", str(grpc_port), "--", *paths]
    raise typer.Exit(run_viewer(cmd, env))


def _die_with_parent() -> None:
    """In the viewer's process, before it starts (Linux): get SIGTERM when mrd dies, even by SIGKILL."""
    parent_death.die_with_parent(signal.SIGTERM)


def run_viewer(cmd: list[str], env: dict[str, str]) -> int:
    """Run the viewer until it exits; its exit status (130 after Ctrl-C). The viewer never outlives mrd: a
    SIGTERM to mrd is passed on, and on Linux the viewer also gets one if mrd is killed outright (a
    web viewer left behind keeps serving, and one was seen spinning a core)."""
    proc = subprocess.Popen(cmd, env=env, preexec_fn=_die_with_parent if sys.platform == "linux" else None)

    def forward(signum: int, _frame: object) -> None:
        proc.send_signal(signum)

    previous = signal.signal(signal.SIGTERM, forward)
    try:
        code = proc.wait()
        return 128 - code if code < 0 else code  # killed by signal k: the shell's 128 + k
    except KeyboardInterrupt:  # the terminal sent SIGINT to both; give the viewer a moment to stop
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
