"""Acceptance tests of the Rerun recorder (issue 4).

Every check reads the file back with ``rerun.chunk.RrdReader`` directly (never through ``mrd.analysis``)
and compares it with the events the planner yielded, kept aside while recording.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rerun as rr
from mrd.recorders import NullRecorder, Recorder, RerunRecorder, record_run
from mrd.recorders.base import Event
from typer.testing import CliRunner

from mrd.events import AuvCell, ConflictEvent, DStarKeys, RobotStep, RunEnd, RunStart, StepRecord
from mrd.scenario_files import list_scenarios, load_scenario
from mrd.simulate import RunResult, iter_run

# ---------------------------------------------------------------- reading helpers (RrdReader only)


def rows(path: Path, entity: str, component: str | None = None) -> list[dict[str, Any]]:
    """Temporal rows of exactly ``entity`` as dicts {step, <component>: list of instances}, sorted by step
    (and log order within a step). Components split over chunks are re-joined by row id."""
    by_row: dict[bytes, dict[str, Any]] = {}
    stream = rr.chunk.RrdReader(path).store().stream().filter(content=entity)
    for chunk in stream.to_chunks():
        if chunk.is_static or chunk.entity_path != entity:
            continue
        rb = chunk.to_record_batch()
        data = rb.to_pydict()
        for k, rid in enumerate(data["rerun.controls.RowId"]):
            row = by_row.setdefault(rid, {"step": data["step"][k], "_rid": rid})
            for name in rb.schema.names:
                if (rb.schema.field(name).metadata or {}).get(b"rerun:kind") == b"data":
                    row[name] = data[name][k]
    out = sorted(by_row.values(), key=lambda r: (r["step"], r["_rid"]))
    if component is not None:
        out = [r for r in out if component in r]
    return out


def static_values(path: Path, entity: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for chunk in rr.chunk.RrdReader(path).store().stream().filter(content=entity).to_chunks():
        if not chunk.is_static or chunk.entity_path != entity:
            continue
        rb = chunk.to_record_batch()
        for name in rb.schema.names:
            if (rb.schema.field(name).metadata or {}).get(b"rerun:kind") == b"data":
                out[name] = rb.column(name)[0].as_py()
    return out


def entity_paths(path: Path) -> set[str]:
    return {c.entity_path for c in rr.chunk.RrdReader(path).store().stream().to_chunks()}


def cell_of(point: list[float]) -> tuple[int, int]:
    x, y = point
    assert math.isclose(x % 1, 0.5) and math.isclose(y % 1, 0.5), point
    return math.floor(x), math.floor(y)


# ---------------------------------------------------------------- recording helpers


def tee(events: Iterator[Event], kept: list[Event]) -> Iterator[Event]:
    for ev in events:
        kept.append(ev)
        yield ev


def record(scenario: str, path: Path, detail: str = "standard", **kw: Any) -> RunResult:
    sc = load_scenario(scenario)
    kept: list[Event] = []
    capture = detail == "full"
    record_run(tee(iter_run(sc, capture_fields=capture), kept), RerunRecorder(path, detail=detail, **kw))
    start, *steps, end = kept
    assert isinstance(start, RunStart) and isinstance(end, RunEnd)
    return RunResult(start, end, [s for s in steps if isinstance(s, StepRecord)])


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunResult]:
    path = tmp_path_factory.mktemp("rec") / "demo.rrd"
    return path, record("paper/demo", path)


# ---------------------------------------------------------------- acceptance on a paper scene


def test_demo_scene_exercises_the_schema(demo: tuple[Path, RunResult]) -> None:
    """The scene itself must have what the other tests compare: otherwise they prove little."""
    _, res = demo
    assert len(res.start.robot_ids) >= 3 and (res.start.truth == 2).any()
    assert any(s.conflicts for s in res.steps)
    assert any(rs.auvs for s in res.steps for rs in s.robots)
    assert any(rs.discovered for s in res.steps for rs in s.robots)
    assert any(rs.action == "wait" for s in res.steps for rs in s.robots)


def test_positions_at_every_step_equal_the_trajectories(demo: tuple[Path, RunResult]) -> None:
    path, res = demo
    T = res.end.steps
    pos = rows(path, "/positions", "Points2D:positions")  # what analysis reads
    assert [r["step"] for r in pos] == list(range(T + 1))
    trajs = res.trajectories
    for r in pos:
        cells = [cell_of(p) for p in r["Points2D:positions"]]
        assert cells == [tuple(traj[r["step"]]) for traj in trajs]
    for i, rid in enumerate(res.start.robot_ids):  # what the viewer draws: one entity per robot
        disc = rows(path, f"/world/robots/{rid}", "Points2D:positions")
        assert [cell_of(r["Points2D:positions"][0]) for r in disc] == [tuple(c) for c in trajs[i]]
        assert static_values(path, f"/world/robots/{rid}")["Points2D:labels"] == [rid]


def test_moves_at_every_step(demo: tuple[Path, RunResult]) -> None:
    path, res = demo
    T = res.end.steps
    for i, rid in enumerate(res.start.robot_ids):
        mv = rows(path, f"/robots/{rid}/move", "action")
        assert [r["step"] for r in mv] == list(range(T))
        for r, step in zip(mv, res.steps, strict=True):
            rs = step.robots[i]
            got = tuple(
                r[k] for k in ("from_x", "from_y", "to_x", "to_y", "action", "wait_reason", "heading")
            )
            want = ([rs.position[0]], [rs.position[1]], [rs.next_position[0]], [rs.next_position[1]],
                    [rs.action], [rs.wait_reason], [rs.heading])  # fmt: skip
            assert got == want, (rid, r["step"])


def test_auvs_at_every_step_with_their_templates(demo: tuple[Path, RunResult]) -> None:
    path, res = demo
    T = res.end.steps
    ids = res.start.robot_ids
    for i, rid in enumerate(ids):
        auv = rows(path, f"/robots/{rid}/auv", "Boxes2D:centers")
        assert [r["step"] for r in auv] == list(range(T + 1))
        assert auv[-1]["Boxes2D:centers"] == []  # cleared at the final step
        for r, step in zip(auv, res.steps, strict=False):
            want = step.robots[i].auvs
            assert [cell_of(c) for c in r["Boxes2D:centers"]] == [a.cell for a in want]
            assert list(zip(r["x"], r["y"], strict=True)) == [a.cell for a in want]
            assert r["template"] == [a.template for a in want]
            assert r["source"] == [ids[a.source] for a in want]


def test_conflicts_match_the_planner(demo: tuple[Path, RunResult]) -> None:
    path, res = demo
    ids = res.start.robot_ids
    want = [(c.step, c.kind, ids[c.higher], ids[c.lower], ids[c.target], c.template, len(c.cells),
             c.new_cells) for s in res.steps for c in s.conflicts]  # fmt: skip
    got = []
    for r in rows(path, "/events/conflicts", "type"):
        for j in range(len(r["type"])):
            got.append((r["step"], r["type"][j], r["higher"][j], r["lower"][j], r["target"][j],
                        r["template"][j], r["n_cells"][j], r["new_cells"][j]))  # fmt: skip
    assert got == want and want
    log = [t for r in rows(path, "/events/log", "TextLog:text") for t in r["TextLog:text"]]
    assert sum(" > " in t for t in log) == len(want)


def test_dstar_paths_metrics_and_belief(demo: tuple[Path, RunResult]) -> None:
    path, res = demo
    T = res.end.steps
    # robots that arrived early stop planning: both branches below are exercised
    assert any(rs.keys is None for s in res.steps for rs in s.robots)
    for i, rid in enumerate(res.start.robot_ids):
        dstar = {r["step"]: r for r in rows(path, f"/robots/{rid}/dstar", "km")}
        for step in res.steps:
            keys = step.robots[i].keys
            if keys is None:
                assert step.step not in dstar
                continue
            r = dstar[step.step]
            assert (r["km"], r["k1"], r["k2"], r["top_k1"], r["top_k2"], r["g"], r["rhs"]) == (
                [keys.km], [keys.start_key[0]], [keys.start_key[1]], [keys.top_key[0]], [keys.top_key[1]],
                [keys.g_start], [keys.rhs_start])  # fmt: skip
            assert (r["queue_size"], r["expansions"]) == ([keys.queue_size], [keys.expansions])
        paths = rows(path, f"/robots/{rid}/path", "LineStrips2D:strips")
        assert [r["step"] for r in paths] == list(range(T + 1))
        for r, step in zip(paths, res.steps, strict=False):
            planned = step.robots[i].planned_path
            assert r["length"] == [len(planned)]
            if planned:
                (strip,) = r["LineStrips2D:strips"]
                assert [cell_of(p) for p in strip] == list(planned[:64])
        exp = rows(path, f"/metrics/{rid}/expansions", "Scalars:scalars")
        assert [r["step"] for r in exp] == list(range(T))
        belief = {
            r["step"]: list(zip(r["x"], r["y"], strict=True))
            for r in rows(path, f"/robots/{rid}/belief", "x")
        }
        assert belief == {s.step: list(s.robots[i].discovered) for s in res.steps if s.robots[i].discovered}


def test_map_and_properties(demo: tuple[Path, RunResult]) -> None:
    path, res = demo
    img = static_values(path, "/world/map")
    fmt = img["SegmentationImage:format"][0]
    h, w = res.start.truth.shape
    assert (fmt["width"], fmt["height"]) == (w, h)
    buf = np.asarray(img["SegmentationImage:buffer"][0], dtype=np.uint8).reshape(h, w)
    assert (buf == res.start.truth).all() and (buf == 2).any()
    props = static_values(path, "/__properties/mrd")
    assert props["scenario"] == ["paper/demo"] and props["planner"] == ["mrdstar"]
    assert props["schema_version"] == [3] and props["robot_ids"] == list(res.start.robot_ids)
    assert props["starts"] == [v for c in res.start.starts for v in c]
    assert props["status"] == [res.end.status] and props["steps"] == [res.end.steps]
    assert props["reached"] == list(res.end.reached)
    assert props["sensing_radius"] == [res.start.sensing_radius] and props["cost"] == [res.start.cost]
    assert props["mrd_version"] and props["detail"] == ["standard"]


def test_blueprint_is_embedded(demo: tuple[Path, RunResult]) -> None:
    path, _ = demo
    reader = rr.chunk.RrdReader(path)
    (bp,) = reader.blueprints()
    views = {}
    for chunk in reader.stream(store=bp).to_chunks():
        d = chunk.to_record_batch().to_pydict()
        if "ViewBlueprint:class_identifier" in d:
            views[d["ViewBlueprint:display_name"][0][0]] = d["ViewBlueprint:class_identifier"][0][0]
    assert views == {"Grid": "2D", "Expansions per step": "TimeSeries", "Replan time (µs)": "TimeSeries",
                     "Conflicts": "TextLog", "Legend": "TextDocument"}  # fmt: skip


def archetype_fields(path: Path) -> dict[str, tuple[str, str, str]]:
    """component -> (archetype, component type, Arrow type) of every archetype column in a file."""
    out: dict[str, tuple[str, str, str]] = {}
    for chunk in rr.chunk.RrdReader(path).store().stream().to_chunks():
        for f in chunk.to_record_batch().schema:
            md = f.metadata or {}
            if md.get(b"rerun:kind") == b"data" and b"rerun:archetype" in md:
                key = md[b"rerun:component"].decode()
                value = (md[b"rerun:archetype"].decode(), md[b"rerun:component_type"].decode(), str(f.type))
                assert out.setdefault(key, value) == value, (key, out[key], value)
    return out


def test_fast_columns_are_what_rerun_archetypes_write(tmp_path: Path) -> None:
    """The recorder builds Arrow columns itself (for speed): they must be exactly Rerun's own."""
    mine = tmp_path / "mine.rrd"
    record("paper/demo", mine, detail="full")
    ref = tmp_path / "ref.rrd"
    rec = rr.RecordingStream("ref", recording_id="ref")
    rec.save(ref)
    rec.set_time("step", sequence=0)
    xy = np.zeros((2, 2), dtype=np.float32)
    for entity, archetype in (
        (
            "p",
            rr.Points2D(
                xy, class_ids=[0, 1], labels=["a", "b"], radii=0.3, draw_order=1.0, show_labels=False,
                colors=[1, 2],
            ),
        ),
        ("a", rr.Arrows2D(origins=xy, vectors=xy, class_ids=[0, 1], show_labels=False, draw_order=1.0)),
        ("b", rr.Boxes2D(centers=xy, half_sizes=xy, colors=[1, 2], radii=0.1, draw_order=1.0,
                         labels=["a", "b"], show_labels=True)),
        ("d", rr.TextDocument("x", media_type="text/markdown")),
        ("l", rr.LineStrips2D([xy], colors=[1], radii=0.1, draw_order=1.0)),
        ("s", rr.Scalars([1.0])),
        ("sl", rr.SeriesLines(colors=[1], names=["x"])),
        ("t", rr.TextLog("x", level="WARN")),
        ("g", rr.Tensor(np.zeros((2, 3), dtype=np.float32), dim_names=["y", "x"])),
    ):
        rec.log(entity, archetype)
    rec.disconnect()
    reference = archetype_fields(ref)
    got = archetype_fields(mine)
    assert {"Points2D:positions", "LineStrips2D:strips", "Boxes2D:half_sizes", "Tensor:data"} <= set(got)
    for component, value in got.items():
        if component.startswith(("AnnotationContext", "SegmentationImage", "RecordingInfo")):
            continue
        assert reference.get(component) == value, component


# ---------------------------------------------------------------- detail levels


def test_summary_has_positions_moves_and_events_only(tmp_path: Path) -> None:
    path = tmp_path / "s.rrd"
    res = record("paper/cst3-n", path, detail="summary")
    paths = entity_paths(path)
    events = {p for p in paths if p.startswith("/events")}
    assert events == {"/events/conflicts"}  # no log; no escapes in this scene
    assert not any(p.endswith("/dstar") or p.startswith("/metrics") for p in paths)
    assert not any(p.endswith(("/auv", "/path")) for p in paths)
    assert not any(p.startswith("/world/robots/") for p in paths)  # batches: no per-robot copies
    assert len(rows(path, "/positions", "Points2D:positions")) == res.end.steps + 1
    for rid in res.start.robot_ids:
        assert len(rows(path, f"/robots/{rid}/move", "action")) == res.end.steps


def test_summary_recordings_give_analysis_every_conflict(tmp_path: Path) -> None:
    """Batches record at summary detail: their analysis must count the conflicts, not print 0."""
    from mrd.analysis.report import analyze_files

    path = tmp_path / "s.rrd"
    res = record("paper/demo", path, detail="summary")
    want = sum(len(s.conflicts) for s in res.steps)
    assert want > 0
    a = analyze_files([path])
    assert int(a.run_table["conflicts"].iloc[0]) == want == len(a.loaded.conflicts)


def test_full_adds_g_and_rhs_fields(tmp_path: Path) -> None:
    """Rows where the robot's field changed (schema 3; the first at its first captured step), the values
    exactly the planner's (tests/test_field_encoding.py checks every step and both cost models)."""
    from mrd.analysis.decode import field_values

    path = tmp_path / "f.rrd"
    res = record("paper/worked-example", path, detail="full")
    rid = res.start.robot_ids[0]
    g = rows(path, f"/robots/{rid}/g", "Tensor:data")
    captured = [s for s in res.steps if s.robots[0].g_field is not None]
    assert g, "the planner captured no fields"
    assert g[0]["step"] == captured[0].step and {r["step"] for r in g} <= {s.step for s in captured}
    first = captured[0].robots[0].g_field
    assert first is not None
    (entity,) = [c for c in rr.chunk.RrdReader(path).store().stream().filter(content=f"/robots/{rid}/g")
                 .to_chunks() if not c.is_static]  # fmt: skip
    data = field_values(entity.to_record_batch().column("Tensor:data")[0].values[0])
    assert np.array_equal(data, first)
    assert "/robots/R1/rhs" in entity_paths(path)


@pytest.mark.parametrize("flush_every", [3, 4])
def test_many_blocks_of_steps_read_back_identically(tmp_path: Path, flush_every: int) -> None:
    """Small blocks split every entity over several chunks (4 divides the demo's 16 steps, so the last
    block holds only the final step): nothing may be lost, duplicated or reordered."""
    path = tmp_path / "blocks.rrd"
    res = record("paper/demo", path, flush_every=flush_every)
    assert res.end.steps == 16
    pos = rows(path, "/positions", "Points2D:positions")
    assert [[cell_of(p) for p in r["Points2D:positions"]] for r in pos] == [
        [tuple(t[k]) for t in res.trajectories] for k in range(res.end.steps + 1)
    ]
    for i, rid in enumerate(res.start.robot_ids):
        auv = rows(path, f"/robots/{rid}/auv", "x")
        assert [r["step"] for r in auv] == list(range(res.end.steps + 1))
        assert [r["x"] for r in auv[:-1]] == [[a.cell[0] for a in s.robots[i].auvs] for s in res.steps]
        assert [r["step"] for r in rows(path, f"/robots/{rid}/move", "action")] == list(range(res.end.steps))
    log = rows(path, "/events/log", "TextLog:text")
    assert sum(len(r["TextLog:text"]) for r in log) == 2 + sum(len(s.conflicts) for s in res.steps)


# ---------------------------------------------------------------- a hand-made run: exact values


def tiny_run() -> list[Event]:
    """2 robots, 3 steps, one CST3, one wait, one hidden obstacle sensed, an infinite g."""
    truth = np.zeros((4, 5), dtype=np.uint8)
    truth[1, 2], truth[2, 3] = 1, 2
    start = RunStart(scenario="test/tiny", planner="mrdstar", seed=7, cost="unit", corner_cutting=False,
                     sensing_radius=1, max_steps=10, truth=truth, robot_ids=("A", "b/2"),
                     starts=((0, 0), (4, 3)), goals=((3, 0), (1, 3)))  # fmt: skip
    traj = [[(0, 0), (1, 0), (2, 0), (3, 0)], [(4, 3), (4, 3), (3, 3), (2, 3)]]
    steps: list[Event] = []
    for t in range(3):
        robots = []
        for i in range(2):
            p, q = traj[i][t], traj[i][t + 1]
            robots.append(RobotStep(
                robot=i, position=p, heading=2 if i == 0 else 6, next_position=q,
                action="move" if p != q else "wait", wait_reason="" if p != q else "no_path_auv",
                auvs=(AuvCell((3, 2), "AUVT1", 0),) if (i, t) == (1, 0) else (),
                planned_path=tuple(traj[i][t:]), discovered=((3, 2),) if (i, t) == (1, 1) else (),
                keys=DStarKeys(km=float(t), start_key=(3.0 - t, 3.0 - t), top_key=(3.0, 3.0), queue_size=4,
                               expansions=5 + t, g_start=math.inf if t == 0 else 2.0, rhs_start=2.0),
                replan_us=12.5))  # fmt: skip
        conf = (ConflictEvent(0, "CST3", 0, 1, 1, "AUVT1", ((3, 2),)),) if t == 0 else ()
        steps.append(StepRecord(step=t, robots=tuple(robots), conflicts=conf))
    end = RunEnd(steps=3, final_positions=((3, 0), (2, 3)), reached=(True, False), status="max_steps")
    return [start, *steps, end]


def test_tiny_run_exact_values(tmp_path: Path) -> None:
    path = tmp_path / "tiny.rrd"
    record_run(iter(tiny_run()), RerunRecorder(path))
    props = static_values(path, "/__properties/mrd")
    assert (
        props["robot_paths"] == ["A", "b_2"]
        and props["no_path"] == []
        and props["final_positions"] == [3, 0, 2, 3]
    )
    wait = rows(path, "/robots/b_2/move", "action")[0]
    assert (wait["action"], wait["wait_reason"]) == (["wait"], ["no_path_auv"])
    assert rows(path, "/robots/b_2/dstar", "g")[0]["g"] == [math.inf]
    assert [r["x"] for r in rows(path, "/robots/A/auv", "x")] == [[], [], [], []]
    sensed = rows(path, "/world/sensed", "Boxes2D:centers")
    assert [(r["step"], [cell_of(c) for c in r["Boxes2D:centers"]]) for r in sensed] == [(1, [(3, 2)])]
    heads = rows(path, "/world/robots/b_2", "Arrows2D:vectors")
    assert len(heads) == 4
    from mrd.palette import robot_rgb

    r, g, b = robot_rgb(1)
    series = static_values(path, "/metrics/b_2/replan_us")  # once, static: the plot legend shows it
    assert series["SeriesLines:names"] == ["b/2"]
    assert series["SeriesLines:colors"] == [r << 24 | g << 16 | b << 8 | 255]
    assert "SeriesLines:colors" not in rows(path, "/metrics/b_2/replan_us")[0]
    vx, vy = heads[-1]["Arrows2D:vectors"][0]  # b/2 ends moving west
    assert vx < 0 and vy == 0


def test_heading_arrows_stay_on_the_map(tmp_path: Path) -> None:
    """Robots on edge cells heading outward (the demo's robots arrive at goals on the border) get arrows
    that end on the border; every other arrow keeps its full length (0.75 x the unit step)."""
    from mrd.moves import DIRECTIONS

    sc = load_scenario("paper/demo")
    path = tmp_path / "demo.rrd"
    record_run(iter_run(sc, "mrdstar", plans=True), RerunRecorder(path))
    height, width = sc.height, sc.width
    clipped = full = 0
    for rid in [r.id for r in sc.robots]:
        origins = rows(path, f"/world/robots/{rid}", "Arrows2D:origins")
        vectors = rows(path, f"/world/robots/{rid}", "Arrows2D:vectors")
        assert len(origins) == len(vectors) > 0
        for o_row, v_row in zip(origins, vectors, strict=True):
            (ox, oy), (vx, vy) = o_row["Arrows2D:origins"][0], v_row["Arrows2D:vectors"][0]
            tip = (ox + vx, oy + vy)
            assert -1e-6 <= tip[0] <= width + 1e-6 and -1e-6 <= tip[1] <= height + 1e-6, (rid, tip)
            step = (round(vx / abs(vx)) if vx else 0, round(vy / abs(vy)) if vy else 0)
            assert step in DIRECTIONS
            if math.isclose(math.hypot(vx, vy), 0.75 * math.hypot(*step), rel_tol=1e-6):
                full += 1
            else:
                clipped += 1
                assert min(tip[0], width - tip[0], tip[1], height - tip[1]) < 1e-6  # ends on the border
    assert clipped > 0 and full > clipped


def test_zero_step_run(tmp_path: Path) -> None:
    """Every robot starts on its goal: T = 0, positions at step 0 only, no moves."""
    start, *_ = tiny_run()
    assert isinstance(start, RunStart)
    end = RunEnd(steps=0, final_positions=start.starts, reached=(True, True), status="solved")
    path = tmp_path / "zero.rrd"
    record_run(iter([start, end]), RerunRecorder(path))
    assert [r["step"] for r in rows(path, "/positions", "Points2D:positions")] == [0]
    assert rows(path, "/robots/A/move") == [] and rows(path, "/robots/A/auv", "x")[0]["x"] == []
    assert static_values(path, "/__properties/mrd")["steps"] == [0]


# ---------------------------------------------------------------- atomicity


def failing(events: list[Event], after: int, exc: BaseException) -> Iterator[Event]:
    for k, ev in enumerate(events):
        if k == after:
            raise exc
        yield ev


@pytest.mark.parametrize("exc", [RuntimeError("planner broke"), KeyboardInterrupt()])
def test_failed_run_leaves_no_file(tmp_path: Path, exc: BaseException) -> None:
    path = tmp_path / "x.rrd"
    with pytest.raises(type(exc)):
        record_run(failing(tiny_run(), 3, exc), RerunRecorder(path))
    assert os.listdir(tmp_path) == []


def test_record_run_rejects_malformed_streams_and_aborts() -> None:
    class Spy(NullRecorder):
        aborted = 0

        def abort(self) -> None:
            self.aborted += 1

    ev = tiny_run()
    for bad in (ev[1:], ev[:-1], [*ev, ev[1]]):
        spy = Spy()
        with pytest.raises(ValueError):
            record_run(iter(bad), spy)
        assert spy.aborted == 1
    assert isinstance(RerunRecorder("x.rrd"), Recorder)
    assert record_run(iter(ev), NullRecorder()).steps == 3


# ---------------------------------------------------------------- CLI

runner = CliRunner()


def cli(args: list[str]) -> Any:
    from mrd.cli import _register, app

    _register()
    return runner.invoke(app, args)


def test_cli_default_demo(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    result = cli(["record"])
    assert result.exit_code == 0, result.output
    assert "mrd-paper-demo.rrd" in result.output and "mrd view" in result.output
    assert os.listdir(tmp_path) == ["mrd-paper-demo.rrd"]
    assert static_values(tmp_path / "mrd-paper-demo.rrd", "/__properties/mrd")["scenario"] == ["paper/demo"]


def test_cli_glob_writes_one_file_each(tmp_path: Path) -> None:
    out = tmp_path / "recs"
    result = cli(["record", "paper/cst3-n*", "-o", str(out), "--detail", "summary"])
    assert result.exit_code == 0, result.output
    want = sorted(f"mrd-{n.replace('/', '-')}.rrd" for n in list_scenarios("paper/cst3-n*"))
    assert sorted(os.listdir(out)) == want and len(want) == 3


MOVINGAI = Path(__file__).resolve().parents[1].parent / "shared" / "benchmarks" / "movingai"


@pytest.mark.skipif(not MOVINGAI.is_dir(), reason="needs ../shared/benchmarks/movingai")
def test_cli_movingai_input(tmp_path: Path) -> None:
    out = tmp_path / "m.rrd"
    args = ["record", "--map", str(MOVINGAI / "maps" / "random-32-32-10.map"), "--agents", "3",
            "--scen", str(MOVINGAI / "scen" / "random-32-32-10-random-1.scen"), "-o", str(out)]  # fmt: skip
    result = cli(args)
    assert result.exit_code == 0, result.output
    props = static_values(out, "/__properties/mrd")
    assert props["robot_ids"] == ["R1", "R2", "R3"] and props["width"] == [32] and props["status"]
    assert len(rows(out, "/positions", "Points2D:positions")) == props["steps"][0] + 1


def test_cli_errors_are_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mrd.cli import main

    monkeypatch.chdir(tmp_path)
    for args in (["record", "paper/no-such-scene"], ["record", "--detail", "everything"],
                 ["record", "--map", "x.map"], ["view", "missing.rrd"]):  # fmt: skip
        with pytest.raises(SystemExit) as exc:
            main(args)
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert exc.value.code == 2 and not out, (args, out, err)
        assert len(lines) == 1 and lines[0].startswith("error: "), (args, err)
    assert os.listdir(tmp_path) == []


def test_view_without_display_suggests_web_viewer(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    if sys.platform in ("darwin", "win32"):
        pytest.skip("always has a display")
    f = tmp_path / "r.rrd"
    record_run(iter(tiny_run()), RerunRecorder(f, detail="summary"))
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = cli(["view", str(f)])
    # the hint must not suggest `rerun --web-viewer`, which listens on every interface
    assert result.exit_code == 2 and "mrd view --web" in result.output and "rerun --web" not in result.output


def _viewer_children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(c) for c in path.read_text().split()] if path.exists() else []


def _gone(pid: int, within: float = 120.0) -> bool:  # a backstop: it normally goes at once
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
            # a zombie (exited, not yet reaped by init) counts as gone
            if Path(f"/proc/{pid}/stat").read_text().split(") ")[-1].startswith("Z"):
                return True
        except (ProcessLookupError, FileNotFoundError):
            return True
        time.sleep(0.1)
    return False


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGKILL])
def test_view_web_serves_the_url_it_prints_and_never_outlives_mrd(tmp_path: Path, stop: int) -> None:
    """The real `mrd view --web`: the printed address answers on loopback with the viewer's page; when
    mrd is stopped (SIGTERM) or killed (SIGKILL), its viewer goes too."""
    import urllib.request

    if not Path("/proc/self/task").exists():
        pytest.skip("needs Linux /proc to find the viewer process")
    f = tmp_path / "r.rrd"
    record_run(iter(tiny_run()), RerunRecorder(f, detail="summary"))
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.Popen(
        [sys.executable, "-c", "from mrd.cli import main; main()", "view", "--web", str(f)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    viewers: list[int] = []
    try:
        assert proc.stderr is not None
        first = proc.stderr.readline()
        assert first.startswith("open http://127.0.0.1:"), first
        url = first.split()[1]
        deadline = time.monotonic() + 300  # a backstop for a loaded machine
        while True:
            try:
                with urllib.request.urlopen(url, timeout=2) as resp:
                    page = resp.read().decode("utf-8", "replace")
                break
            except OSError:
                assert time.monotonic() < deadline and proc.poll() is None, "web viewer never answered"
                time.sleep(0.3)
        assert resp.status == 200 and "<html" in page.lower()
        viewers = _viewer_children(proc.pid)
        assert len(viewers) == 1
        proc.send_signal(stop)
        proc.wait(timeout=300)
        assert _gone(viewers[0]), "the viewer outlived mrd"
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in viewers:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


def test_sigint_leaves_no_recording(tmp_path: Path) -> None:
    """Ctrl-C during `mrd record`: exit 130, the message, no .rrd under the final name, no temp file."""
    repo = str(Path(__file__).resolve().parents[1])
    ready = tmp_path.parent / f"{tmp_path.name}.ready"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([repo, os.environ.get("PYTHONPATH", "")]),
           "MRD_TEST_READY": str(ready)}  # fmt: skip
    cmd = [sys.executable, "-m", "tests.slow_cli", "record", "paper/demo"]  # 0.5 s per step
    proc = subprocess.Popen(
        cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 300  # a backstop for a loaded machine; readiness is the file
        while not ready.exists():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the recording never started"
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()  # 16 steps x 0.5 s: still recording
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (out, err)
    assert err.strip() == "interrupted: no recording written"
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("module", ["typer", "numba", "rerun"])
def test_ctrl_c_during_start_up_exits_130_without_a_traceback(tmp_path: Path, module: str) -> None:
    """A Ctrl-C while ``mrd`` is still importing (the CLI itself, the kernel's numba, Rerun) used to print a
    raw traceback from inside the import and exit -2. The SIGINT arrives exactly as ``module`` starts
    being imported (tests/interrupt_on_import.py), through the installed console entry point."""
    repo = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([repo, os.environ.get("PYTHONPATH", "")])}
    cmd = [sys.executable, "-m", "tests.interrupt_on_import", module, "record", "paper/demo"]
    r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 130, (r.returncode, r.stderr[-3000:])
    lines = r.stderr.splitlines()  # "interrupted", or the record command's own "interrupted: ..." line
    assert len(lines) == 1 and lines[0].startswith("interrupted"), r.stderr[-3000:]
    assert os.listdir(tmp_path) == []


def test_markers_outline_the_robots_of_each_steps_conflicts_and_escapes(tmp_path: Path) -> None:
    """Recomputed from the planner's events: red outlines on the targets of the step's conflicts, amber on
    an escape group; a step without any after one with some clears them; nothing at step T."""
    for scene in ("paper/crowding-fig38", "deadlock/door-1"):
        path = tmp_path / "m.rrd"
        res = record(scene, path)
        want: dict[int, set[tuple[int, int]]] = {}
        for s in res.steps:
            robots = {c.target for c in s.conflicts}
            robots |= {r for e in s.escapes if e.action in ("start", "replan", "guard") for r in e.group}
            want[s.step] = {s.robots[r].position for r in robots}
        got = {r["step"]: {cell_of(c) for c in r["Boxes2D:centers"]} for r in rows(path, "/world/markers")}
        assert any(want.values())
        for t, cells in want.items():
            if cells or got.get(t):
                assert got[t] == cells, (scene, t)
        assert not got.get(res.end.steps)
    assert "AUV" in static_values(path, "/legend")["TextDocument:text"][0]


@pytest.mark.parametrize("detail", ["summary", "standard"])
def test_robot_labels_are_white_and_drawn_only_for_a_few_robots(tmp_path: Path, detail: str) -> None:
    """Up to 16 robots the ids are drawn in white at the robots' cells (a disc's own label takes its
    colour, unreadable on dark ones); the discs keep their labels for hover but do not draw them."""
    few = tmp_path / "few.rrd"
    kept: list[Event] = []
    record_run(tee(iter_run(load_scenario("paper/crowding-fig38"), "mrdstar"), kept),
               RerunRecorder(few, detail=detail))  # fmt: skip
    start = kept[0]
    assert isinstance(start, RunStart)
    labels = static_values(few, "/world/labels")
    assert labels["Points2D:labels"] == list(start.robot_ids) and labels["Points2D:show_labels"] == [True]
    assert labels["Points2D:colors"] == [0xFFFFFFFF]
    drawn = rows(few, "/world/labels", "Points2D:positions")
    positions = {r["step"]: [cell_of(c) for c in r["Points2D:positions"]] for r in drawn}
    assert positions[0] == list(start.starts)
    for ev in kept[1:-1]:
        assert isinstance(ev, StepRecord)
        assert positions[ev.step + 1] == [rs.next_position for rs in ev.robots]
    disc = "/world/robots/R1" if detail == "standard" else "/positions"
    assert static_values(few, disc)["Points2D:show_labels"] == [False]
    many = tmp_path / "many.rrd"
    record("deadlock/room-8x8-20", many, detail=detail)
    assert "/world/labels" not in entity_paths(many)
    if detail == "standard":  # no legends beyond 16 robots: colours per row, no static chunk per series
        assert static_values(many, "/metrics/R20/expansions") == {}
        assert "SeriesLines:colors" in rows(many, "/metrics/R20/expansions")[0]


def test_the_plots_y_axes_fit_the_per_step_replans(tmp_path: Path) -> None:
    """The plots start at step 1, but the viewer scaled them to include step 0's initial plan (a single
    "0" tick under one spike): their y axes run from 0 to a tenth above the largest value after step 0."""
    path = tmp_path / "demo.rrd"
    res = record("paper/demo", path)
    top = {"expansions": 0.0, "replan_us": 0.0}
    for rid in res.start.robot_ids:
        for metric in top:
            for r in rows(path, f"/metrics/{rid}/{metric}", "Scalars:scalars"):
                if r["step"] >= 1:
                    top[metric] = max(top[metric], r["Scalars:scalars"][0])
    reader = rr.chunk.RrdReader(path)
    (bp,) = reader.blueprints()
    ranges = {}
    names = {}
    for chunk in reader.stream(store=bp).to_chunks():
        d = chunk.to_record_batch().to_pydict()
        ent = str(chunk.entity_path)
        if "ViewBlueprint:display_name" in d:
            names[ent] = d["ViewBlueprint:display_name"][0][0]
        for k, v in d.items():
            if k.startswith("ScalarAxis") and k.endswith("range"):
                ranges[ent.rsplit("/", 1)[0]] = v[0][0]
    by_name = {names[e]: r for e, r in ranges.items() if e in names}
    assert by_name["Expansions per step"] == pytest.approx([0.0, 1.1 * top["expansions"]])
    assert by_name["Replan time (µs)"] == pytest.approx([0.0, max(1.0, 1.1 * top["replan_us"])])


def test_full_detail_layout_has_g_and_rhs_views(tmp_path: Path) -> None:
    path = tmp_path / "full.rrd"
    record("paper/demo", path, detail="full")
    reader = rr.chunk.RrdReader(path)
    (bp,) = reader.blueprints()
    names = set()
    for chunk in reader.stream(store=bp).to_chunks():
        d = chunk.to_record_batch().to_pydict()
        if "ViewBlueprint:class_identifier" in d:
            names.add((d["ViewBlueprint:display_name"][0][0], d["ViewBlueprint:class_identifier"][0][0]))
    assert {("g R1", "Tensor"), ("rhs R1", "Tensor"), ("Grid", "2D")} <= names


def test_robots_left_short_of_their_goals_are_marked_with_why_at_every_detail(tmp_path: Path) -> None:
    """A failed summary recording used to show robots sitting still with nothing saying why."""
    from mrd.scenario_files import load_scenario as load

    sc = replace(load("deadlock/door-1"), max_steps=30)
    kept: list[Event] = []
    path = tmp_path / "naive.rrd"
    record_run(tee(iter_run(sc, "naive"), kept), RerunRecorder(path, detail="summary"))
    end = kept[-1]
    assert isinstance(end, RunEnd) and not all(end.reached)
    (row,) = [r for r in rows(path, "/world/markers") if r["step"] == end.steps]
    left = [i for i, ok in enumerate(end.reached) if not ok]
    assert [cell_of(c) for c in row["Boxes2D:centers"]] == [end.final_positions[i] for i in left]
    start = kept[0]
    assert isinstance(start, RunStart)
    for i, label in zip(left, row["Boxes2D:labels"], strict=True):
        assert label.startswith(f"{start.robot_ids[i]} not at its goal (")  # with why it stood still


def test_trails_hold_each_robots_last_cells_and_windows_its_sensing_square(tmp_path: Path) -> None:
    path = tmp_path / "t.rrd"
    res = record("paper/demo", path)
    trajs, r = res.trajectories, res.start.sensing_radius
    trails = rows(path, "/world/trails", "LineStrips2D:strips")
    windows = rows(path, "/world/sensing", "Boxes2D:centers")
    assert [row["step"] for row in trails] == list(range(res.end.steps + 1))
    for row, win in zip(trails, rows(path, "/world/sensing", "Boxes2D:half_sizes"), strict=True):
        t = row["step"]
        for i, strip in enumerate(row["LineStrips2D:strips"]):
            assert [cell_of(c) for c in strip] == [tuple(c) for c in trajs[i][max(0, t - 5) : t + 1]]
        assert all(h == [r + 0.5, r + 0.5] for h in win["Boxes2D:half_sizes"])
    assert [[cell_of(c) for c in w["Boxes2D:centers"]] for w in windows] == [
        [tuple(trajs[i][w["step"]]) for i in range(len(trajs))] for w in windows
    ]
