"""Output of analyses: JSON-safe values, ``mrd analyze --format json``, and the text tables.

Column lists and formats live here; ``mrd.analysis.report`` computes the analyses (and re-exports these
names, where callers have imported them from).
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from mrd.analysis import names as n
from mrd.analysis import per_run

from mrd.events import CONFLICT_KINDS
from mrd.validate import VIOLATION_KINDS

if TYPE_CHECKING:
    from mrd.analysis.report import Analysis


def plain_value(v: Any) -> Any:
    """JSON-safe scalar: NA/NaN -> None, numpy -> Python, inf kept as a string."""
    if v is None or v is pd.NA:
        return None
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer, int)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        f = float(v)
        if math.isnan(f):
            return None
        return f if math.isfinite(f) else ("inf" if f > 0 else "-inf")
    if isinstance(v, tuple | list):
        return [plain_value(x) for x in v]
    return v


def _records_by_run(table: pd.DataFrame) -> dict[Any, list[dict[str, Any]]]:
    """A table's rows as records, per run, in table order."""
    out: dict[Any, list[dict[str, Any]]] = {}
    if not table.empty:
        for rec in table.to_dict("records"):
            out.setdefault(rec[n.RUN], []).append(rec)
    return out


def to_json(a: Analysis) -> dict[str, Any]:
    """One object: ``runs`` (a summary per run, with robots and deadlocks) and ``skipped`` files."""
    # every table is turned into records once and split by run here (not filtered run by run: that was
    # quadratic in the number of runs)
    lo = a.loaded
    files = dict(zip(lo.runs[n.RUN], lo.runs[n.FILE], strict=True)) if not lo.runs.empty else {}
    ids_by_run: dict[Any, dict[Any, Any]] = {}
    for run, robot, rid in zip(
        lo.robots[n.RUN], lo.robots[n.ROBOT].tolist(), lo.robots[n.ROBOT_ID], strict=True
    ):
        ids_by_run.setdefault(run, {})[robot] = rid
    robots_by_run = _records_by_run(a.robot_table)
    dead_by_run = _records_by_run(a.deadlocks)
    runs_out: list[dict[str, Any]] = []
    for row in a.run_table.to_dict("records"):
        run = row[n.RUN]
        ids = ids_by_run.get(run, {})
        robots = [_robot_json(rr, ids) for rr in robots_by_run.get(run, [])]
        deadlocks = [_deadlock_json(d, ids) for d in dead_by_run.get(run, [])]
        runs_out.append(_run_json(row, plain_value(files[run]) if run in files else None, deadlocks, robots))
    o = a.options
    return {
        "runs": runs_out,
        "skipped": [{"file": e.file, "error": e.reason} for e in a.skipped],
        "options": {
            "stall_k": o.k,
            "stall_distance": o.distance,
            "livelock_max_period": o.max_period,
            "livelock_min_repeats": o.min_repeats,
            "revisit_min_visits": o.min_visits,
        },
    }


def _robot_json(rr: dict[str, Any], ids: dict[Any, Any]) -> dict[str, Any]:
    return {
        "id": ids.get(rr[n.ROBOT], str(rr[n.ROBOT])),
        "index": plain_value(rr[n.ROBOT]),
        **{c: plain_value(rr[c]) for c in ROBOT_JSON_COLS},
    }


def _deadlock_json(d: dict[str, Any], ids: dict[Any, Any]) -> dict[str, Any]:
    item: dict[str, Any] = {
        n.KIND: d[n.KIND],
        n.STEP: plain_value(d[n.STEP]),
        "robots": [ids.get(i, str(i)) for i in d[n.ROBOTS_INVOLVED]],
        n.RESOLVED: plain_value(d.get(n.RESOLVED)),
    }
    for c in (n.PERIOD, n.DURATION, n.VISITS):
        if plain_value(d[c]) is not None:
            item[c] = plain_value(d[c])
    if plain_value(d[n.CELL_X]) is not None:
        item["cell"] = [plain_value(d[n.CELL_X]), plain_value(d[n.CELL_Y])]
    return item


RUN_JSON_COLS = [
    n.SCENARIO, n.FAMILY, n.PLANNER, n.SEED, n.STATUS, n.STEPS_TAKEN, n.SUCCESS, n.REACHED_ALL, n.MAKESPAN,
    n.SUM_OF_COSTS, n.SUM_OF_LENGTHS,
]  # fmt: skip
"""Run fields of ``mrd analyze --format json``, after file and run (counts follow, grouped by kind)."""


def _run_json(
    row: dict[str, Any], file: Any, deadlocks: list[dict[str, Any]], robots: list[dict[str, Any]]
) -> dict[str, Any]:
    return {
        n.FILE: file,
        n.RUN: row[n.RUN],
        **{c: plain_value(row.get(c)) for c in RUN_JSON_COLS},
        "n_robots": plain_value(row.get(n.ROBOTS)),
        n.COLLISIONS: {k: plain_value(row.get(n.collision_col(k), 0)) for k in VIOLATION_KINDS},
        "collisions_total": plain_value(row.get(n.COLLISIONS, 0)),
        n.CONFLICTS: {k: plain_value(row.get(n.conflict_col(k), 0)) for k in CONFLICT_KINDS},
        n.ESCAPES: plain_value(row.get(n.ESCAPES, 0)),
        n.UNRESOLVED: plain_value(row.get(n.UNRESOLVED, 0)),
        "deadlocks": deadlocks,
        "robots": robots,
    }


RUN_SUMMARY_COLS = [
    n.RUN,
    n.SCENARIO,
    n.PLANNER,
    n.ROBOTS,
    n.STATUS,
    n.STEPS_TAKEN,
    n.MAKESPAN,
    n.SUM_OF_COSTS,
    n.SUM_OF_LENGTHS,
    n.COLLISIONS,
    n.CONFLICTS,
    n.ESCAPES,
    n.UNRESOLVED,
    n.STALLS,
    n.LIVELOCKS,
    n.REVISITS,
]
ROBOT_SUMMARY_COLS = [
    n.ROBOT_ID,
    n.REACHED,
    n.ARRIVAL_STEP,
    n.MOVES,
    n.WAITS,
    n.LENGTH,
    n.DEVIATION,
    n.DEVIATION_VS_SOLO,
    n.REPLANS,
    n.CONFLICTS,
]
ROBOT_JSON_COLS = [
    c2
    for c in ROBOT_SUMMARY_COLS[1:]  # the id is written separately
    for c2 in ((n.SOLO_LENGTH, c) if c == n.DEVIATION_VS_SOLO else (c,))
]
"""Per-robot fields of ``mrd analyze --format json``: the summary columns plus the solo optimum."""


COMPACT_COLS = [
    n.RUN,
    n.SCENARIO,
    n.PLANNER,
    n.ROBOTS,
    n.STATUS,
    n.SUCCESS,
    n.MAKESPAN,
    n.SUM_OF_COSTS,
    n.COLLISIONS,
    n.UNRESOLVED,
]
"""``mrd analyze``'s default run table (``--wide``: ``RUN_SUMMARY_COLS``); ``run`` only when the robot
tables that follow name runs (at most ``PER_ROBOT_LIMIT`` runs)."""
COMPACT_HEADERS = {n.SUM_OF_COSTS: "soc", n.UNRESOLVED: "deadlocks"}
TABLE_WIDTH = 100
"""The compact tables' widest line: names are shortened in the middle (``paper/cro~ing-fig38``) to fit."""


def shown_status(status: str, collisions: Any) -> str:
    """A run's status as tables show it: ``collided`` rather than ``solved`` when the validator found
    violations (every robot home, but not a solution)."""
    hit = collisions is not None and collisions is not pd.NA and collisions > 0
    return "collided" if status == "solved" and hit else status


def _shorten(text: object, limit: int) -> str:
    t = str(text)
    if len(t) <= limit:
        return t
    head = (limit - 1) // 2
    return t[:head] + "~" + t[len(t) - (limit - 1 - head) :]


def compact_table(rt: pd.DataFrame, with_run: bool, width: int = TABLE_WIDTH) -> str:
    """The default run table: at most ``width`` characters a line (names shortened to fit)."""
    cols = [c for c in COMPACT_COLS if c in rt.columns and (with_run or c != n.RUN)]
    out = rt[cols].copy()
    if n.STATUS in out.columns and n.COLLISIONS in out.columns:
        out[n.STATUS] = [shown_status(s, c) for s, c in zip(out[n.STATUS], out[n.COLLISIONS], strict=True)]
    if n.SUCCESS in out.columns:
        out[n.SUCCESS] = out[n.SUCCESS].map(lambda v: "yes" if v is True or v == 1 else "no")
    return _fit(out.rename(columns=COMPACT_HEADERS), (n.RUN, n.SCENARIO, n.PLANNER), width)


def _fit(df: pd.DataFrame, name_cols: Sequence[str], width: int = TABLE_WIDTH) -> str:
    """``df`` as text, its longest names (``name_cols``) shortened in the middle until lines fit ``width``."""
    out = df.copy()
    text = _fmt(out)
    names = [c for c in name_cols if c in out.columns]
    longest = {c: int(out[c].astype(str).str.len().max()) for c in names}
    while names and max(len(line) for line in text.splitlines()) > width:
        widest = max(names, key=lambda c: longest[c])
        if longest[widest] <= 8:
            break
        longest[widest] -= 1
        out[widest] = df[widest].map(lambda v, k=longest[widest]: _shorten(v, k))
        text = _fmt(out)
    return text


def _fmt(df: pd.DataFrame) -> str:
    if df.empty:
        return "(none)"
    out = df.copy()
    for c in out.columns:  # nullable integers print <NA>; show "-" like missing floats
        if isinstance(out[c].dtype, pd.Int64Dtype):
            out[c] = out[c].map(lambda v: "-" if v is pd.NA else str(v))
    return str(out.to_string(index=False, float_format=_float3, na_rep="-"))


def _float3(v: float) -> str:
    """Three decimals, and never ``-0.000`` (a difference of -0.0001 is no difference)."""
    text = f"{v:.3f}"
    return "0.000" if text == "-0.000" else text


def _robot_names(robots: Iterable[int], ids: dict[int, str]) -> str:
    """Robot indices as their ids (tables show R40, never the 0-based index 39)."""
    return ", ".join(str(ids.get(i, i)) for i in robots)


PER_ROBOT_LIMIT = 5
"""``text_report`` lists robots, collisions and deadlocks run by run for at most this many runs."""


def text_report(a: Analysis, per_robot_limit: int = PER_ROBOT_LIMIT, *, wide: bool = False) -> str:
    """Human-readable tables: one line per run; robots, collisions and deadlocks for a few runs.

    The run table is the compact one (``compact_table``, 100 columns) unless ``wide``."""
    parts = []
    rt = a.run_table
    if rt.empty:
        return "no runs"
    if wide:
        wide_cols = [*RUN_SUMMARY_COLS[:5], n.SUCCESS, *RUN_SUMMARY_COLS[5:], *n.COMMUNITY_COLS]
        parts.append(_fmt(rt[[c for c in wide_cols if c in rt.columns]]))
    else:
        parts.append(compact_table(rt, with_run=len(rt) <= per_robot_limit))
    if len(rt) <= per_robot_limit:
        for run in rt[n.RUN]:
            r = a.robot_table[a.robot_table[n.RUN] == run]
            parts.append(f"\n{run}: robots\n" + _fmt(r[[c for c in ROBOT_SUMMARY_COLS if c in r.columns]]))
            ids = dict(zip(r[n.ROBOT], r[n.ROBOT_ID], strict=True))
            named = functools.partial(_robot_names, ids=ids)
            v = a.violations[a.violations[n.RUN] == run].drop(columns=[n.RUN])
            if not v.empty:
                v[n.ROBOTS_INVOLVED] = v[n.ROBOTS_INVOLVED].map(named)
                parts.append(f"{run}: validator violations\n" + _fmt(v))
            d = a.deadlocks[a.deadlocks[n.RUN] == run].drop(columns=[n.RUN]).dropna(axis=1, how="all")
            if not d.empty:
                d[n.ROBOTS_INVOLVED] = d[n.ROBOTS_INVOLVED].map(named)
                parts.append(f"{run}: deadlocks\n" + _fmt(d))
    else:
        parts.append("\nsuccess rate vs robots\n" + _fmt(per_run.success_vs_robots(rt)))
        cc = per_run.conflict_counts(a.loaded.conflicts, a.loaded.runs)
        if wide:
            parts.append("\nconflicts by planner and family\n" + _fmt(cc))
        else:
            short = {c: c.removeprefix("conflicts_") for c in cc.columns if c.startswith("conflicts_")}
            cc = cc.rename(columns={**short, n.CONFLICTS: "total"})
            parts.append("\nconflicts by planner and family\n" + _fit(cc, (n.FAMILY, n.PLANNER)))
    return "\n".join(parts)


def natural_key(name: object) -> tuple[object, ...]:
    """Sort key that puts R2 before R10: digit runs compare as numbers."""
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", str(name)))


