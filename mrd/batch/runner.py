"""Expanding a batch spec into runs and executing them: a local process pool or a Dask cluster.

Design (docs/batch.md has the user's view):

* **Ids.** A run's id is a short hash of everything that determines its result (scenario contents and
  settings, planner, seed, mrd version), so the same inputs get the same id on any machine, and a
  changed scenario file gets a new one.
* **One Parquet part per run.** The driver writes ``OUT/results/<id>.parquet`` (temp file + rename) the
  moment a run's row arrives. An interrupted batch loses only the runs in flight, and a rerun skips
  every id whose part says ``ok``.
* **Fault isolation.** Locally, each worker is its own single-process ``ProcessPoolExecutor`` (a
  "slot") with one run at a time. When a worker dies, only its slot breaks, so the run that killed it is
  known (``crashed``) and the others never notice; a hung worker is killed without touching the rest.
  Inside the worker a deadline is checked between steps (``timeout``); the driver's hard guard (time
  limit + grace) covers a run stuck inside one step. Exceptions become ``error`` rows.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import math
import multiprocessing as mp
import os
import signal
import socket
import sys
import threading
import time
import tomllib
import traceback
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mrd import __version__, tempfiles
from mrd.batch.spec import BatchSpec, BuiltinSource, FileSource, MovingAISource, SpecError, load_plugins
from mrd.errors import MrdError, WriteError
from mrd.inputs import read_input_text
from mrd.scenario import Scenario, read_toml, setting_overrides, with_settings
from mrd.validate import VIOLATION_KINDS

OK, ERROR, TIMEOUT, CRASHED = "ok", "error", "timeout", "crashed"
STATUSES = (OK, ERROR, TIMEOUT, CRASHED)
RUNS_DIR = "runs"
RESULTS_DIR = "results"
DEFAULT_HARD_GRACE = 30.0
"""Seconds past ``time_limit`` after which the driver kills a worker that has not answered."""
TIMING_COLUMNS: tuple[str, ...] = ("wall_time_s", "host", "finished_at")
"""Columns that differ between two executions of the same run (everything else is deterministic)."""
_POLL = 0.2

# ---- the results table ---------------------------------------------------------------------------------
_COLLISION_COLS = tuple(f"collisions_{k}" for k in VIOLATION_KINDS)


def _schema() -> Any:
    import pyarrow as pa

    s, i, b, f = pa.string(), pa.int64(), pa.bool_(), pa.float64()
    cols: list[tuple[str, Any]] = [
        ("run_id", s),
        ("scenario", s),
        ("family", s),
        ("source", s),
        ("map", s),
        ("width", i),
        ("height", i),
        ("robots", i),
        ("planner", s),
        ("seed", i),
        ("cost", s),
        ("corner_cutting", b),
        ("connectivity", i),
        ("sensing_radius", i),
        ("max_steps", i),
        ("detail", s),
        ("status", s),
        ("outcome", s),
        ("success", b),
        ("reached_all", b),
        ("steps", i),
        ("makespan", i),
        ("sum_of_costs", i),
        ("sum_of_lengths", f),
        ("collisions", i),
        *((c, i) for c in _COLLISION_COLS),
        ("conflicts", i),
        ("escapes", i),
        ("unresolved_deadlocks", i),
        ("stalls", i),
        ("livelocks", i),
        ("revisits", i),
        ("deadlocks", i),
        ("error", s),
        ("traceback", s),
        ("rrd", s),
        ("mrd_version", s),
        ("wall_time_s", f),
        ("host", s),
        ("finished_at", pa.timestamp("us", tz="UTC")),
    ]
    return pa.schema(cols)


METRIC_COLUMNS: tuple[str, ...] = (
    "success",
    "reached_all",
    "steps",
    "makespan",
    "sum_of_costs",
    "sum_of_lengths",
    "collisions",
    *_COLLISION_COLS,
    "conflicts",
    "escapes",
    "unresolved_deadlocks",
    "stalls",
    "livelocks",
    "revisits",
)
"""Result columns copied from ``mrd analyze``'s run metrics."""

RESULT_COLUMNS: tuple[str, ...] = (
    "run_id",
    "scenario",
    "family",
    "source",
    "map",
    "width",
    "height",
    "robots",
    "planner",
    "seed",
    "cost",
    "corner_cutting",
    "connectivity",
    "sensing_radius",
    "max_steps",
    "detail",
    "status",
    "outcome",
    *METRIC_COLUMNS,
    "deadlocks",
    "error",
    "traceback",
    "rrd",
    "mrd_version",
    "wall_time_s",
    "host",
    "finished_at",
)


def result_path(out: Path, run_id: str) -> Path:
    return out / RESULTS_DIR / f"{run_id}.parquet"


def write_result(out: Path, row: dict[str, Any]) -> Path:
    """Write one row as ``OUT/results/<id>.parquet``: temp file, fsync, rename (never half a part)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    dest = result_path(out, row["run_id"])
    dest.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist([{c: row.get(c) for c in RESULT_COLUMNS}], schema=_schema())
    with tempfiles.atomic_file(dest) as fh:
        pq.write_table(table, fh)
    return dest


def _read_parts(out: Path, columns: list[str] | None = None) -> Any:
    """All result parts as one Arrow table; unreadable parts (a full disk...) are skipped."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema()
    files = sorted((out / RESULTS_DIR).glob("*.parquet")) if (out / RESULTS_DIR).is_dir() else []
    cols = columns or list(RESULT_COLUMNS)
    sub = pa.schema([schema.field(c) for c in cols])
    tables = []
    for f in files:
        try:
            t = pq.read_table(f)
        except Exception:  # a damaged part is as good as a missing one: the run is redone
            continue
        tables.append(
            pa.table(
                {
                    c: (
                        t.column(c).cast(sub.field(c).type)
                        if c in t.schema.names
                        else pa.nulls(t.num_rows, sub.field(c).type)
                    )
                    for c in cols
                }
            )
        )
    return pa.concat_tables(tables) if tables else sub.empty_table()


def load_results(out: str | os.PathLike[str]) -> Any:
    """The results table of a batch output folder: every part file, one row per run (pandas)."""
    df = _read_parts(Path(out)).to_pandas(types_mapper=_pandas_type)
    if df.empty:
        return df
    return df.sort_values(["scenario", "robots", "planner", "seed", "run_id"], kind="stable").reset_index(
        drop=True
    )


def _pandas_type(t: Any) -> Any:
    """Nullable pandas dtypes, so that missing integers stay integers."""
    import pandas as pd
    import pyarrow as pa

    if pa.types.is_integer(t):
        return pd.Int64Dtype()
    if pa.types.is_boolean(t):
        return pd.BooleanDtype()
    if pa.types.is_floating(t):
        return pd.Float64Dtype()
    if pa.types.is_string(t):
        return pd.StringDtype()
    return None


def read_statuses(out: Path) -> dict[str, str]:
    t = _read_parts(out, ["run_id", "status"])
    return dict(zip(t.column("run_id").to_pylist(), t.column("status").to_pylist(), strict=True))


# ---- runs ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (picklable; the scenario travels with it)."""

    run_id: str
    scenario: Scenario
    planner: str
    source: str
    map_name: str
    detail: str
    time_limit: float
    plugins: tuple[str, ...] = ()
    version: str = __version__
    rrd: str | None = None
    """Absolute path of the recording to write, None when ``detail = "none"``."""
    rrd_rel: str | None = None


def run_id(scenario: Scenario, planner: str, version: str = __version__) -> str:
    """Short hash of a run's canonical inputs: the same on every machine and Python process."""
    import numpy as np

    truth = np.ascontiguousarray(scenario.truth, dtype=np.uint8)
    canon = {
        "mrd": version,
        "planner": planner,
        "scenario": scenario.name,
        "truth": [int(truth.shape[0]), int(truth.shape[1]), hashlib.sha256(truth.tobytes()).hexdigest()],
        "robots": [[r.id, *r.start, *r.goal] for r in scenario.robots],
        "cost": scenario.cost,
        "corner_cutting": scenario.corner_cutting,
        "connectivity": scenario.connectivity,
        "sensing_radius": scenario.sensing_radius,
        "max_steps": scenario.max_steps,
        "seed": scenario.seed,
        # was Scenario.extra (never set, since removed): kept as {} so that every run id, and so the resume of
        # an existing batch folder, stays what it was
        "extra": {},
    }
    text = json.dumps(canon, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _map_name_of(path: Path, default: str) -> str:
    """The map's file stem when a scenario file takes its map from a file, else ``default``."""
    try:
        data = read_toml(read_input_text(path))
        mf = data.get("map", {}).get("file")
    except (MrdError, tomllib.TOMLDecodeError, AttributeError):
        return default
    return Path(mf).stem if isinstance(mf, str) else default


def scenarios_of(spec: BatchSpec) -> Iterator[tuple[Scenario, str, str]]:
    """(scenario with the spec's shared settings applied, source label, map name), seeds not yet applied."""
    from mrd.builtin import datasets_root
    from mrd.scenario import load_scenario, movingai_scenario, read_scenario

    src = str(spec.path)
    shared = setting_overrides(spec.cost, spec.corner_cutting, spec.sensing_radius, spec.max_steps)
    for source in spec.sources:
        try:
            if isinstance(source, BuiltinSource):
                for name in source.names:
                    sc = load_scenario(name)
                    mname = _map_name_of(datasets_root() / f"{name}.toml", sc.name)
                    yield with_settings(sc, shared), source.pattern, mname
            elif isinstance(source, FileSource):
                for path in source.paths:
                    sc = read_scenario(path)
                    yield with_settings(sc, shared), source.pattern, _map_name_of(path, sc.name)
            else:
                assert isinstance(source, MovingAISource)
                for agents in source.agents:
                    sc = movingai_scenario(source.map, source.scen, agents, **shared)
                    yield sc, f"{source.map.name} + {source.scen.name}", source.map.stem
        except SpecError:
            raise
        except MrdError as exc:
            raise SpecError(src, source.key, str(exc)) from None


@dataclass
class Plan:
    tasks: list[RunTask]
    duplicates: int = 0
    """Runs named twice by the spec (overlapping sources): run once."""


def plan_runs(spec: BatchSpec, out: str | os.PathLike[str]) -> Plan:
    """Every run of the spec, loading (and so validating) every scenario; raises SpecError."""
    out_dir = Path(out).resolve()
    tasks: dict[str, RunTask] = {}
    dup = 0
    for sc, source, mname in scenarios_of(spec):
        seeds = spec.seeds if spec.seeds is not None else (sc.seed,)
        for seed in seeds:
            seeded = sc if seed == sc.seed else replace(sc, seed=seed)
            for planner in spec.planners:
                rid = run_id(seeded, planner)
                if rid in tasks:
                    dup += 1
                    continue
                rel = f"{RUNS_DIR}/{rid}.rrd" if spec.detail != "none" else None
                tasks[rid] = RunTask(
                    run_id=rid,
                    scenario=seeded,
                    planner=planner,
                    source=source,
                    map_name=mname,
                    detail=spec.detail,
                    time_limit=spec.time_limit,
                    plugins=spec.plugins,
                    rrd=str(out_dir / rel) if rel else None,
                    rrd_rel=rel,
                )
    return Plan(list(tasks.values()), dup)


# ---- the worker side -----------------------------------------------------------------------------------
class RunTimeout(Exception):
    """The run went past its time limit (checked between steps)."""


def _deadline(events: Iterable[Any], limit: float, counter: Callable[[], int]) -> Iterator[Any]:
    end = time.monotonic() + limit
    for ev in events:
        if time.monotonic() > end:
            raise RunTimeout(f"exceeded the time limit of {limit:g} s after {counter()} steps")
        yield ev


def _base_row(task: RunTask) -> dict[str, Any]:
    from mrd.analysis.metrics import family

    sc = task.scenario
    return {
        "run_id": task.run_id,
        "scenario": sc.name,
        "family": family(sc.name),
        "source": task.source,
        "map": task.map_name,
        "width": sc.width,
        "height": sc.height,
        "robots": len(sc.robots),
        "planner": task.planner,
        "seed": sc.seed,
        "cost": sc.cost,
        "corner_cutting": sc.corner_cutting,
        "connectivity": sc.connectivity,
        "sensing_radius": sc.sensing_radius,
        "max_steps": sc.max_steps,
        "detail": task.detail,
        "mrd_version": __version__,
        "host": socket.gethostname(),
    }


def _stamp(row: dict[str, Any], t0: float) -> dict[str, Any]:
    row["wall_time_s"] = time.perf_counter() - t0
    row["finished_at"] = datetime.now(UTC)
    return row


def failed_row(
    task: RunTask,
    status: str,
    message: str,
    tb: str | None = None,
    steps: int | None = None,
    wall_time_s: float | None = None,
) -> dict[str, Any]:
    """The row of a run that did not finish (written by the worker, or by the driver for crashes)."""
    row = _base_row(task)
    row.update(
        status=status,
        error=message,
        traceback=tb,
        steps=steps,
        wall_time_s=wall_time_s,
        finished_at=datetime.now(UTC),
    )
    return row


def discard_recording(task: RunTask) -> None:
    """Remove the run's finished ``.rrd`` if there is one: a failed run leaves no recording."""
    if task.rrd is not None:
        with contextlib.suppress(OSError):
            Path(task.rrd).unlink(missing_ok=True)


def warm_up(plugins: tuple[str, ...]) -> int:
    """Import what runs need (and the plugins) before the driver starts timing this worker."""
    import numpy as np

    import mrd.analysis.deadlocks
    import mrd.analysis.metrics
    import mrd.batch.frames
    import mrd.recorders.rerun_recorder
    import mrd.simulate  # noqa: F401
    from mrd.dstar_fast import make_dstar

    # load the compiled D* Lite kernel (numba's cache) now, not inside the first run's time limit
    make_dstar(np.zeros((2, 2), dtype=bool), (0, 0), (1, 1)).compute_shortest_path()
    load_plugins(plugins)
    return os.getpid()


def execute(task: RunTask) -> dict[str, Any]:
    """Run one task in a worker; never raises for a failing run (its row says what happened)."""
    t0 = time.perf_counter()
    from mrd.batch.frames import RunCollector, run_metrics_row

    collector = RunCollector()
    try:
        load_plugins(task.plugins)
        if task.version != __version__:
            raise MrdError(
                f"this worker runs mrd {__version__} but the batch was planned with {task.version}"
            )
        from mrd.recorders.base import NullRecorder, record_run
        from mrd.simulate import iter_run

        sc = task.scenario
        capture = plans = False
        recorder: Any = NullRecorder()
        if task.rrd is not None:
            from mrd.recorders.rerun_recorder import FIELD_CELL_LIMIT, RerunRecorder, records_plans

            capture = task.detail == "full" and sc.width * sc.height <= FIELD_CELL_LIMIT
            plans = records_plans(task.detail)
            recorder = RerunRecorder(task.rrd, detail=task.detail, recording_id=task.run_id)
        events = iter_run(sc, task.planner, capture_fields=capture, plans=plans)
        record_run(
            collector.observe(_deadline(events, task.time_limit, lambda: collector.steps_done)), recorder
        )
        metrics = run_metrics_row(collector.tables(task.run_id, sc.connectivity, task.rrd_rel or ""))
    except RunTimeout as exc:
        discard_recording(task)
        return failed_row(task, TIMEOUT, str(exc), None, collector.steps_done, time.perf_counter() - t0)
    except WriteError:  # the output's fault (a full disk), not the run's: the whole batch stops
        discard_recording(task)
        raise
    except (Exception, SystemExit) as exc:  # SystemExit: a planner calling sys.exit must not stop the batch
        # the metrics run after record_run renamed the recording into place: a failed run keeps none
        discard_recording(task)
        tb = "".join(traceback.format_exception(exc)[-8:])
        message = f"{type(exc).__name__}: {exc}".splitlines()[0][:500]
        return failed_row(task, ERROR, message, tb, collector.steps_done, time.perf_counter() - t0)
    row = _base_row(task)
    assert collector.end is not None
    row.update(status=OK, outcome=collector.end.status, rrd=task.rrd_rel)
    for c in METRIC_COLUMNS:
        row[c] = metrics.get(c)
    row["deadlocks"] = sum(int(row[c] or 0) for c in ("stalls", "livelocks", "revisits"))
    return _stamp(row, t0)


# ---- local execution -----------------------------------------------------------------------------------
def _context() -> Any:
    # spawn: workers start from a clean interpreter (no inherited threads from rich, Arrow or Rerun)
    return mp.get_context("spawn")


ORPHAN_POLL_SECONDS = 0.5
"""How often a worker checks that its driver still exists."""


def _exit_when_orphaned(driver: int) -> None:
    """Exit at once when the driver is gone: a SIGKILLed driver cannot stop its workers, and orphans
    would keep running (and hold the driver's stdout/stderr open) for minutes."""
    while True:
        time.sleep(ORPHAN_POLL_SECONDS)
        if os.getppid() != driver:  # re-parented: the driver died
            os._exit(1)


def _worker_init(driver: int) -> None:
    """Ctrl-C goes to the whole process group: only the driver handles it (and stops the workers).

    A daemon thread watches the driver and ends the worker when the driver is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_when_orphaned, args=(driver,), daemon=True).start()


class _Slot:
    """One worker process (a single-process pool) running at most one task."""

    def __init__(self, plugins: tuple[str, ...]) -> None:
        self.plugins = plugins
        self.pool: ProcessPoolExecutor | None = None
        self.future: Future[Any] | None = None
        self.procs: list[Any] = []
        self.task: RunTask | None = None
        self.started = 0.0
        self.warming = False

    def _procs(self) -> list[Any]:
        # the pool's process handles (private, but the only way to know an exit code or kill a hung worker)
        live = list(getattr(self.pool, "_processes", None) or {}) if self.pool is not None else []
        if live:
            self.procs = list(self.pool._processes.values())  # type: ignore[union-attr]
        return self.procs

    def start(self) -> None:
        """Start a fresh process and let it import everything (``warming`` until done)."""
        self.pool = ProcessPoolExecutor(
            max_workers=1, mp_context=_context(), initializer=_worker_init, initargs=(os.getpid(),)
        )
        self.future = self.pool.submit(warm_up, self.plugins)
        self.procs = []
        self._procs()
        self.task, self.warming, self.started = None, True, time.monotonic()

    def submit(self, task: RunTask) -> None:
        assert self.pool is not None
        self.future = self.pool.submit(execute, task)
        self.task, self.warming, self.started = task, False, time.monotonic()

    def exit_code(self) -> int | None:
        for p in self._procs():
            with contextlib.suppress(Exception):
                p.join(timeout=1.0)
                return p.exitcode  # type: ignore[no-any-return]
        return None

    def kill(self) -> None:
        for p in self._procs():
            with contextlib.suppress(Exception):
                p.kill()
        if self.pool is not None:
            with contextlib.suppress(Exception):
                self.pool.shutdown(wait=False, cancel_futures=True)
        self.pool, self.future, self.task, self.warming = None, None, None, False

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True)
        self.pool, self.future, self.task = None, None, None


def run_local(
    tasks: list[RunTask],
    workers: int,
    emit: Callable[[dict[str, Any]], None],
    hard_grace: float = DEFAULT_HARD_GRACE,
) -> None:
    """Run tasks on ``workers`` worker processes, calling ``emit(row)`` in the driver for each."""
    if not tasks:
        return
    queue = deque(tasks)
    plugins = tasks[0].plugins
    slots = [_Slot(plugins) for _ in range(max(1, min(workers, len(tasks))))]
    startup_failures = 0
    try:
        for s in slots:
            s.start()
        while queue or any(s.task is not None for s in slots):
            for s in slots:
                if s.pool is None:
                    s.start()
                elif not s.warming and s.task is None and queue:
                    s.submit(queue.popleft())
            futures = [s.future for s in slots if s.future is not None]
            wait(futures, timeout=_POLL, return_when=FIRST_COMPLETED)
            now = time.monotonic()
            for s in slots:
                f = s.future
                if f is None:
                    continue
                if f.done():
                    if s.warming:
                        try:
                            f.result()
                            s.warming, s.future = False, None
                            startup_failures = 0
                        except BaseException as exc:
                            s.kill()
                            startup_failures += 1
                            if startup_failures >= 3:
                                raise MrdError(
                                    f"worker processes fail to start: {type(exc).__name__}: {exc}"
                                ) from exc
                        continue
                    task = s.task
                    assert task is not None
                    try:
                        row = f.result()
                    except WriteError:
                        raise
                    except BrokenProcessPool:
                        code = s.exit_code()
                        s.kill()
                        row = failed_row(
                            task, CRASHED, f"the worker process died (exit code {code}) during the run"
                        )
                    except Exception as exc:  # e.g. the task or its result could not be pickled
                        s.kill()
                        row = failed_row(task, ERROR, f"{type(exc).__name__}: {exc}".splitlines()[0][:500])
                    else:
                        s.task, s.future = None, None
                    emit(row)
                elif s.task is not None and now - s.started > s.task.time_limit + hard_grace:
                    task = s.task
                    s.kill()
                    emit(
                        failed_row(
                            task,
                            TIMEOUT,
                            f"no answer within the time limit of {task.time_limit:g} s + "
                            f"{hard_grace:g} s grace: the worker was killed",
                            wall_time_s=now - s.started,
                        )
                    )
                elif s.warming and now - s.started > 120 + hard_grace:
                    s.kill()
                    raise MrdError("a worker process did not start within 2 minutes")
    except BaseException:
        for s in slots:
            s.kill()
        raise
    for s in slots:
        s.close()


# ---- Dask ----------------------------------------------------------------------------------------------
def run_dask(
    tasks: list[RunTask],
    address: str,
    emit: Callable[[dict[str, Any]], None],
    hard_grace: float = DEFAULT_HARD_GRACE,
) -> None:
    """Run tasks on a Dask cluster (``distributed``); workers must see the output folder at the same path."""
    try:
        # imported by name: the optional dependency is Any to mypy whether or not it is installed
        Client = importlib.import_module("distributed").Client
    except ImportError:
        raise MrdError("--scheduler needs Dask: pip install 'mrd[cluster]'") from None
    if not tasks:
        return
    try:
        client = Client(address, timeout="20s", set_as_default=False)
    except Exception as exc:
        raise MrdError(f"cannot connect to the Dask scheduler at {address}: {exc}") from None
    token = uuid.uuid4().hex[:8]
    pending: dict[Any, RunTask] = {}
    try:
        for t in tasks:
            fut = client.submit(execute, t, key=f"mrd-run-{t.run_id}-{token}", pure=False, retries=0)
            pending[fut] = t
        seen_executing: dict[str, float] = {}
        last_check = 0.0
        while pending:
            # poll client-side states: a finished result can still be lost with its worker (then Dask
            # recomputes it), so nothing here blocks on a future that is not finished right now
            for f in [f for f in pending if f.status in ("finished", "error", "cancelled")]:
                task = pending[f]
                if f.status == "finished":
                    try:
                        row = f.result(timeout=30)
                    except Exception:
                        continue  # lost on the way: Dask recomputes it, look again later
                    pending.pop(f)
                    f.release()
                    emit(row)
                    continue
                pending.pop(f)
                err = f.exception() if f.status == "error" else None
                if isinstance(err, WriteError):
                    raise err
                # execute() raises only WriteError, so an error is the cluster's: KilledWorker means the
                # workers running this task died, distributed.scheduler.allowed-failures + 1 times
                killed = type(err).__name__ == "KilledWorker"
                message = (
                    f"the worker process died during the run ({err})"
                    if killed
                    else f"{type(err).__name__}: {err}"
                    if err is not None
                    else "the task was cancelled on the cluster"
                ).splitlines()[0][:500]
                f.release()
                emit(failed_row(task, CRASHED if killed else ERROR, message))
            now = time.monotonic()
            if pending and now - last_check > 2.0:
                last_check = now
                _dask_hard_guard(client, pending, seen_executing, now, hard_grace, emit)
            if pending:
                time.sleep(_POLL)
    finally:
        for f in pending:
            with contextlib.suppress(Exception):
                f.cancel()
        client.close()


def _executing_keys(dask_worker: Any) -> list[str]:
    """Run on each Dask worker: keys of the tasks executing right now (not merely queued there)."""
    state = getattr(dask_worker, "state", None)
    executing = getattr(state, "executing", None) if state is not None else None
    if executing is None:
        executing = getattr(dask_worker, "executing", None) or ()
    return [str(getattr(ts, "key", ts)) for ts in executing]


def _dask_hard_guard(
    client: Any,
    pending: dict[Any, RunTask],
    seen: dict[str, float],
    now: float,
    grace: float,
    emit: Callable[[dict[str, Any]], None],
) -> None:
    """Tasks executing past time limit + grace (give or take a poll): ``timeout``, restart the worker."""
    try:
        executing: dict[str, list[str]] = client.run(_executing_keys)
    except Exception:
        return
    by_key = {str(f.key): f for f in pending}
    for worker, keys in executing.items():
        for key in keys:
            if key not in by_key:
                continue
            first = seen.setdefault(key, now)
            fut = by_key[key]
            task = pending[fut]
            if now - first > task.time_limit + grace:
                pending.pop(fut)
                with contextlib.suppress(Exception):
                    fut.cancel()
                with contextlib.suppress(Exception):
                    client.restart_workers([worker])
                emit(
                    failed_row(
                        task,
                        TIMEOUT,
                        f"no answer within the time limit of {task.time_limit:g} s + "
                        f"{grace:g} s grace: the worker was restarted",
                        wall_time_s=now - first,
                    )
                )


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
) -> BatchReport:
    """Run every run of ``spec`` that ``out`` does not already hold (``ok``; any status without retry).

    ``on_start(total, to_run)`` is called once before running, ``on_row(row)`` after each result part is
    written.
    """
    out_dir = Path(out)
    plan = plan or plan_runs(spec, out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / RESULTS_DIR).mkdir(exist_ok=True)
        if spec.detail != "none":
            (out_dir / RUNS_DIR).mkdir(exist_ok=True)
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

    def emit(row: dict[str, Any]) -> None:
        if row["status"] != OK:  # also when the driver saw the worker die after the recording was renamed
            with contextlib.suppress(OSError):
                (out_dir / RUNS_DIR / f"{row['run_id']}.rrd").unlink(missing_ok=True)
        try:
            write_result(out_dir, row)
        except OSError as exc:
            raise WriteError(f"{result_path(out_dir, row['run_id'])}: {exc.strerror or exc}") from None
        if on_row is not None:
            on_row(row)

    try:
        if scheduler:
            run_dask(todo, scheduler, emit, hard_grace)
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
            {"run_id": t.run_id, "scenario": t.scenario.name, "planner": t.planner, "seed": t.scenario.seed}
            for t in plan.tasks
        ],
    }
    dest = out / "batch.json"
    with tempfiles.atomic_file(dest) as fh:
        fh.write((json.dumps(doc, indent=1) + "\n").encode("utf-8"))


def summary_rows(results: Any) -> list[dict[str, Any]]:
    """Per planner: runs, ok, failed, success rate (over all runs), collisions, median wall time."""
    rows: list[dict[str, Any]] = []
    if results is None or len(results) == 0:
        return rows
    for planner, g in results.groupby("planner", sort=True):
        ok = g[g["status"] == OK]
        wall = ok["wall_time_s"].dropna()
        rows.append(
            {
                "planner": str(planner),
                "runs": len(g),
                "ok": len(ok),
                "failed": len(g) - len(ok),
                "success_rate": float(ok["success"].fillna(False).astype(bool).sum()) / len(g),
                "collisions": int(ok["collisions"].fillna(0).sum()),
                "median_wall_s": float(wall.median()) if len(wall) else math.nan,
            }
        )
    return rows
