"""Running a batch: plan the spec, skip what the output folder already holds, run the rest locally or on
a Dask cluster, and write each row the moment it arrives (docs/batch.md has the user's view).

The parts, one job per module: ``mrd.batch.spec`` (reading a spec), ``mrd.batch.plan`` (runs and their
ids), ``mrd.batch.worker`` (one run -> one row), ``mrd.batch.local`` and ``mrd.batch.cluster`` (where
runs execute), ``mrd.batch.results`` (the Parquet results table), ``mrd.batch.frames`` (a run's tables
for the metrics). An interrupted batch loses only the runs in flight; a rerun skips every id whose part
says ``ok``.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mrd import __version__, tempfiles
from mrd.batch.cluster import run_dask, scheduler_security
from mrd.batch.local import run_local
from mrd.batch.plan import Plan, plan_runs
from mrd.batch.results import (
    DEFAULT_HARD_GRACE,
    OK,
    RESULTS_DIR,
    RUNS_DIR,
    STATUSES,
    load_results,
    read_statuses,
    result_path,
    write_result,
)
from mrd.batch.spec import BatchSpec
from mrd.errors import MrdError, WriteError


# ---- the batch -----------------------------------------------------------------------------------------
@dataclass
class BatchReport:
    out: Path
    total: int
    skipped: int
    """Runs already done by an earlier invocation (not run again)."""
    ran: int
    duplicates: int
    results: Any
    """The results of this spec's runs (pandas), including earlier invocations'."""
    counts: dict[str, int] = field(default_factory=dict)
    """Rows by status over all of this spec's runs."""

    @property
    def failed(self) -> int:
        return sum(v for k, v in self.counts.items() if k != OK)

    @property
    def exit_code(self) -> int:
        return 1 if self.failed or len(self.results) < self.total else 0


def run_batch(
    spec: BatchSpec,
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    retry_failed: bool = False,
    on_start: Callable[[int, int], None] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    hard_grace: float = DEFAULT_HARD_GRACE,
    plan: Plan | None = None,
    insecure: bool = False,
) -> BatchReport:
    """Run every run of ``spec`` that ``out`` does not already hold (``ok``; any status without retry).

    ``on_start(total, to_run)`` is called once before running, ``on_row(row)`` after each result part is
    written. ``insecure`` lets a plain ``tcp://`` scheduler address that is not loopback through
    (``mrd.batch.cluster.scheduler_security``, checked before anything is written or connected).
    """
    if scheduler:
        scheduler_security(scheduler, insecure)
    out_dir = Path(out)
    plan = plan or plan_runs(spec, out_dir)
    try:
        tempfiles.make_dirs(out_dir / RESULTS_DIR)  # each new folder fsynced into its parent
        if spec.detail != "none":
            tempfiles.make_dirs(out_dir / RUNS_DIR)
    except OSError as exc:
        what = "exists and is not a folder" if isinstance(exc, FileExistsError) else exc.strerror or str(exc)
        raise MrdError(f"cannot create the output folder {exc.filename or out_dir}: {what}") from None
    _remove_leftovers(out_dir)
    statuses = read_statuses(out_dir)
    todo = [t for t in plan.tasks if t.run_id not in statuses or (retry_failed and statuses[t.run_id] != OK)]
    try:
        _write_manifest(out_dir, spec, plan)
    except OSError as exc:
        raise WriteError(f"{out_dir / 'batch.json'}: {exc.strerror or exc}") from None
    if on_start is not None:
        on_start(len(plan.tasks), len(todo))

    recordings = {t.run_id: t.rrd_rel for t in plan.tasks}

    def emit(row: dict[str, Any]) -> None:
        rel = recordings.get(row["run_id"])
        if row["status"] != OK and rel:  # also when the driver saw the worker die after the rename
            with contextlib.suppress(OSError):
                (out_dir / rel).unlink(missing_ok=True)
        try:
            write_result(out_dir, row)
        except OSError as exc:
            raise WriteError(f"{result_path(out_dir, row['run_id'])}: {exc.strerror or exc}") from None
        if on_row is not None:
            on_row(row)

    try:
        if scheduler:
            run_dask(todo, scheduler, emit, hard_grace, insecure)
        else:
            run_local(todo, workers or os.cpu_count() or 1, emit, hard_grace)
    except WriteError as exc:
        raise WriteError(
            f"{exc}; the batch stopped (finished runs are kept: run the same command again to resume)"
        ) from None
    results = load_results(out_dir)
    ids = {t.run_id for t in plan.tasks}
    if len(results):
        results = results[results["run_id"].isin(ids)].reset_index(drop=True)
    counts = {s: int((results["status"] == s).sum()) for s in STATUSES} if len(results) else {}
    return BatchReport(
        out_dir,
        len(plan.tasks),
        len(plan.tasks) - len(todo),
        len(todo),
        plan.duplicates,
        results,
        {k: v for k, v in counts.items() if v},
    )


def _remove_leftovers(out: Path) -> None:
    """mrd's own temp files of runs that were in flight when an earlier invocation was killed (their
    process is gone); other files, and temps of a writer still running, are left alone."""
    for sub in (RESULTS_DIR, RUNS_DIR):
        tempfiles.remove_stale(out / sub)


def _write_manifest(out: Path, spec: BatchSpec, plan: Plan) -> None:
    """``OUT/batch.json``: what the folder is meant to hold (spec, version, run ids), for provenance."""
    doc = {
        "spec": str(spec.path.resolve()),
        "name": spec.name,
        "mrd_version": __version__,
        "python": sys.version.split()[0],
        "runs": [
            {"run_id": t.run_id, "scenario": t.scenario.name if t.scenario else t.label, "planner": t.planner,
             "seed": t.scenario.seed if t.scenario else None}
            for t in plan.tasks
        ],
    }
    dest = out / "batch.json"
    with tempfiles.atomic_file(dest) as fh:
        fh.write((json.dumps(doc, indent=1) + "\n").encode("utf-8"))


