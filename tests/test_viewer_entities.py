"""The viewer entities that keep runs of many robots readable (issue 21; docs/recording-schema.md), read
back from the files with ``rr.chunk.RrdReader`` (tests/test_recording.py's helpers, no mrd code):

* the fast recorder writes exactly what the plain per-step ``rr.log`` writer (tests/log_recorder.py)
  writes for ``/aggregates/<metric>``, ``/world/escaping`` and ``/world/marker_labels``;
* the aggregates are the sum, mean and max of the robots' own series (read back), and only beyond 16
  robots; the sensing windows are not drawn beyond 16 robots;
* the robots marked as escaping are those of the run's escape events, from start to done;
* the labels: one per marked cell, and a hand-computed anchor inside the map for a robot in a corner.
"""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from mrd.recorders import RerunRecorder, record_run

from mrd.events import Event, RunStart, StepRecord
from mrd.scenario_files import load_scenario, read_scenario
from mrd.simulate import iter_run
from tests.log_recorder import LogRecorder
from tests.test_recording import entity_paths, rows

CASES = [("paper/demo", "standard"), ("deadlock/door-2", "standard"), ("deadlock/room-8x8-20", "standard"),
         ("paper/demo@5", "standard"), ("paper/demo@5", "summary")]  # fmt: skip
ENTITIES = ("/aggregates/expansions", "/aggregates/replan_us", "/world/escaping", "/world/marker_labels",
            "/world/auv_fill")


def _events(scene: str, detail: str) -> list[Event]:
    name, _, limit = scene.partition("@")
    sc = load_scenario(name)
    sc = replace(sc, max_steps=int(limit)) if limit else sc
    tick = itertools.count()  # a deterministic clock: replan_us is the same in both files
    return list(iter_run(sc, "mrdstar", plans=detail != "summary", clock=lambda: next(tick) * 1e-6))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Path, Path, list[Event]]]:
    d = tmp_path_factory.mktemp("scale")
    out = []
    for k, (scene, detail) in enumerate(CASES):
        events = _events(scene, detail)
        fast, plain = d / f"fast-{k}.rrd", d / f"plain-{k}.rrd"
        record_run(iter(events), RerunRecorder(fast, detail, flush_every=7))
        record_run(iter(events), LogRecorder(plain, detail))
        out.append((fast, plain, events))
    return out


def _plain(rs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "_rid"} for r in rs]


@pytest.mark.parametrize("case", range(len(CASES)), ids=[f"{s}-{d}" for s, d in CASES])
def test_fast_and_plain_writers_agree_on_the_viewer_entities(recorded: list[Any], case: int) -> None:
    fast, plain, _ = recorded[case]
    for entity in ENTITIES:
        assert _plain(rows(fast, entity)) == _plain(rows(plain, entity)), entity


def test_the_cases_have_what_is_compared(recorded: list[Any]) -> None:
    written = [entity_paths(fast) for fast, _, _ in recorded]
    for entity in ENTITIES:
        assert any(entity in w for w in written), entity
    assert all(len(rows(fast, "/world/marker_labels")) > 0 for fast, _, _ in recorded)


def test_aggregates_are_the_robots_series_beyond_16_robots_only(recorded: list[Any]) -> None:
    demo, _, _ = recorded[0]
    assert not {p for p in entity_paths(demo) if p.startswith("/aggregates")}
    assert "/world/sensing" in entity_paths(demo)
    fast, _, events = recorded[2]
    start = events[0]
    assert isinstance(start, RunStart) and len(start.robot_ids) == 20
    assert "/world/sensing" not in entity_paths(fast)  # 20 windows would cover the map
    for metric in ("expansions", "replan_us"):
        per_robot = [{r["step"]: r["Scalars:scalars"][0] for r in rows(fast, f"/metrics/{rid}/{metric}")}
                     for rid in start.robot_ids]  # fmt: skip
        agg = rows(fast, f"/aggregates/{metric}")
        assert [r["step"] for r in agg] == sorted(per_robot[0])
        for r in agg:
            values = [series[r["step"]] for series in per_robot]
            total, mean, top = r["Scalars:scalars"]
            assert total == pytest.approx(sum(values)) and top == max(values)
            assert mean == pytest.approx(sum(values) / 20)
        assert any(r["Scalars:scalars"][0] > r["Scalars:scalars"][2] > 0 for r in agg)


def test_robots_under_an_escape_plan_are_marked_until_it_ends(recorded: list[Any]) -> None:
    fast, _, events = recorded[1]
    steps = [e for e in events if isinstance(e, StepRecord)]
    assert any(ev.action == "start" for s in steps for ev in s.escapes)
    marked = {r["step"]: sorted(tuple(int(v - 0.5) for v in c) for c in r["Boxes2D:centers"])
              for r in rows(fast, "/world/escaping")}  # fmt: skip
    under: set[int] = set()
    seen_plan = False
    for s in steps:
        for ev in s.escapes:
            if ev.action in ("start", "replan"):
                under |= set(ev.group)
            elif ev.action in ("done", "failed"):
                under -= set(ev.group)
        want = sorted(rs.position for rs in s.robots if rs.robot in under)
        if want:
            seen_plan = True
            assert marked.get(s.step) == want, s.step
        else:
            assert marked.get(s.step, []) == [], s.step
    assert seen_plan


def test_one_label_per_marked_cell(recorded: list[Any]) -> None:
    fast, _, events = recorded[0]
    conflicts = {e.step: e.conflicts for e in events if isinstance(e, StepRecord)}
    rows_ = rows(fast, "/world/marker_labels")
    assert any(r["Points2D:labels"] and r["Points2D:labels"][-1].endswith("+2") for r in rows_)
    for r in rows_:
        targets = {c.target for c in conflicts.get(r["step"], ())}
        if targets:
            anchors = {tuple(p) for p in r["Points2D:positions"]}
            assert len(r["Points2D:labels"]) == len(targets) == len(anchors)


def test_a_not_at_goal_label_in_a_corner_stays_on_the_map(tmp_path: Path) -> None:
    """R1 is walled into the bottom-left corner of a 6 x 4 map: its label at ``T`` is anchored at x =
    1.5 (``min(w/2, max(1.5, w/8))`` from the side), y = 2 (the top of the row above the bottom row)."""
    toml = tmp_path / "corner.toml"
    toml.write_text(
        'name = "corner"\nmax_steps = 3\n[map]\nrows = ["......", "......", "@@....", ".@...."]\n'
        '[[robots]]\nid = "R1"\nstart = [0, 3]\ngoal = [5, 0]\n'
        '[[robots]]\nid = "R2"\nstart = [5, 3]\ngoal = [4, 0]\n'
    )
    rrd = tmp_path / "corner.rrd"
    record_run(iter_run(read_scenario(toml), "mrdstar"), RerunRecorder(rrd, "standard"))
    last = rows(rrd, "/world/marker_labels")[-1]
    assert last["Points2D:positions"] == [[1.5, 2.0]]
    assert last["Points2D:labels"][0].startswith("R1 not at its goal")
