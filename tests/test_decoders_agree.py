"""One decoder ships (issue 22): ``mrd.analysis.decode_bulk`` decodes every file, entities split over
chunks and rows out of order too, and refuses what is not a well-formed recording. The plain per-file
decoder it replaced (tests/decode_reference.py, written robot by robot) is its oracle: on every old-release
fixture, on files written by ``mrd batch`` and on recordings rewritten at random (hypothesis: entities cut
into chunks at random steps and in random order, rows shuffled, rows dropped or altered) both give the same
columns, or both refuse the file."""

from __future__ import annotations

import itertools
import lzma
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest
import rerun as rr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mrd.analysis import decode as dec
from mrd.analysis import load as ld
from mrd.analysis.decode_bulk import decode_files
from mrd.recorders import RerunRecorder, record_run

from mrd.scenario_files import load_scenario
from mrd.simulate import iter_run
from tests.decode_reference import decode_one_or_error
from tests.test_analysis_fastpaths import _same_raw

OLD = Path(__file__).parent / "old_recordings"


def _agree(files: list[Path]) -> None:
    read = [dec.gather(p) for p in files]
    for f, got in zip(read, decode_files(read), strict=True):
        want = decode_one_or_error(f)
        if isinstance(want, ld.RecordingError):
            assert isinstance(got, ld.RecordingError), f.p
            assert got.reason == want.reason, f.p
        else:
            assert isinstance(got, ld.RawRun), (f.p, got)
            _same_raw(got, want)


def _unpack(tmp_path: Path) -> list[Path]:
    out = []
    for xz in sorted(OLD.glob("**/*.rrd.xz")):
        rrd = tmp_path / xz.name.removesuffix(".xz")
        rrd.write_bytes(lzma.decompress(xz.read_bytes()))
        out.append(rrd)
    return out


def test_both_decoders_agree_on_every_old_release_fixture(tmp_path: Path) -> None:
    files = _unpack(tmp_path)
    assert len(files) >= 9
    _agree(files)
    for p in files:  # and alone
        _agree([p])


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Today's writer: a few scenes at every detail, sent at the end and in blocks."""
    root = tmp_path_factory.mktemp("agree")
    out = []
    for k, (scene, detail, flush) in enumerate([
        ("paper/demo", "standard", None), ("paper/demo", "full", 3), ("deadlock/door-2", "summary", None),
        ("paper/four-robots-cross", "standard", 4), ("deadlock/room-8x8-20", "summary", 7),
    ]):  # fmt: skip
        path = root / f"{k}-{scene.replace('/', '_')}-{detail}.rrd"
        events = iter_run(load_scenario(scene), "mrdstar", capture_fields=detail == "full",
                          plans=detail != "summary")  # fmt: skip
        record_run(events, RerunRecorder(path, detail, flush_every=flush))
        out.append(path)
    return out


def test_both_decoders_agree_on_what_the_writer_writes(written: list[Path]) -> None:
    _agree(written)


def test_both_decoders_agree_on_a_batch_folder(tmp_path: Path) -> None:
    from mrd.cli import main

    spec = tmp_path / "spec.toml"
    spec.write_text('scenarios = ["paper/demo", "paper/cst1-ne"]\nplanners = ["mrdstar", "naive"]\n'
                    'seeds = [0]\ndetail = "summary"\n')  # fmt: skip
    with pytest.raises(SystemExit) as exc:
        main(["batch", str(spec), "-o", str(tmp_path / "out"), "-j", "1"])
    assert exc.value.code == 0
    files = sorted((tmp_path / "out").rglob("*.rrd"))
    assert len(files) == 4
    _agree(files)


# ---- rewritten at random ---------------------------------------------------------------------------------
def _rewrite(src: Path, dst: Path, changes: dict[str, Any]) -> None:
    """Copy a recording, passing the temporal chunks of each entity in ``changes`` through its function
    (one record batch -> a list of them)."""
    out = []
    chunks = list(rr.chunk.RrdReader(src).stream().to_chunks())
    by_entity: dict[str, list[pa.RecordBatch]] = {}
    for chunk in chunks:
        if chunk.entity_path in changes and not chunk.is_static:
            rb = chunk.to_record_batch().drop_columns([dec._ROW_ID])
            by_entity.setdefault(chunk.entity_path, []).append(rb)
        else:
            out.append(chunk)
    for entity, rbs in by_entity.items():
        rb = pa.Table.from_batches(rbs).combine_chunks().to_batches()[0]
        for piece in changes[entity](rb):
            out.extend(rr.chunk.Chunk.from_record_batch(piece, index="step", entity_path=entity))
    rec_id = rr.chunk.RrdReader(src).recordings()[0].recording_id
    rr.chunk.LazyChunkStream.from_iter(out).write_rrd(dst, application_id="mrd", recording_id=rec_id)


def _cut(rb: pa.RecordBatch, cuts: list[int], order: list[int], shuffle: int, drop: bool, alter: bool
         ) -> list[pa.RecordBatch]:  # fmt: skip
    rows = np.arange(rb.num_rows)
    if shuffle:
        rows = np.random.default_rng(shuffle).permutation(rows)
    if drop and len(rows) > 1:
        rows = rows[1:]
    rb = rb.take(pa.array(rows))
    if alter and "from_x" in rb.schema.names:
        col = rb.column("from_x")
        i = rb.schema.get_field_index("from_x")
        shifted = pa.ListArray.from_arrays(col.offsets, pc.add(col.values, 1))
        rb = rb.set_column(i, rb.schema.field(i), shifted)
    bounds = sorted({0, rb.num_rows, *(c % max(rb.num_rows, 1) for c in cuts)})
    pieces = [rb.slice(a, b - a) for a, b in itertools.pairwise(bounds) if b > a]
    return [pieces[k % len(pieces)] for k in sorted(range(len(pieces)), key=lambda k: order[k % len(order)])]


ENTITIES = ["/positions", "/robots/R1/move", "/robots/R2/move", "/events/conflicts", "/robots/R1/dstar",
            "/metrics/R2/expansions"]  # fmt: skip


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    picks=st.lists(
        st.tuples(st.sampled_from(ENTITIES), st.lists(st.integers(0, 40), max_size=3),
                  st.lists(st.integers(0, 9), min_size=1, max_size=4), st.integers(0, 3),
                  st.booleans(), st.booleans()),
        min_size=1, max_size=3, unique_by=lambda t: t[0]),
)  # fmt: skip
def test_both_decoders_agree_on_rewritten_recordings(
    written: list[Path], tmp_path_factory: pytest.TempPathFactory, picks: list[Any]
) -> None:
    src = written[0]  # the demo at standard detail: 4 robots, conflicts
    root = tmp_path_factory.mktemp("rewritten")
    dst = root / "x.rrd"
    changes = {e: (lambda rb, c=c, o=o, s=s, d=d, a=a: _cut(rb, c, o, s, d, a)) for e, c, o, s, d, a in picks}
    _rewrite(src, dst, changes)
    _agree([dst])
    _agree([written[2], dst, written[4]])  # among well-formed files of other shapes
