"""The fast paths of the analysis against the plain versions they replace.

* ``decode_bulk.decode_bulk`` (many files, one Arrow/numpy pass per kind of column) against the reference
  ``tests/decode_reference.decode_one`` (one file, robot by robot), on real recordings and on rewritten
  ones (split, unsorted, refused);
* ``deadlocks._all_cycles`` (all robots at once) against ``reference_metrics.robot_cycles_reference``
  (robot by robot);
* ``metrics._distance_field_cached`` against a plain Dijkstra on (x, y);
* a load split over worker processes against one process.
"""

from __future__ import annotations

import heapq
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest
import rerun as rr
from mrd.analysis import deadlocks as dl
from mrd.analysis import decode as dec
from mrd.analysis import load as ld
from mrd.analysis import metrics as m
from mrd.analysis.decode_bulk import decode_bulk
from mrd.analysis.report import analyze_files
from mrd.recorders.base import record_run
from mrd.recorders.rerun_recorder import RerunRecorder

from mrd.scenario_files import load_scenario
from mrd.simulate import run
from tests.decode_reference import decode_one
from tests.reference_metrics import robot_cycles_reference

SCENES = [("paper/demo", "mrdstar"), ("paper/cst1-ne", "naive"), ("paper/four-robots-cross", "mrdstar")]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    root = tmp_path_factory.mktemp("fast")
    paths = []
    for name, planner in SCENES:
        res = run(load_scenario(name), planner)
        path = root / f"{name.replace('/', '_')}-{planner}.rrd"
        record_run([res.start, *res.steps, res.end], RerunRecorder(path))
        paths.append(path)
    return paths


def _same_raw(a: ld.RawRun, b: ld.RawRun) -> None:
    assert (a.run, a.file) == (b.run, b.file)
    assert a.info == b.info
    assert np.array_equal(a.truth, b.truth) and np.array_equal(a.sensed, b.sensed)
    assert a.tables.keys() == b.tables.keys()
    for name, cols in a.tables.items():
        other = b.tables[name]
        assert list(cols) == list(other), name
        for c, values in cols.items():
            assert values.dtype == other[c].dtype, (name, c)
            if values.dtype.kind == "f":
                assert np.array_equal(values, other[c], equal_nan=True), (name, c)
            else:
                assert values.tolist() == other[c].tolist(), (name, c)


def test_bulk_decoding_equals_the_per_file_decoder(recorded: list[Path]) -> None:
    files = [dec.gather(p) for p in recorded]
    bulk = decode_bulk(files)
    for f, raw in zip(files, bulk, strict=True):
        _same_raw(raw, decode_one(f))


def test_the_component_filter_keeps_everything_the_tables_hold(
    recorded: list[Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    filtered = [decode_one(dec.gather(p)) for p in recorded]
    monkeypatch.setattr(dec, "_COMPONENTS", None)  # every component of the analysed entities
    for raw, p in zip(filtered, recorded, strict=True):
        _same_raw(raw, decode_one(dec.gather(p)))


# ---- rewritten recordings --------------------------------------------------------------------------------
def _rewrite(src: Path, dst: Path, entity: str, change: Any) -> None:
    """Copy a recording, passing the temporal chunk(s) of ``entity`` through ``change`` (record batch ->
    record batch, list of them, or None to drop it)."""
    out = []
    for chunk in rr.chunk.RrdReader(src).stream().to_chunks():
        if chunk.entity_path != entity or chunk.is_static:
            out.append(chunk)
            continue
        new = change(chunk.to_record_batch().drop_columns([dec._ROW_ID]))
        for rb in [] if new is None else new if isinstance(new, list) else [new]:
            out.extend(rr.chunk.Chunk.from_record_batch(rb, index="step", entity_path=entity))
    rec_id = rr.chunk.RrdReader(src).recordings()[0].recording_id
    rr.chunk.LazyChunkStream.from_iter(out).write_rrd(dst, application_id="mrd", recording_id=rec_id)


def _shift_from_x(rb: pa.RecordBatch) -> pa.RecordBatch:
    col = rb.column("from_x")
    shifted = pa.ListArray.from_arrays(col.offsets, pc.add(col.values, 1))
    i = rb.schema.get_field_index("from_x")
    return rb.set_column(i, rb.schema.field(i), shifted)


def test_recordings_with_and_without_new_cells_decode_together(recorded: list[Path], tmp_path: Path) -> None:
    older = tmp_path / "older.rrd"  # conflicts as recorded before new_cells existed
    _rewrite(recorded[0], older, "/events/conflicts", lambda rb: rb.drop_columns(["new_cells"]))
    files = [dec.gather(p) for p in (older, *recorded)]
    for f, raw in zip(files, decode_bulk(files), strict=True):
        _same_raw(raw, decode_one(f))
    unknown = decode_bulk(files[:1])[0].tables["conflicts"][dec.n.N_CELLS]
    assert len(unknown) and (unknown == ld.MISSING_INT).all()  # NA in the table


def test_unusual_files_are_decoded_one_by_one_with_the_same_result(
    recorded: list[Path], tmp_path: Path
) -> None:
    src = recorded[2]  # four robots
    reversed_moves = tmp_path / "reversed.rrd"  # rows out of step order: valid, sorted by _decode
    _rewrite(
        src, reversed_moves, "/robots/R1/move", lambda rb: rb.take(pa.array(range(rb.num_rows - 1, -1, -1)))
    )
    split = tmp_path / "split.rrd"  # positions in two chunks, the later steps first: valid
    _rewrite(src, split, "/positions", lambda rb: [rb.slice(3), rb.slice(0, 3)])
    disagree = tmp_path / "disagree.rrd"
    _rewrite(src, disagree, "/robots/R2/move", _shift_from_x)
    no_moves = tmp_path / "no-moves.rrd"
    _rewrite(src, no_moves, "/robots/R3/move", lambda rb: None)

    files = [recorded[0], reversed_moves, split, disagree, no_moves, recorded[1]]
    items = ld._load_batch([(str(p), p.stem) for p in files])
    for item, path in zip(items[1:3], files[1:3], strict=True):
        assert isinstance(item, ld.RawRun)
        ref = decode_one(dec.gather(src, path.stem))  # the original file under this one's name
        ref.file = ref.info[dec.n.FILE] = str(path)
        _same_raw(item, ref)
    assert isinstance(items[3], ld.RecordingError) and "moves of robot R2 disagree" in str(items[3])
    assert isinstance(items[4], ld.RecordingError) and "no moves for robot R3" in str(items[4])
    for i in (0, 5):  # the well-formed files around them are not affected
        _same_raw(items[i], decode_one(dec.gather(files[i], files[i].stem)))


# ---- livelock windows ------------------------------------------------------------------------------------
def test_all_cycles_finds_the_windows_of_robot_by_robot() -> None:
    rng = np.random.default_rng(7)
    for _ in range(400):
        tracks = []
        for _ in range(int(rng.integers(1, 5))):
            pts: list[Any] = []
            length = int(rng.integers(1, 50))
            while len(pts) < length:
                mode = rng.integers(0, 3)
                if mode == 0:  # wait
                    pts += [rng.integers(0, 3, size=2)] * int(rng.integers(1, 6))
                elif mode == 1:  # cycle
                    cycle = [rng.integers(0, 3, size=2) for _ in range(int(rng.integers(2, 5)))]
                    pts += cycle * int(rng.integers(1, 5))
                else:
                    pts.append(rng.integers(0, 3, size=2))
            tracks.append(np.array(pts[:length], dtype=np.int64))
        xy = np.concatenate(tracks)
        group = np.repeat(np.arange(len(tracks)), [len(t) for t in tracks])
        starts = np.cumsum([len(t) for t in tracks]) - [len(t) for t in tracks]
        max_period, min_repeats = int(rng.integers(2, 9)), int(rng.integers(1, 4))
        expected = [
            (g, *w) for g, t in enumerate(tracks) for w in robot_cycles_reference(t, max_period, min_repeats)
        ]
        found = [
            (int(group[a]), p, a - int(starts[group[a]]), b - int(starts[group[a]]))
            for p, a, b in dl._all_cycles(xy, group, max_period, min_repeats)
        ]
        assert sorted(found) == sorted(expected)


# ---- distance fields -------------------------------------------------------------------------------------
def _plain_dijkstra(blocked: np.ndarray, goal: tuple[int, int], cc: bool, conn: int) -> np.ndarray:
    h, w = blocked.shape
    d = np.full((h, w), np.inf)
    gx, gy = goal
    if not (0 <= gx < w and 0 <= gy < h) or blocked[gy, gx]:
        return d
    steps = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0)]
    if conn == 8:
        steps += [(dx, dy, math.sqrt(2.0)) for dx, dy in itertools.product((1, -1), repeat=2)]
    d[gy, gx] = 0.0
    heap = [(0.0, gx, gy)]
    while heap:
        du, x, y = heapq.heappop(heap)
        if du > d[y, x]:
            continue
        for dx, dy, c in steps:
            vx, vy = x + dx, y + dy
            if not (0 <= vx < w and 0 <= vy < h) or blocked[vy, vx]:
                continue
            if dx and dy and not cc and (blocked[y, vx] or blocked[vy, x]):
                continue
            if du + c < d[vy, vx]:
                d[vy, vx] = du + c
                heapq.heappush(heap, (du + c, vx, vy))
    return d


def test_distance_fields_equal_a_plain_dijkstra_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for _ in range(60):
        h, w = int(rng.integers(1, 25)), int(rng.integers(1, 25))
        truth = (rng.random((h, w)) < rng.choice([0.0, 0.2, 0.4])).astype(np.uint8)
        goal = (int(rng.integers(-1, w + 1)), int(rng.integers(-1, h + 1)))
        for cc, conn in itertools.product((False, True), (4, 8)):
            got = m.distance_field(truth, goal, corner_cutting=cc, connectivity=conn)
            assert got.tobytes() == _plain_dijkstra(truth != 0, goal, cc, conn).tobytes()


# ---- workers ---------------------------------------------------------------------------------------------
def test_workers_do_not_change_the_analysis(recorded: list[Path]) -> None:
    one = analyze_files(recorded, workers=1)
    two = analyze_files(recorded, workers=2, batch_size=1)
    for name in ("run_table", "robot_table", "deadlocks", "violations"):
        assert getattr(one, name).equals(getattr(two, name)), name


def test_short_loads_start_no_workers(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ld.os, "getloadavg", lambda: (1.0, 1.0, 1.0))  # only this process runs
    monkeypatch.setattr(ld, "usable_cpus", lambda: 2)
    assert ld.auto_workers(500, 0.004) == 1  # 2 s of work: a pool saves little and costs half again
    assert ld.auto_workers(2000, 0.004) == 2  # 8 s: two idle CPUs pay
    monkeypatch.setattr(ld.os, "getloadavg", lambda: (2.0, 2.0, 2.0))  # another process holds a CPU
    assert ld.auto_workers(2000, 0.004) == 1
