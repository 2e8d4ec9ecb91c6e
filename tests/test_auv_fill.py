"""The filled AUVs, ``/world/auv_fill`` (docs/recording-schema.md; issue 21: the legend says filled):

* the image of one step's AUVs, hand-computed (one robot's cell, a cell of several robots, a robot's cell
  listed twice; uint16 class ids beyond 254 robots);
* read back from the files (``rr.chunk``, tests/test_recording.py's helpers): at every step the image in
  force is the one made of the robots' own ``/robots/<id>/auv`` cells read back, rows only where it
  changes; its classes are the palette's colours; the map stays opaque beside it; none at summary detail.
The fast writer agreeing with the plain per-step writer is in tests/test_viewer_entities.py, the fill as
the viewer draws it in tests/test_viewer.py.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mrd.recorders import RerunRecorder, record_run
from mrd.recorders.channels_fill import fill_image
from mrd.recorders.rerun_recorder import entity_names

from mrd import palette
from mrd.scenario_files import load_scenario
from mrd.simulate import RunResult, run
from tests.test_recording import entity_paths, rows, static_values

CASES = ("paper/demo", "deadlock/door-2", "deadlock/room-8x8-20")


def test_the_image_of_one_steps_auvs() -> None:
    robots = np.array([0, 0, 1, 1, 2, 2])
    xs, ys = np.array([0, 1, 1, 2, 3, 3]), np.array([0, 0, 0, 2, 1, 1])
    image = fill_image(4, 3, 3, robots, xs, ys)
    assert image.dtype == np.uint8
    # (1, 0) is an AUV of robots 0 and 1: class N + 1 = 4; robot 2's cell listed twice is still its own
    assert image.tolist() == [[1, 4, 0, 0], [0, 0, 0, 3], [0, 0, 2, 0]]
    wide = fill_image(2, 1, 300, np.array([299, 5, 7]), np.array([0, 1, 1]), np.array([0, 0, 0]))
    assert wide.dtype == np.uint16 and wide.tolist() == [[300, 301]]
    assert not fill_image(2, 2, 3, *(np.zeros(0, np.int64),) * 3).any()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Path, RunResult]]:
    d = tmp_path_factory.mktemp("fill")
    out = []
    for k, name in enumerate(CASES):
        res = run(load_scenario(name), "mrdstar")
        rrd = d / f"{k}.rrd"
        record_run(iter([res.start, *res.steps, res.end]), RerunRecorder(rrd, "standard", flush_every=5))
        out.append((rrd, res))
    return out


def _auv_images(rrd: Path, res: RunResult) -> dict[int, np.ndarray]:
    """Step -> the class image made of every robot's ``/robots/<id>/auv`` cells, as read back."""
    h, w = res.start.truth.shape
    n = len(res.start.robot_ids)
    owners: dict[int, dict[tuple[int, int], set[int]]] = {t: {} for t in range(res.end.steps + 1)}
    for i, name in enumerate(entity_names(res.start.robot_ids)):
        for r in rows(rrd, f"/robots/{name}/auv"):
            for x, y in zip(r.get("x") or [], r.get("y") or [], strict=True):
                owners[r["step"]].setdefault((x, y), set()).add(i)
    images = {}
    for t, cells in owners.items():
        image = np.zeros((h, w), np.int64)
        for (x, y), robots in cells.items():
            image[y, x] = min(robots) + 1 if len(robots) == 1 else n + 1
        images[t] = image
    return images


@pytest.mark.parametrize("case", range(len(CASES)), ids=CASES)
def test_the_fill_in_force_is_the_robots_auvs(recorded: list[tuple[Path, RunResult]], case: int) -> None:
    rrd, res = recorded[case]
    h, w = res.start.truth.shape
    fill = {r["step"]: np.asarray(r["SegmentationImage:buffer"][0], np.int64).reshape(h, w)
            for r in rows(rrd, "/world/auv_fill")}  # fmt: skip
    assert fill, "no AUV was filled"
    shown = np.zeros((h, w), np.int64)  # before the first row: no AUVs
    for t, want in sorted(_auv_images(rrd, res).items()):
        if t in fill:
            assert not np.array_equal(fill[t], shown), f"step {t}: a row without a change"
            shown = fill[t]
        assert np.array_equal(shown, want), f"step {t}"
    assert not shown.any()  # step T: no AUVs


def test_the_fills_classes_are_the_robots_colours(recorded: list[tuple[Path, RunResult]]) -> None:
    rrd, res = recorded[2]
    h, w = res.start.truth.shape
    n = len(res.start.robot_ids)
    static = static_values(rrd, "/world/auv_fill")
    fmt = static["SegmentationImage:format"][0]
    assert (fmt["width"], fmt["height"]) == (w, h)
    assert 0.3 <= static["SegmentationImage:opacity"][0] < 1.0
    classes: dict[int, dict[str, Any]] = {
        c["class_id"]: c["class_description"]["info"] for c in static["AnnotationContext:context"][0]
    }
    assert sorted(classes) == list(range(n + 2))
    for i, rid in enumerate(res.start.robot_ids):
        r, g, b = palette.robot_rgb(i)
        assert classes[i + 1]["color"] == (r << 24) | (g << 16) | (b << 8) | 255
        assert classes[i + 1]["label"] == f"AUV of {rid}"
    assert classes[0]["color"] & 0xFF == 0  # no AUV: transparent
    assert "several" in classes[n + 1]["label"]
    # Rerun draws an image at opacity 0.5 beside another one by default: the map keeps 1
    assert static_values(rrd, "/world/map")["SegmentationImage:opacity"] == [1.0]


def test_no_fill_at_summary_detail(tmp_path: Path) -> None:
    res = run(load_scenario("paper/demo"), "mrdstar")
    rrd = tmp_path / "summary.rrd"
    record_run(iter([res.start, *res.steps, res.end]), RerunRecorder(rrd, "summary"))
    assert "/world/auv_fill" not in entity_paths(rrd)
