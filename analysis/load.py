"""Read mrd ``.rrd`` recordings (docs/recording-schema.md, schema versions 1 and 2) into tidy pandas tables.

The work is split by what it touches: ``mrd.analysis.read`` reads files and their chunks through the Rerun
SDK; ``mrd.analysis.decode_bulk`` decodes a batch of read files together (one Arrow/numpy pass per kind
of column; entities split over several chunks in any order are gathered and sorted by ``step`` first) and
names the problem of a file it refuses; ``mrd.analysis.tables`` builds the tables
(``RunTables``, columns in its docstring). This module loads: one file, or many in batches, in worker
processes when they pay. Anything that is not a complete mrd recording of a schema version we know is
refused with a ``RecordingError`` naming the file, because metrics computed from half a run look just
like real ones.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from mrd.analysis.decode import _connectivity as _connectivity
from mrd.analysis.decode import gather
from mrd.analysis.decode_bulk import decode_files as decode_files
from mrd.analysis.read import ReadFile
from mrd.analysis.read import RecordingError as RecordingError
from mrd.analysis.read import find_recordings as find_recordings
from mrd.analysis.read import run_keys as run_keys
from mrd.analysis.tables import MISSING_INT as MISSING_INT
from mrd.analysis.tables import PLANNER_COLUMNS as PLANNER_COLUMNS
from mrd.analysis.tables import TABLE_COLUMNS as TABLE_COLUMNS
from mrd.analysis.tables import RawRun as RawRun
from mrd.analysis.tables import RunTables, build_tables
from mrd.analysis.tables import combine as combine

Loaded = RunTables
"""The tables of many loaded runs (``mrd.analysis.tables.RunTables``; the name callers have used)."""


@dataclass
class RunData:
    """Everything analysis needs from one recording."""

    run: str
    file: str
    info: dict[str, Any]
    robots: pd.DataFrame
    steps: pd.DataFrame
    conflicts: pd.DataFrame
    escapes: pd.DataFrame
    planner: pd.DataFrame
    truth: npt.NDArray[np.uint8]
    sensed: npt.NDArray[np.bool_]


# ---- loading: one file, or many in batches ----------------------------------------------------------
def load_run(path: str | os.PathLike[str], run: str | None = None) -> RunData:
    """Read one recording; raises RecordingError (naming the file) for anything but a complete mrd run."""
    raw = _read(path, run)
    t = build_tables([raw])
    return RunData(raw.run, raw.file, raw.info, t["robots"], t["steps"], t["conflicts"], t["escapes"],
                   t["planner"], raw.truth, raw.sensed)  # fmt: skip


def _read(path: str | os.PathLike[str], run: str | None = None) -> RawRun:
    item = decode_files([gather(Path(path), run)])[0]
    if isinstance(item, RecordingError):
        raise item
    return item


def _load_batch(batch: list[tuple[str, str]]) -> list[RawRun | RecordingError]:
    """Read (file, run key) pairs and decode them together; errors are returned in place of their run."""
    out: list[RawRun | RecordingError | None] = [None] * len(batch)
    read: list[ReadFile] = []
    where: list[int] = []
    for k, (file, key) in enumerate(batch):
        try:
            read.append(gather(Path(file), key))
            where.append(k)
        except RecordingError as exc:
            out[k] = exc
    for k, item in zip(where, decode_files(read), strict=True):
        out[k] = item
    return [x for x in out if x is not None]


POOL_MIN_SECONDS = 4.0
"""Worker processes are started only for loads estimated to take longer than this in one process: each
worker costs about half a second of CPU to start (imports) plus the pickling of what it read. Measured on
2 idle CPUs (1,000 small recordings and subsets of them): two workers save 4% of the wall time on a 1.5 s
load (at +50% CPU), 11% on 2.7 s (+46%) and 28% on 4.8 s (+24%)."""
BATCH_SIZE = 32
"""Files read and decoded together (one Arrow/numpy pass per kind of column; bounded so that progress
moves and memory stays small)."""


def usable_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def auto_workers(files_left: int, seconds_per_file: float) -> int:
    """Worker processes worth starting for ``files_left`` files that take ``seconds_per_file`` of CPU each
    here: 1 (none) unless the work is long and at least two CPUs are idle enough to take it."""
    if files_left * seconds_per_file < POOL_MIN_SECONDS:
        return 1
    try:
        others = max(os.getloadavg()[0] - 1.0, 0.0)  # the load average counts this process too
    except OSError:  # pragma: no cover
        others = 0.0
    free = int(usable_cpus() - others)
    return min(free, 8) if free >= 2 else 1


def iter_load(
    files: Sequence[str | os.PathLike[str]],
    workers: int | None = None,
    batch_size: int = BATCH_SIZE,
    progress: Callable[[int], None] | None = None,
) -> list[RawRun | RecordingError]:
    """Load files, keeping input order; errors are returned, not raised.

    ``workers=None`` decides from measurement: the first batch is loaded here and timed, and the rest
    goes to worker processes only if ``auto_workers`` says they pay. ``workers=1`` never starts any."""
    paths = [Path(f) for f in files]
    jobs = list(zip(map(str, paths), run_keys(paths), strict=True))
    batches = [jobs[i : i + batch_size] for i in range(0, len(jobs), batch_size)]
    out: list[RawRun | RecordingError] = []
    done = 0
    if workers is None:
        workers = 1
        if len(batches) > 1 and usable_cpus() > 1:
            t0 = time.process_time()
            out.extend(_load_batch(batches[0]))
            if progress:
                progress(len(batches[0]))
            done = 1
            per_file = (time.process_time() - t0) / len(batches[0])
            workers = auto_workers(len(jobs) - len(batches[0]), per_file)
    rest = batches[done:]
    if workers <= 1 or len(rest) <= 1:
        for b in rest:
            out.extend(_load_batch(b))
            if progress:
                progress(len(b))
        return out
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        for b, res in zip(rest, pool.map(_load_batch, rest), strict=True):
            out.extend(res)
            if progress:
                progress(len(b))
    return out


def load_many(
    paths: Iterable[str | os.PathLike[str]],
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> Loaded:
    """Load files and directories (every ``*.rrd`` below them); unreadable files are skipped and reported."""
    explicit, found = find_recordings(paths)
    return combine(iter_load([*explicit, *found], workers=workers, progress=progress))
