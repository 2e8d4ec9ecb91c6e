"""The decoder: many read files (``mrd.analysis.read``) decoded together, one Arrow/numpy pass per kind of
column instead of one per robot and file. An entity split over several chunks, or with rows out of step
order, is gathered and sorted by (step, row id) first. A file that is not a well-formed recording raises
``_Anomaly`` naming it and, where the check that failed knows, why (a file with several faults: the first
by check, each check over every robot in order: the moves' row counts, their steps, their values);
``decode_files`` then refuses it with that reason (a ``RecordingError``) and decodes the others together
again. The plain per-file decoder it
replaced is the test oracle (tests/decode_reference.py): both agree on every file."""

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
    _cells,
    _Entity,
    _escape_table,
    _flat,
    _Head,
    _head,
    _info,
    _planner_entity,
    _points,
    _robots_table,
    _sensed,
)
from mrd.analysis.read import ReadFile, RecordingError, _short
from mrd.analysis.tables import MISSING_INT, PLANNER_COLUMNS, Columns, RawRun

from mrd import schema


class _Anomaly(Exception):
    """``decode_bulk`` met a file it refuses: ``files`` (indices) if it knows which, each with the reason
    when the check that failed knows it (else None: the file alone says)."""

    def __init__(self, files: Iterable[int] | dict[int, str | None] = ()) -> None:
        super().__init__()
        self.files: dict[int, str | None] = dict(files) if isinstance(files, dict) else dict.fromkeys(files)


def _reason(p: Any, exc: BaseException) -> str:
    """Why a file is refused, from what a check raised on it."""
    if isinstance(exc, RecordingError):
        return exc.reason
    return f"corrupt recording ({_short(exc, p)})"


def decode_files(files: Sequence[ReadFile]) -> list[RawRun | RecordingError]:
    """Decode read files, in order: all together (``decode_bulk``); a file it refuses is a RecordingError
    with the reason, and the others are decoded together again (halves, when it is not known which)."""
    if not files:
        return []
    try:
        return list(decode_bulk(files))
    except _Anomaly as exc:
        if len(files) == 1:
            cause = exc.__cause__
            reason = exc.files.get(0) or (_reason(files[0].p, cause) if cause else "corrupt recording")
            return [RecordingError(files[0].p, reason)]
        if exc.files:  # known culprits: refused, or alone if the reason is not known; the rest together
            out: list[RawRun | RecordingError | None] = [None] * len(files)
            for i, why in exc.files.items():
                out[i] = RecordingError(files[i].p, why) if why else decode_files([files[i]])[0]
            rest = [i for i in range(len(files)) if i not in exc.files]
            for i, item in zip(rest, decode_files([files[i] for i in rest]), strict=True):
                out[i] = item
            return [x for x in out if x is not None]
        half = len(files) // 2
        return decode_files(files[:half]) + decode_files(files[half:])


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
    unsorted = (row[1:] > 0) & (steps[1:] < steps[:-1])  # _entity sorted them: a bug if not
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
            why = f"corrupt recording ({c} must have exactly one instance per row)"
            raise _Anomaly(dict.fromkeys(file_of_row[bad].tolist(), why))
        values = arr.values.slice(int(offsets[0]), len(arr))
        if values.null_count:
            raise _Anomaly()
        out[c] = values.to_numpy(zero_copy_only=False)
    return out


def decode_bulk(files: Sequence[ReadFile]) -> list[RawRun]:
    """Decode many files with one Arrow/numpy pass per kind of column instead of one per robot and file.

    A file that is not a well-formed recording raises ``_Anomaly`` (``decode_files`` refuses it)."""
    try:
        return _bulk(files)
    except _Anomaly:
        raise
    except Exception as exc:  # an unexpected shape somewhere: the careful path decides
        raise _Anomaly() from exc


def _one_batch(f: ReadFile, entity: str) -> pa.RecordBatch | None:
    """The rows of ``entity`` as one record batch sorted by (step, row id), gathered from its chunks."""
    batches = f.temporal.get(entity)
    if batches is None:
        return None
    if len(batches) == 1:
        steps = batches[0].column(n.STEP).to_numpy()
        if len(steps) < 2 or bool(np.all(steps[1:] > steps[:-1])):
            return batches[0]
    data = _Entity(batches).data
    if isinstance(data, pa.RecordBatch):
        return data
    table = data.combine_chunks()
    out = table.to_batches()
    if len(out) == 1:
        return out[0]
    return pa.RecordBatch.from_arrays([c.combine_chunks() for c in table.columns], schema=table.schema)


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
    bad: dict[int, str | None] = {}
    out: list[RawRun] = []
    for i, f in enumerate(files):
        h = heads[i]
        a, b = int(cell0[i]), int(cell0[i] + (T[i] + 1) * R[i])
        conflicts = conflicts_of[i]
        try:
            escapes = _escape_table(f.p, h.ids, f.temporal)
            sensed = _sensed(f.temporal, h.width, h.height)
        except Exception as exc:
            bad[i] = _reason(f.p, exc)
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
    """Every file's head and runs row (``_Anomaly`` naming the files without one)."""
    bad: dict[int, str | None] = {}
    heads: list[_Head] = []
    infos: list[dict[str, Any]] = []
    for i, f in enumerate(files):
        try:
            h = _head(f.p, f.props, f.static)
            heads.append(h)
            infos.append(_info(f.p, f.run, f.props, h))
        except Exception as exc:
            bad[i] = _reason(f.p, exc)
    if bad:
        raise _Anomaly(bad)
    return heads, infos


def _bulk_positions(
    files: Sequence[ReadFile], heads: list[_Head], T: npt.NDArray[np.int64], R: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Positions (one row per step 0..T, R instances each) of all files as cells ``(sum (T+1) R, 2)``,
    file by file, step-major, and the first cell row of each file."""
    bad: dict[int, str | None] = {}
    pos: list[pa.RecordBatch] = []
    for i, f in enumerate(files):
        rb = _one_batch(f, schema.ROBOTS)
        if rb is None:
            bad[i] = "no robot positions (/world/robots)"
        elif T[i] < 0 or rb.num_rows != T[i] + 1:
            # checked before anything is sized by it (a crafted steps = 2**40 would allocate 8 TiB)
            bad[i] = (f"its steps property says {T[i]} steps, but it holds positions at {rb.num_rows} steps "
                      "(truncated or corrupt)")  # fmt: skip
        else:
            pos.append(rb)
    if bad:
        raise _Anomaly(bad)
    big, seg, row, steps = _segments(pos, np.arange(len(files)))
    values, lengths = _flat(big.column(_POSITIONS))
    wrong = (steps != row) | (lengths != R[seg])
    if wrong.any():
        raise _Anomaly({int(i): f"positions do not cover steps 0..{T[i]} with {R[i]} robots each (truncated "
                        "or corrupt)" for i in np.unique(seg[wrong])})  # fmt: skip
    pts = _points(values)
    wide = np.array([h.width for h in heads], dtype=np.float64)[seg]
    high = np.array([h.height for h in heads], dtype=np.float64)[seg]
    row_of = np.repeat(np.arange(len(lengths)), lengths)  # the position row of each point
    x, y = pts[:, 0], pts[:, 1]  # a comparison with NaN is False: NaN is not inside
    inside = (x >= 0) & (y >= 0) & (x < wide[row_of]) & (y < high[row_of])
    off = np.logical_not(inside)
    if off.any():  # NaN, infinite or off the map: _cells names the step and robot
        culprits: dict[int, str | None] = {}
        for i in np.unique(seg[row_of[off]]).tolist():
            try:
                _cells(files[i].p, pts[seg[row_of] == i], heads[i], int(T[i]))
            except RecordingError as exc:
                culprits[i] = exc.reason
        raise _Anomaly(culprits)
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
    bad: dict[int, str | None] = {}
    mv: list[pa.RecordBatch] = []
    mv_file: list[int] = []
    mv_robot: list[int] = []
    for i, f in enumerate(files):
        h = heads[i]
        for r, name in enumerate(h.paths):
            rb = _one_batch(f, schema.robot_entity(name, "move"))
            if rb is None and T[i] == 0:
                continue
            if rb is None:
                bad.setdefault(i, f"no moves for robot {h.ids[r]} (/robots/{name}/move)")
            elif rb.num_rows != T[i]:
                bad.setdefault(i, f"moves of robot {h.ids[r]} do not cover steps 0..{T[i] - 1}")
            else:
                mv.append(rb)
                mv_file.append(i)
                mv_robot.append(r)
    if bad:
        raise _Anomaly(bad)
    if not mv:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty, np.zeros(0, dtype=object)
    seg_file, seg_robot = np.array(mv_file, dtype=np.int64), np.array(mv_robot, dtype=np.int64)
    big, seg, row, steps = _segments(mv, seg_file)
    f_of, r_of = seg_file[seg], seg_robot[seg]
    if not np.array_equal(steps, row):
        raise _Anomaly(_robot_reasons(heads, f_of, r_of, steps != row, "do not cover steps 0..{last}", T))
    v = _bulk_scalars(big, _MOVE, f_of)
    at = cell0[f_of] + steps * R[f_of] + r_of  # the cell row of p_t; p_{t+1} is R rows further
    wrong = np.zeros(len(steps), dtype=bool)
    for k, c in enumerate(_MOVE[:4]):  # from_x, from_y = p_t; to_x, to_y = p_{t+1}
        wrong |= np.asarray(v[c], dtype=np.int64) != cells[at + (R[f_of] if k >= 2 else 0), k % 2]
    if wrong.any():
        raise _Anomaly(_robot_reasons(heads, f_of, r_of, wrong, "disagree with /world/robots positions", T))
    return f_of, r_of, steps, v[n.ACTION]


def _robot_reasons(
    heads: list[_Head],
    f_of: npt.NDArray[np.int64],
    r_of: npt.NDArray[np.int64],
    bad: npt.NDArray[np.bool_],
    what: str,
    T: npt.NDArray[np.int64],
) -> dict[int, str | None]:
    """``moves of robot <id> <what>`` for the first bad row of each file with one."""
    out: dict[int, str | None] = {}
    for k in np.flatnonzero(bad).tolist():
        i = int(f_of[k])
        if i not in out:
            out[i] = f"moves of robot {heads[i].ids[int(r_of[k])]} " + what.format(last=int(T[i]) - 1)
    return out


def _bulk_conflicts(files: Sequence[ReadFile], heads: list[_Head]) -> list[Columns]:
    """``_conflict_table`` of every file: the columns decoded once, robot ids mapped through one table."""
    out: list[Columns] = [{} for _ in files]
    groups: dict[bool, list[int]] = {}  # recordings with and without new_cells have different schemas
    batches: dict[int, pa.RecordBatch] = {}
    for i, f in enumerate(files):
        rb = _one_batch(f, schema.CONFLICTS)
        if rb is not None:
            batches[i] = rb
            groups.setdefault(rb.schema.get_field_index("new_cells") >= 0, []).append(i)
    for has_new, members in groups.items():
        idx = np.array(members, dtype=np.int64)
        big, seg, _, steps = _segments([batches[i] for i in members], idx)
        file_of_row = idx[seg]
        values: dict[str, pa.Array] = {}
        lengths: npt.NDArray[np.int64] | None = None
        for c in _CONFLICT if has_new else _CONFLICT[:-1]:
            values[c], ls = _flat(big.column(c))
            if lengths is None:
                lengths = ls
            elif not np.array_equal(ls, lengths):
                reason = f"{schema.CONFLICTS} components have different instance counts"
                raise _Anomaly(dict.fromkeys(np.unique(file_of_row[ls != lengths]).tolist(), reason))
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
            if (robots < 0).any():  # a robot id the file does not have
                codes = encoded.indices.to_numpy(zero_copy_only=False)
                why: dict[int, str | None] = {}
                for k in np.flatnonzero(robots < 0).tolist():
                    why.setdefault(int(owner[k]), f"conflict names unknown robot {names[int(codes[k])]!r}")
                raise _Anomaly(why)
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
    found: list[list[int]] = []  # per file: the robots with planner rows
    for f, h in zip(files, heads, strict=True):
        present = [any(_planner_entity(name, m) in f.temporal for m in _PLANNER_SOURCES) for name in h.paths]
        found.append([r for r, yes in enumerate(present) if yes])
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


