"""The results table of a batch: one Parquet part per run (``OUT/results/<id>.parquet``), its columns
(one schema: ``RESULT_SCHEMA``), writing a part whole or not at all, and reading them all back."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from mrd import tempfiles
from mrd.settings import SETTING_KINDS
from mrd.validate import VIOLATION_KINDS

OK, ERROR, TIMEOUT, CRASHED = "ok", "error", "timeout", "crashed"
STATUSES = (OK, ERROR, TIMEOUT, CRASHED)
RUNS_DIR = "runs"
RESULTS_DIR = "results"
DEFAULT_HARD_GRACE = 30.0
"""Seconds past ``time_limit`` after which the driver kills a worker that has not answered."""
TIMING_COLUMNS: tuple[str, ...] = ("wall_time_s", "host", "finished_at")
"""Columns that differ between two executions of the same run (everything else is deterministic)."""
POLL_SECONDS = 0.2
"""How often the driver looks at its workers."""

# ---- the results table ---------------------------------------------------------------------------------
_COLLISION_COLS = tuple(f"collisions_{k}" for k in VIOLATION_KINDS)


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
    "isr",
    "csr",
    "soc_lb",
    "makespan_lb",
    "soc_ratio",
    "makespan_ratio",
)
"""Result columns copied from ``mrd analyze``'s run metrics."""

_METRIC_KINDS = {"success": "bool", "reached_all": "bool", "sum_of_lengths": "float", "isr": "float",
                 "csr": "float", "soc_ratio": "float", "makespan_ratio": "float"}  # fmt: skip
"""Metric columns that are not integers."""

COLUMN_KINDS: tuple[tuple[str, str], ...] = (
    ("run_id", "str"),
    ("scenario", "str"),
    ("family", "str"),
    ("source", "str"),
    ("map", "str"),
    ("width", "int"),
    ("height", "int"),
    ("robots", "int"),
    ("planner", "str"),
    *SETTING_KINDS.items(),  # seed, cost, corner_cutting, connectivity, sensing_radius, max_steps
    ("detail", "str"),
    ("status", "str"),
    ("outcome", "str"),
    *((c, _METRIC_KINDS.get(c, "int")) for c in METRIC_COLUMNS),
    ("deadlocks", "int"),
    ("error", "str"),
    ("traceback", "str"),
    ("rrd", "str"),
    ("mrd_version", "str"),
    ("wall_time_s", "float"),
    ("host", "str"),
    ("finished_at", "time"),
)
"""The one list of result columns, in order, with their kinds (docs/batch.md lists them for users)."""

RESULT_COLUMNS: tuple[str, ...] = tuple(name for name, _ in COLUMN_KINDS)


def _schema() -> Any:
    """The Arrow schema of a result part, from ``COLUMN_KINDS`` (pyarrow is imported only when needed)."""
    import pyarrow as pa

    types = {"str": pa.string(), "int": pa.int64(), "bool": pa.bool_(), "float": pa.float64(),
             "time": pa.timestamp("us", tz="UTC")}  # fmt: skip
    return pa.schema([(name, types[kind]) for name, kind in COLUMN_KINDS])


def result_path(out: Path, run_id: str) -> Path:
    return out / RESULTS_DIR / f"{run_id}.parquet"


def write_result(out: Path, row: dict[str, Any]) -> Path:
    """Write one row as ``OUT/results/<id>.parquet``: temp file, fsync, rename, fsync of the folder (never
    half a part; once this returns the part survives a crash)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    dest = result_path(out, row["run_id"])
    tempfiles.make_dirs(dest.parent)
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
