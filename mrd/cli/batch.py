"""``mrd batch``: run a sweep of scenarios x planners x seeds from a TOML spec (docs/batch.md).

Exit status: 0 when every run of the spec has an ``ok`` row, 1 when some run failed (error, timeout,
crashed), 2 for a bad spec or bad arguments (nothing runs), 130 when interrupted (rerun to resume).
"""

from __future__ import annotations

import math
import os
import re
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from mrd.cli import app, fail
from mrd.errors import MrdError, one_line

PLAIN_PROGRESS_SECONDS = 10.0
"""Without a terminal, a progress line at most this often (and one when the last run is done)."""
SCHEDULER_ADDRESS = re.compile(r"(tcp|tls|ws|wss|ucx|inproc)://[^\s/]+(:\d+)?/?")
"""What ``--scheduler`` accepts: a Dask address (checked before anything runs or connects)."""


SpecArgument = Annotated[
    str, typer.Argument(help="A batch spec .toml file, or a built-in batch name (paper).")
]
OutOption = Annotated[
    Path,
    typer.Option("--out", "-o", metavar="DIR", help="Output folder: runs/<id>.rrd and results/<id>.parquet."),
]
WorkersOption = Annotated[
    int | None,
    typer.Option("--workers", "-j", min=1, metavar="N", help="Worker processes (default: number of CPUs)."),
]
SchedulerOption = Annotated[
    str | None,
    typer.Option("--scheduler", metavar="ADDRESS",
                 help="Run on a Dask cluster: tls://HOST:PORT, or tcp://127.0.0.1:PORT on this machine "
                 "(needs mrd\\[cluster]; docs/batch.md)."),
]  # fmt: skip
InsecureOption = Annotated[
    bool,
    typer.Option("--insecure",
                 help="Allow plain tcp:// to a scheduler on another machine (unauthenticated: whoever can "
                 "reach it can run code on the workers)."),
]  # fmt: skip
RetryOption = Annotated[
    bool, typer.Option("--retry-failed", help="Run again the runs whose last result is not ok.")
]
DryRunOption = Annotated[
    bool, typer.Option("--dry-run", help="Validate the spec, count the runs, run nothing.")
]


def _check_where(workers: int | None, scheduler: str | None, insecure: bool) -> None:
    """Where the runs go: refuses contradictory options, and warns about an unsafe scheduler."""
    if workers is not None and workers < 1:
        raise fail(f"--workers must be at least 1, got {workers}")
    if workers is not None and scheduler:
        raise fail("--workers applies to local runs; a Dask cluster has its own workers")
    if scheduler and not SCHEDULER_ADDRESS.fullmatch(scheduler):
        raise fail(f"--scheduler {scheduler!r} is not a Dask address like tcp://HOST:8786 or tls://HOST:8786")
    if insecure and not scheduler:
        raise fail("--insecure applies to --scheduler only")
    if scheduler:
        from mrd.batch.cluster import scheduler_security

        try:
            warning = scheduler_security(scheduler, insecure)
        except MrdError as exc:
            raise fail(str(exc)) from None
        if warning:
            typer.echo(warning, err=True)


class _Progress:
    """What a batch shows while it runs: a bar on a terminal, else a plain line now and then; a line for
    each failed run. ``on_start`` and ``on_row`` are ``run_batch``'s callbacks."""

    def __init__(self, name: str, where: str | None, workers: int | None) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.name, self.where, self.workers = name, where, workers
        # soft_wrap: a long failed-run line stays one line in a log or a pipe (rich wraps at 80 columns)
        self.console = console = Console(stderr=True, soft_wrap=True)
        self.bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("ok {task.fields[ok]} · failed {task.fields[failed]}"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
            console=console,
            transient=False,
            disable=not console.is_terminal,
        )
        self.task: Any = None
        self.ok = self.failed = self.todo = 0
        self.t0 = self.last = 0.0

    def on_start(self, total: int, todo: int) -> None:
        done = total - todo
        n_workers = min(self.workers or os.cpu_count() or 1, todo)
        pool = self.where or f"{n_workers} worker" + ("s" if n_workers > 1 else "")
        on = f" on {pool}" if todo else ""
        self.console.print(f"{self.name}: {total} runs, {done} already done, {todo} to run{on}")
        self.task = self.bar.add_task(self.name, total=todo, ok=0, failed=0)
        self.todo, self.t0 = todo, time.monotonic()
        self.last = self.t0

    def on_row(self, row: dict[str, Any]) -> None:
        if row["status"] == "ok":
            self.ok += 1
        else:
            from rich.markup import escape

            self.failed += 1
            what = f"{row['scenario']} {row['planner']} seed {row['seed']} ({row['run_id']})"
            text = escape(one_line(f"{what}: {row.get('error') or ''}"))
            self.console.print(f"[red]{row['status']}[/red] {text}", markup=True, highlight=False)
        self.bar.update(self.task, advance=1, ok=self.ok, failed=self.failed)
        if not self.console.is_terminal:  # nohup, CI, a pipe: no bar, so a plain line now and then
            now, finished = time.monotonic(), self.ok + self.failed
            if now - self.last >= PLAIN_PROGRESS_SECONDS or finished == self.todo:
                self.last = now
                counts = f"ok {self.ok}, failed {self.failed}"
                line = f"progress: {finished}/{self.todo} runs ({counts}), {now - self.t0:.0f} s"
                self.console.print(line, highlight=False)


@app.command("batch")
def batch_command(
    spec: SpecArgument,
    out: OutOption,
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    insecure: InsecureOption = False,
    retry_failed: RetryOption = False,
    dry_run: DryRunOption = False,
) -> None:
    """Run every scenario x planner x seed of a batch spec; resumable (finished runs are skipped)."""
    from mrd.batch.plan import plan_runs
    from mrd.batch.runner import run_batch
    from mrd.batch.spec import load_spec

    _check_where(workers, scheduler, insecure)
    try:
        bs = load_spec(spec)
        plan = plan_runs(bs, out)
    except MrdError as exc:
        raise fail(str(exc)) from None
    if out.exists() and not out.is_dir():
        raise fail(f"--out {out}: exists and is not a folder")
    if dry_run:
        dropped = f", {plan.duplicates} duplicates dropped" if plan.duplicates else ""
        planners = len({t.planner for t in plan.tasks})  # a plans source's replay-<solver> included
        typer.echo(f"{bs.name}: {len(plan.tasks)} runs ({planners} planners{dropped})")
        return
    shown = _Progress(bs.name, scheduler, workers)
    try:
        with shown.bar:
            report = run_batch(
                bs, out, workers=workers, scheduler=scheduler, retry_failed=retry_failed,
                on_start=shown.on_start, on_row=shown.on_row, plan=plan, insecure=insecure,
            )  # fmt: skip
    except MrdError as exc:
        raise fail(str(exc)) from None
    except OSError as exc:  # the output folder cannot be written (permissions, a full disk...)
        raise fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None
    except KeyboardInterrupt:
        typer.echo(
            f"interrupted: finished runs are saved in {out}; run the same command again to resume", err=True
        )
        raise typer.Exit(130) from None
    _print_summary(report)
    raise typer.Exit(report.exit_code)


def _print_summary(report: Any) -> None:
    from mrd.batch.results import summary_rows

    rows = summary_rows(report.results)
    header = (
        f"{'planner':16} {'runs':>6} {'ok':>6} {'failed':>6} {'success':>8} {'collisions':>10} "
        f"{'median s':>9}"
    )
    typer.echo(header)
    for r in rows:
        med = "-" if math.isnan(r["median_wall_s"]) else f"{r['median_wall_s']:.3f}"
        typer.echo(
            f"{r['planner']:16} {r['runs']:6d} {r['ok']:6d} {r['failed']:6d} {r['success_rate']:8.1%} "
            f"{r['collisions']:10d} {med:>9}"
        )
    counts = ", ".join(f"{k} {v}" for k, v in sorted(report.counts.items()))
    typer.echo(
        f"{report.total} runs ({counts or 'none'}); ran {report.ran} now, "
        f"{report.skipped} were already done. Results: {report.out / 'results'} (mrd.batch.load_results)"
    )
