"""Batches: sweeps of scenarios x planners x seeds, on one machine or a Dask cluster (docs/batch.md).

``load_spec`` reads and validates a TOML spec, ``run_batch`` runs what the output folder does not hold
yet, ``load_results`` reads the results table back (one Parquet part per run).
"""

from __future__ import annotations

from typing import Any

__all__ = ["BatchSpec", "SpecError", "load_results", "load_spec", "plan_runs", "run_batch", "run_id"]


def __getattr__(name: str) -> Any:
    # lazy: ``mrd batch --help`` should not import pandas/pyarrow
    if name in ("BatchSpec", "SpecError", "load_spec"):
        from mrd.batch import spec

        return getattr(spec, name)
    if name == "load_results":
        from mrd.batch.results import load_results

        return load_results
    if name in ("plan_runs", "run_id"):
        from mrd.batch import plan

        return getattr(plan, name)
    if name == "run_batch":
        from mrd.batch.runner import run_batch

        return run_batch
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
