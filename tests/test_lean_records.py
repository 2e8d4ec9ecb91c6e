"""Records built only for a consumer that reads them: ``iter_run(plans=False, keys=False)`` (what ``mrd run``
uses) leaves planned paths empty and D* Lite keys out, and changes nothing else of the run."""

from __future__ import annotations

import dataclasses

import pytest

from mrd.scenario_files import load_scenario
from mrd.simulate import run


@pytest.mark.parametrize("name", ["paper/demo", "deadlock/door-2", "deadlock/room-8x8-20"])
def test_lean_records_change_nothing_but_paths_and_keys(name: str) -> None:
    sc = load_scenario(name)
    full = run(sc, "mrdstar")
    lean = run(sc, "mrdstar", plans=False, keys=False)
    assert lean.trajectories == full.trajectories
    assert lean.end == full.end
    for a, b in zip(full.steps, lean.steps, strict=True):
        assert a.conflicts == b.conflicts and a.escapes == b.escapes
        for ra, rb in zip(a.robots, b.robots, strict=True):
            assert rb.keys is None
            assert rb.planned_path in ((), ra.planned_path)  # empty for planning robots only
            same = dataclasses.replace(rb, keys=ra.keys, planned_path=ra.planned_path, replan_us=ra.replan_us)
            assert same == ra
    assert any(rs.keys is not None for s in full.steps for rs in s.robots)
