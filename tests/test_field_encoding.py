"""The g/rhs fields of full detail (schema 3, docs/decisions.md "Recording layout"): whole-number fields
are stored as uint16 (``inf`` = ``schema.FIELD_UNREACHED``) and read back exactly; others stay float32
(NaN = ``inf``); a robot's field has a row only where it changed, so the row in force at every step (what
the viewer shows) is the planner's field of that step."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from hypothesis import given, settings
from hypothesis import strategies as st
from mrd.analysis.decode import field_values
from mrd.recorders import RerunRecorder, record_run
from mrd.recorders.arrow_columns import tensors
from mrd.recorders.channels_robot import encode_field

from mrd import schema
from mrd.events import StepRecord
from mrd.scenario_files import load_scenario
from mrd.simulate import iter_run

INF = math.inf


def _round_trip(fields: list[np.ndarray]) -> list[np.ndarray]:
    array = tensors([encode_field(f) for f in fields], ("y", "x"))
    return [field_values(array[k]) for k in range(len(array))]


def test_known_fields_round_trip_exactly() -> None:
    unit = np.array([[0.0, 1.0, INF], [2.0, 3.0, 65534.0]])
    octile = np.array([[0.0, 1.0, INF], [math.sqrt(2), 1 + 2 * math.sqrt(2), 3.0]])
    unreached = np.full((2, 2), INF)
    assert encode_field(unit).dtype == np.uint16 and encode_field(unreached).dtype == np.uint16
    assert encode_field(unit)[0, 2] == schema.FIELD_UNREACHED == 65535
    assert encode_field(octile).dtype == np.float32
    assert encode_field(np.array([[65535.0]])).dtype == np.float32  # would be taken for inf
    assert encode_field(np.array([[-1.0]])).dtype == np.float32
    got = _round_trip([unit, octile, unreached])
    assert np.array_equal(got[0], unit) and np.array_equal(got[2], unreached)
    assert np.array_equal(got[1], octile.astype(np.float32).astype(np.float64))  # float32, as schema 2


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 6), st.integers(1, 6), st.data(),
)
def test_random_fields_round_trip(h: int, w: int, data: st.DataObject) -> None:
    whole = st.one_of(st.integers(0, 65534).map(float), st.just(INF))
    octile = st.tuples(st.integers(0, 300), st.integers(0, 300)).map(lambda ab: ab[0] + ab[1] * math.sqrt(2))
    mixed = st.one_of(whole, octile)
    fields = [np.array(data.draw(st.lists(st.one_of(whole, mixed) if k % 2 else whole, min_size=h * w,
                                          max_size=h * w)), dtype=np.float64).reshape(h, w)
              for k in range(data.draw(st.integers(1, 4)))]  # fmt: skip
    for want, got in zip(fields, _round_trip(fields), strict=True):
        assert np.array_equal(got, want.astype(np.float32).astype(np.float64))
        if encode_field(want).dtype == np.uint16:
            assert np.array_equal(got, want)  # exact, not only to float32


def _field_rows(path: Path, entity: str) -> dict[int, np.ndarray]:
    out: dict[int, np.ndarray] = {}
    for chunk in rr.chunk.RrdReader(path).store().stream().filter(content=entity).to_chunks():
        if chunk.is_static or chunk.entity_path != entity:
            continue
        rb = chunk.to_record_batch()
        steps = rb.column("step").to_pylist()
        col = rb.column("Tensor:data")
        assert isinstance(col, pa.ListArray)
        for k, step in enumerate(steps):
            out[step] = field_values(col[k].values[0])
    return out


@pytest.mark.parametrize("cost", ["unit", "octile"])
def test_the_field_in_force_at_every_step_is_the_planners(tmp_path: Path, cost: str) -> None:
    sc = load_scenario("paper/demo").with_settings(cost=cost)
    events = list(iter_run(sc, "mrdstar", capture_fields=True, plans=True))
    path = tmp_path / "f.rrd"
    record_run(iter(events), RerunRecorder(path, "full"))
    steps = [e for e in events if isinstance(e, StepRecord)]
    for robot, rid in enumerate(events[0].robot_ids):  # events[0] is the RunStart
        for label in ("g", "rhs"):
            rows = _field_rows(path, f"/robots/{rid}/{label}")
            captured = [(s.step, getattr(s.robots[robot], f"{label}_field")) for s in steps]
            captured = [(t, f) for t, f in captured if f is not None]
            assert captured and min(rows) == captured[0][0]
            assert len(rows) <= len(captured)
            for t, want in captured:
                in_force = rows[max(k for k in rows if k <= t)]
                exact = want if cost == "unit" else want.astype(np.float32).astype(np.float64)
                assert np.array_equal(in_force, exact), (rid, label, t)
            if cost == "unit":
                assert all(encode_field(f).dtype == np.uint16 for _, f in captured)
