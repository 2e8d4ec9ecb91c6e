"""The bulk decoder: many read files (``mrd.analysis.read``) decoded together, one Arrow/numpy pass per
kind of column instead of one per robot and file. Exactly ``decode_one``'s result for well-formed files;
anything else (a missing or split entity, a file ``decode_one`` would refuse, ...) raises ``_Anomaly`` so
that those files are decoded one by one (``mrd.analysis.load.decode_files``)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
from mrd.analysis import names as n
from mrd.analysis.decode import (
    _CONFLICT,
    _MOVE,
    _PLANNER_FIELDS,
    _PLANNER_SOURCES,
    _POSITIONS,
    _SCALARS,
    _flat,
    _Head,
    _head,
    _info,
    _planner_entity,
    _points,
    _robots_table,
    _sensed,
)
from mrd.analysis.decode_one import _escape_table
from mrd.analysis.read import ReadFile
from mrd.analysis.tables import MISSING_INT, PLANNER_COLUMNS, Columns, RawRun

from mrd import schema


class _Anomaly(Exception):
    """``decode_bulk`` met something it does not handle: ``files`` (indices) if it knows where."""

    def __init__(self, files: Iterable[int] = ()) -> None:
        super().__init__()
        self.files = set(files)


def _owners(counts: npt.NDArray[np.int64]) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """For consecutive segments of ``counts`` rows: each row's segment, and each row's index within it."""
    starts = np.cumsum(counts) - counts
    owner = np.repeat(np.arange(len(counts)), counts)
    return owner, np.arange(int(counts.sum())) - starts[owner]


def _segments(
    rbs: list[pa.RecordBatch], owner_file: npt.NDArray[np.int64]
) -> tuple[pa.RecordBatch, npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Record batches of one kind of entity (one per segment) as one batch: (batch, per row: segment, row
    within the segment, step). Steps must increase strictly within a segment."""
    big = rbs[0] if len(rbs) == 1 else pa.concat_batches(rbs)  # ArrowInvalid unless the schemas agree
    counts = np.array([rb.num_rows for rb in rbs], dtype=np.int64)
    seg, row = _owners(counts)
    steps = np.asarray(big.column(n.STEP).to_numpy(), dtype=np.int64)
    unsorted = (row[1:] > 0) & (steps[1:] <= steps[:-1])
    if unsorted.any():
        raise _Anomaly(owner_file[seg[1:][unsorted]].tolist())
    return big, seg, row, steps


def _bulk_scalars(
    big: pa.RecordBatch, names: Sequence[str], file_of_row: npt.NDArray[np.int64]
) -> dict[str, npt.NDArray[Any]]:
    """Columns that must hold exactly one instance per row, as numpy (``_Anomaly`` naming the files of rows
    that do not)."""
    out: dict[str, npt.NDArray[Any]] = {}
    for c in names:
        arr = big.column(c)
        offsets = arr.offsets.to_numpy()
        bad = offsets[1:] - offsets[:-1] != 1
        if arr.null_count:
            bad |= arr.is_null().to_numpy(zero_copy_only=False)
        if bad.any():
            raise _Anomaly(file_of_row[bad].tolist())
        values = arr.values.slice(int(offsets[0]), len(arr))
        if values.null_count:
            raise _Anomaly()
        out[c] = values.to_numpy(zero_copy_only=False)
    return out


def decode_bulk(files: Sequence[ReadFile]) -> list[RawRun]:
    """Decode many files with one Arrow/numpy pass per kind of column instead of one per robot and file.

    Exactly ``decode_one``'s result for well-formed files; anything else (a missing or split entity, a file
    ``decode_one`` would refuse, ...) raises ``_Anomaly`` so that those files are decoded one by one."""
    try:
        return _bulk(files)
    except _Anomaly:
        raise
    except Exception as exc:  # an unexpected shape somewhere: the careful path decides
        raise _Anomaly() from exc


def _one_batch(f: ReadFile, entity: str) -> pa.RecordBatch | None:
    batches = f.temporal.get(entity)
    if batches is None:
        return None
    if len(batches) != 1:  # split over chunks: decode_one gathers and sorts them
        raise _Anomaly()
    return batches[0]


def _bulk(files: Sequence[ReadFile]) -> list[RawRun]:
    heads, infos = _heads(files)
    T = np.array([h.n_steps for h in heads], dtype=np.int64)
    R = np.array([len(h.ids) for h in heads], dtype=np.int64)
    cells, cell0 = _bulk_positions(files, heads, T, R)
    f_of, r_of, steps, actions_of = _bulk_moves(files, heads, T, R, cells, cell0)

    # steps tables, robot-major per file: cell rows gathered, actions placed (None at step T)
    f_s, local = _owners((T + 1) * R)
    r_s, t_s = local // (T[f_s] + 1), local % (T[f_s] + 1)
    gathered = cells[cell0[f_s] + t_s * R[f_s] + r_s]
    actions = np.full(len(local), None, dtype=object)
    actions[cell0[f_of] + r_of * (T[f_of] + 1) + steps] = actions_of

    planner = _bulk_planner(files, heads, T)
    conflicts_of = _bulk_conflicts(files, heads)
    bad: set[int] = set()
    out: list[RawRun] = []
    for i, f in enumerate(files):
        h = heads[i]
        a, b = int(cell0[i]), int(cell0[i] + (T[i] + 1) * R[i])
        conflicts = conflicts_of[i]
        try:
            escapes = _escape_table(f.p, h.ids, f.temporal)
            sensed = _sensed(f.temporal, h.width, h.height)
        except Exception:
            bad.add(i)
            continue
        steps_t: Columns = {
            n.STEP: t_s[a:b], n.ROBOT: r_s[a:b], n.X: gathered[a:b, 0], n.Y: gathered[a:b, 1],
            n.ACTION: actions[a:b],
        }  # fmt: skip
        tables = {
            "robots": _robots_table(h), "steps": steps_t, "conflicts": conflicts, "escapes": escapes,
            "planner": planner[i],
        }  # fmt: skip
        out.append(RawRun(f.run, str(f.p), infos[i], tables, h.truth, sensed))
    if bad:
        raise _Anomaly(bad)
    return out


def _heads(files: Sequence[ReadFile]) -> tuple[list[_Head], list[dict[str, Any]]]:
    """Every file's head and runs row (``_Anomaly`` naming the files without, or with no step)."""
    bad: set[int] = set()
    heads: list[_Head] = []
    infos: list[dict[str, Any]] = []
    for i, f in enumerate(files):
        try:
            h = _head(f.p, f.props, f.static)
            heads.append(h)
            infos.append(_info(f.p, f.run, f.props, h))
            if h.n_steps < 1:
                bad.add(i)
        except Exception:
            bad.add(i)
    if bad:
        raise _Anomaly(bad)
    return heads, infos


def _bulk_positions(
    files: Sequence[ReadFile], heads: list[_Head], T: npt.NDArray[np.int64], R: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Positions (one row per step 0..T, R instances each) of all files as cells ``(sum (T+1) R, 2)``,
    file by file, step-major, and the first cell row of each file."""
    bad: set[int] = set()
    pos: list[pa.RecordBatch] = []
    for i, f in enumerate(files):
        try:
            rb = _one_batch(f, schema.ROBOTS)
        except _Anomaly:
            rb = None
        if rb is None or rb.num_rows != T[i] + 1:
            bad.add(i)
        else:
            pos.append(rb)
    if bad:
        raise _Anomaly(bad)
    big, seg, row, steps = _segments(pos, np.arange(len(files)))
    values, lengths = _flat(big.column(_POSITIONS))
    wrong = (steps != row) | (lengths != R[seg])
    if wrong.any():
        raise _Anomaly(seg[wrong].tolist())
    pts = _points(values)
    wide = np.array([h.width for h in heads], dtype=np.float64)[seg]
    high = np.array([h.height for h in heads], dtype=np.float64)[seg]
    row_of = np.repeat(np.arange(len(lengths)), lengths)  # the position row of each point
    x, y = pts[:, 0], pts[:, 1]  # a comparison with NaN is False: NaN is not inside
    inside = (x >= 0) & (y >= 0) & (x < wide[row_of]) & (y < high[row_of])
    off = np.logical_not(inside)
    if off.any():  # NaN, infinite or off the map: decode_one names the step and robot
        raise _Anomaly(seg[row_of[off]].tolist())
    cells = np.floor(pts).astype(np.int64)
    return cells, np.cumsum((T + 1) * R) - (T + 1) * R


def _bulk_moves(
    files: Sequence[ReadFile],
    heads: list[_Head],
    T: npt.NDArray[np.int64],
    R: npt.NDArray[np.int64],
    cells: npt.NDArray[np.int64],
    cell0: npt.NDArray[np.int64],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[Any]]:
    """Moves (R entities per file, rows at steps 0..T-1), cross-checked against the positions: per move
    row its file, robot and step, and the actions."""
    bad: set[int] = set()
    mv: list[pa.RecordBatch] = []
    mv_file: list[int] = []
    mv_robot: list[int] = []
    for i, f in enumerate(files):
        try:
            rbs = [_one_batch(f, schema.robot_entity(name, "move")) for name in heads[i].paths]
        except _Anomaly:
            bad.add(i)
            continue
        if any(rb is None or rb.num_rows != T[i] for rb in rbs):
            bad.add(i)
            continue
        mv.extend(rb for rb in rbs if rb is not None)
        mv_file.extend([i] * len(rbs))
        mv_robot.extend(range(len(rbs)))
    if bad:
        raise _Anomaly(bad)
    seg_file, seg_robot = np.array(mv_file, dtype=np.int64), np.array(mv_robot, dtype=np.int64)
    big, seg, row, steps = _segments(mv, seg_file)
    f_of, r_of = seg_file[seg], seg_robot[seg]
    if not np.array_equal(steps, row):
        raise _Anomaly(f_of[steps != row].tolist())
    v = _bulk_scalars(big, _MOVE, f_of)
    at = cell0[f_of] + steps * R[f_of] + r_of  # the cell row of p_t; p_{t+1} is R rows further
    wrong = np.zeros(len(steps), dtype=bool)
    for k, c in enumerate(_MOVE[:4]):  # from_x, from_y = p_t; to_x, to_y = p_{t+1}
        wrong |= np.asarray(v[c], dtype=np.int64) != cells[at + (R[f_of] if k >= 2 else 0), k % 2]
    if wrong.any():
        raise _Anomaly(f_of[wrong].tolist())
    return f_of, r_of, steps, v[n.ACTION]


def _bulk_conflicts(files: Sequence[ReadFile], heads: list[_Head]) -> list[Columns]:
    """``_conflict_table`` of every file: the columns decoded once, robot ids mapped through one table."""
    out: list[Columns] = [{} for _ in files]
    groups: dict[bool, list[int]] = {}  # recordings with and without new_cells have different schemas
    bad: set[int] = set()
    for i, f in enumerate(files):
        try:
            rb = _one_batch(f, schema.CONFLICTS)
        except _Anomaly:
            bad.add(i)
            continue
        if rb is not None:
            groups.setdefault(rb.schema.get_field_index("new_cells") >= 0, []).append(i)
    if bad:
        raise _Anomaly(bad)
    for has_new, members in groups.items():
        idx = np.array(members, dtype=np.int64)
        big, seg, _, steps = _segments([files[i].temporal[schema.CONFLICTS][0] for i in members], idx)
        file_of_row = idx[seg]
        values: dict[str, pa.Array] = {}
        lengths: npt.NDArray[np.int64] | None = None
        for c in _CONFLICT if has_new else _CONFLICT[:-1]:
            values[c], ls = _flat(big.column(c))
            if lengths is None:
                lengths = ls
            elif not np.array_equal(ls, lengths):  # _conflict_table names this
                raise _Anomaly(file_of_row[ls != lengths].tolist())
            if values[c].null_count:
                raise _Anomaly(np.unique(file_of_row[lengths > 0]).tolist())
        assert lengths is not None
        owner = np.repeat(file_of_row, lengths)  # the file of each conflict
        cols: Columns = {n.STEP: np.repeat(steps, lengths)}
        for c in (n.HIGHER, n.LOWER, n.TARGET):
            encoded = values[c].dictionary_encode()
            names = encoded.dictionary.to_pylist()
            lookup = np.full((len(files), max(len(names), 1)), -1, dtype=np.int64)
            for i in members:
                index = {rid: k for k, rid in enumerate(heads[i].ids)}
                lookup[i, : len(names)] = [index.get(name, -1) for name in names]
            robots = lookup[owner, encoded.indices.to_numpy(zero_copy_only=False)]
            if (robots < 0).any():  # a robot id the file does not have: _conflict_table names it
                raise _Anomaly(owner[robots < 0].tolist())
            cols[c] = robots
        for c in (n.TYPE, n.TEMPLATE):
            cols[c] = values[c].to_numpy(zero_copy_only=False)
        cols[n.N_CELLS_TOTAL] = np.asarray(values["n_cells"].to_numpy(zero_copy_only=False), dtype=np.int64)
        cols[n.N_CELLS] = (
            np.asarray(values["new_cells"].to_numpy(zero_copy_only=False), dtype=np.int64)
            if has_new
            else np.full(len(owner), MISSING_INT, dtype=np.int64)
        )
        first = np.searchsorted(owner, idx, side="left")
        last = np.searchsorted(owner, idx, side="right")
        for i, a, b in zip(members, first.tolist(), last.tolist(), strict=True):
            out[i] = {c: v[a:b] for c, v in cols.items()}
    return out


def _bulk_planner(files: Sequence[ReadFile], heads: list[_Head], T: npt.NDArray[np.int64]) -> list[Columns]:
    """``_planner_table`` of every file: each source decoded once for all files and robots."""
    value_cols = PLANNER_COLUMNS[3:]
    bad: set[int] = set()
    found: list[list[int]] = []  # per file: the robots with planner rows
    for i, f in enumerate(files):
        robots = []
        for r, name in enumerate(heads[i].paths):
            try:
                present = [_one_batch(f, _planner_entity(name, m)) is not None for m in _PLANNER_SOURCES]
            except _Anomaly:
                bad.add(i)
                break
            if any(present):
                robots.append(r)
        found.append(robots)
    if bad:
        raise _Anomaly(bad)
    blocks = np.array([len(r) for r in found], dtype=np.int64)
    block0 = np.cumsum(blocks) - blocks  # first block of each file
    rank = [{r: k for k, r in enumerate(robots)} for robots in found]
    total = int((blocks * T).sum())
    cols = {c: np.full(total, np.nan) for c in value_cols}
    row0 = np.cumsum(blocks * T) - blocks * T  # first planner row of each file
    for metric in _PLANNER_SOURCES:
        rbs: list[pa.RecordBatch] = []
        seg_file: list[int] = []
        seg_block: list[int] = []
        for i, f in enumerate(files):
            for r, name in enumerate(heads[i].paths):
                rb = _one_batch(f, _planner_entity(name, metric))
                if rb is not None:
                    rbs.append(rb)
                    seg_file.append(i)
                    seg_block.append(rank[i][r])
        if not rbs:
            continue
        sf = np.array(seg_file, dtype=np.int64)
        big, seg, _, steps = _segments(rbs, sf)
        f_of = sf[seg]
        ok = (steps >= 0) & (steps < T[f_of])
        idx = (row0[f_of] + np.array(seg_block, dtype=np.int64)[seg] * T[f_of] + steps)[ok]
        if metric is None:
            names = [c for c in _PLANNER_FIELDS if big.schema.get_field_index(c) >= 0]
            for c, values in _bulk_scalars(big, names, f_of).items():
                cols[c][idx] = values[ok].astype(np.float64)
        else:
            values = _bulk_scalars(big, [_SCALARS], f_of)[_SCALARS][ok].astype(np.float64)
            target = cols[metric]
            fill = np.isnan(target[idx])  # expansions: D* rows win, the metric fills steps without them
            target[idx[fill]] = values[fill]
    f_p, local = _owners(blocks * T)
    step = local % T[f_p]
    robot_all = np.array([r for robots in found for r in robots], dtype=np.int64)
    robot = robot_all[block0[f_p] + local // T[f_p]]
    out: list[Columns] = []
    for i in range(len(files)):
        if not found[i]:
            out.append({})
            continue
        a, b = int(row0[i]), int(row0[i] + blocks[i] * T[i])
        table: Columns = {n.STEP: step[a:b], n.ROBOT: robot[a:b]}
        table.update({c: cols[c][a:b] for c in value_cols})
        out.append({c: table[c] for c in PLANNER_COLUMNS[1:]})
    return out


