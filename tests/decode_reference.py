"""The reference decoder (a test oracle, not shipped): one file, robot by robot, entities gathered from all
their chunks and sorted by step, written the plain way. Until issue 22 it was the production decoder of
files the bulk pass found unusual; now ``mrd.analysis.decode_bulk`` decodes every file (split and unsorted
entities too) and names the problem of one it refuses, and it must agree with this module on every file:
the decoded columns of a well-formed one, and refusing the same ones (tests/test_analysis_fastpaths.py,
tests/test_decoders_agree.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from mrd.analysis import names as n
from mrd.analysis.decode import (
    _PLANNER_FIELDS,
    _PLANNER_SOURCES,
    _POSITIONS,
    _SCALARS,
    _cells,
    _conflict_table,
    _Entity,
    _escape_table,
    _flat,
    _head,
    _info,
    _planner_entity,
    _points,
    _robots_table,
    _sensed,
)
from mrd.analysis.read import ReadFile, RecordingError, _short
from mrd.analysis.tables import PLANNER_COLUMNS, Columns, RawRun

from mrd import schema


def decode_one_or_error(f: ReadFile) -> RawRun | RecordingError:
    try:
        return decode_one(f)
    except RecordingError as exc:
        return exc


def decode_one(f: ReadFile) -> RawRun:
    try:
        return _decode(f.p, f.run, f.props, f.static, f.temporal)
    except RecordingError:
        raise
    except (ValueError, KeyError, TypeError, IndexError, pa.ArrowException) as exc:
        raise RecordingError(f.p, f"corrupt recording ({_short(exc, f.p)})") from None


def _decode(
    p: Path,
    run: str,
    props: dict[str, Any],
    static: dict[str, dict[str, Any]],
    temporal: dict[str, list[pa.RecordBatch]],
) -> RawRun:
    """One file, robot by robot: the reference decoder (``decode_bulk`` must agree with it), whose checks
    name the first problem of a file that is not a well-formed recording."""
    h = _head(p, props, static)
    ids, paths, n_steps = h.ids, h.paths, h.n_steps
    n_robots = len(ids)

    # positions 0..T
    if schema.ROBOTS not in temporal:
        raise RecordingError(p, "no robot positions (/world/robots)")
    pos_e = _Entity(temporal[schema.ROBOTS])
    values, lengths = _flat(pos_e.column(_POSITIONS))
    # ``steps`` is checked against the rows the file holds before anything is sized by it (a crafted
    # steps = 2**40 would otherwise allocate 8 TiB)
    if n_steps < 0 or len(pos_e.steps) != n_steps + 1:
        raise RecordingError(
            p, f"its steps property says {n_steps} steps, but it holds positions at {len(pos_e.steps)} steps "
            "(truncated or corrupt)",
        )
    if not np.array_equal(pos_e.steps, np.arange(n_steps + 1)) or not np.all(lengths == n_robots):
        raise RecordingError(
            p, f"positions do not cover steps 0..{n_steps} with {n_robots} robots each (truncated or corrupt)"
        )
    cells = _cells(p, _points(values), h, n_steps).reshape(n_steps + 1, n_robots, 2)

    # moves: actions, cross-checked against positions. A file with several faults is refused for the first
    # by check (every robot's row count, then every robot's steps, then every robot's values), as
    # analysis/decode_bulk.py checks them
    actions = np.full((n_steps + 1, n_robots), None, dtype=object)
    moves: dict[int, _Entity] = {}
    for i, name in enumerate(paths):
        ent = temporal.get(schema.robot_entity(name, "move"))
        if ent is None:
            if n_steps == 0:
                continue
            raise RecordingError(p, f"no moves for robot {ids[i]} (/robots/{name}/move)")
        moves[i] = _Entity(ent)
        if len(moves[i].steps) != n_steps:
            raise RecordingError(p, f"moves of robot {ids[i]} do not cover steps 0..{n_steps - 1}")
    for i, mv in moves.items():
        if not np.array_equal(mv.steps, np.arange(n_steps)):
            raise RecordingError(p, f"moves of robot {ids[i]} do not cover steps 0..{n_steps - 1}")
    for i, mv in moves.items():
        fx, fy, tx, ty = (mv.scalars(c).astype(np.int64) for c in ("from_x", "from_y", "to_x", "to_y"))
        if not (
            np.array_equal(fx, cells[:-1, i, 0])
            and np.array_equal(fy, cells[:-1, i, 1])
            and np.array_equal(tx, cells[1:, i, 0])
            and np.array_equal(ty, cells[1:, i, 1])
        ):
            raise RecordingError(p, f"moves of robot {ids[i]} disagree with /world/robots positions")
        actions[:-1, i] = mv.scalars("action")

    # robot-major order (all steps of robot 0, then robot 1, ...), the order metrics sort into anyway
    steps: Columns = {
        n.STEP: np.tile(np.arange(n_steps + 1, dtype=np.int64), n_robots),
        n.ROBOT: np.repeat(np.arange(n_robots, dtype=np.int64), n_steps + 1),
        n.X: cells[:, :, 0].T.reshape(-1),
        n.Y: cells[:, :, 1].T.reshape(-1),
        n.ACTION: actions.T.reshape(-1),
    }
    robots = _robots_table(h)
    planner = _planner_table(paths, temporal, n_steps)
    conflicts = _conflict_table(p, ids, temporal)
    escapes = _escape_table(p, ids, temporal)
    sensed = _sensed(temporal, h.width, h.height)
    info = _info(p, run, props, h)
    tables = {
        "robots": robots, "steps": steps, "conflicts": conflicts, "escapes": escapes, "planner": planner,
    }  # fmt: skip
    return RawRun(run, str(p), info, tables, h.truth, sensed)


def _planner_table(paths: list[str], temporal: dict[str, list[pa.RecordBatch]], n_steps: int) -> Columns:
    """Planner bookkeeping for steps 0..T-1 of every robot that has any (filled by step index, no joins)."""
    value_cols = PLANNER_COLUMNS[3:]
    blocks: list[Columns] = []
    for i, name in enumerate(paths):
        cols = {c: np.full(n_steps, np.nan) for c in value_cols}
        found = False
        for metric in _PLANNER_SOURCES:
            entity = _planner_entity(name, metric)
            if entity not in temporal:
                continue
            e = _Entity(temporal[entity])
            ok = (e.steps >= 0) & (e.steps < n_steps)
            idx = e.steps[ok]
            found = True
            if metric is None:
                for c in _PLANNER_FIELDS:
                    if e.has(c):
                        cols[c][idx] = e.scalars(c)[ok].astype(np.float64)
            else:
                values = e.scalars(_SCALARS)[ok].astype(np.float64)
                target = cols[metric]
                fill = np.isnan(target[idx])  # expansions: D* rows win, the metric fills steps without them
                target[idx[fill]] = values[fill]
        if found:
            cols[n.STEP] = np.arange(n_steps, dtype=np.int64)
            cols[n.ROBOT] = np.full(n_steps, i, dtype=np.int64)
            blocks.append(cols)
    if not blocks:
        return {}
    return {c: np.concatenate([b[c] for b in blocks]) for c in PLANNER_COLUMNS[1:]}
