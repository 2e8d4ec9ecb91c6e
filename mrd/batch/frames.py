"""A batch row's run metrics, from the run's tables.

The tables come from the run's events (``mrd.analysis.from_events``, an analysis concept: the same tables
``mrd analyze`` reads back from a recording), and the metrics from ``mrd analyze``'s own functions, so
that a batch row agrees with what ``mrd analyze`` reports for the same run.
"""

from __future__ import annotations

from typing import Any

from mrd.analysis.tables import RunTables


def run_metrics_row(lo: RunTables) -> dict[str, Any]:
    """The run-level metrics of a one-run ``RunTables``, computed by ``mrd analyze``'s own functions."""
    from mrd.analysis.report import plain_value, run_table

    row = run_table(lo).iloc[0].to_dict()
    return {k: plain_value(v) for k, v in row.items()}
