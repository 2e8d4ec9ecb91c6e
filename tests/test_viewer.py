"""The recordings as the real Rerun viewer draws them (headless, software Vulkan; tools/viewer_screenshot.py).

Asserted on the pictures: the map is drawn (obstacle cells dark, the map's extent found from its free
cells), and at the start, the middle and the end of a run every robot's own colour is present on its
cell, for the demo and for a 50-robot run; at standard detail, at a step with AUVs (shot too if none of
those has any), each free cell that is one robot's AUV is filled translucently in that robot's colour.
Selecting one robot (the link a click in the viewer makes) outlines that robot and changes nothing else
in the picture. Without a Vulkan driver the tests skip,
except under CI, where .ci/run installs Mesa's and a missing driver is a failure.
"""

from __future__ import annotations

import glob
import os
import random
from pathlib import Path

import numpy as np
import pytest
from mrd.recorders import RerunRecorder, record_run
from mrd.recorders.rerun_recorder import entity_names

from mrd import palette
from mrd.scenario import Scenario
from mrd.scenario_files import load_scenario, read_scenario
from mrd.simulate import RunResult, run
from tools.viewer_screenshot import render

HAS_VULKAN = bool(glob.glob("/usr/share/vulkan/icd.d/*.json") or glob.glob("/etc/vulkan/icd.d/*.json"))
needs_viewer = pytest.mark.skipif(
    not HAS_VULKAN and not os.environ.get("CI"),
    reason="needs a Vulkan driver (apt-get install mesa-vulkan-drivers)",
)
FREE_RGB = np.array([235, 235, 235])
OBSTACLE_RGB = np.array([40, 40, 40])


def _image(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"), dtype=np.int64)


def _map_frame(img: np.ndarray, width: int, height: int) -> tuple[float, float, float]:
    """(x0, y0, pixels per cell) of the map in the picture, from the extent of its free-cell colour."""
    free = np.all(np.abs(img - FREE_RGB) <= 6, axis=2)
    ys, xs = np.nonzero(free)
    assert len(xs) > 100, "no map drawn"
    x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
    scale = min((x1 - x0) / width, (y1 - y0) / height)
    return float(x0), float(y0), float(scale)


def _has_colour_at(img: np.ndarray, frame: tuple[float, float, float], cell: tuple[int, int],
                   rgb: tuple[int, int, int]) -> bool:  # fmt: skip
    """The robot's disc (radius 0.35 cells) is drawn on the cell: most of a small window inside it, above
    its label, has the robot's colour. A path line of that colour through the cell covers far less."""
    x0, y0, s = frame
    cx, cy = x0 + (cell[0] + 0.5) * s, y0 + (cell[1] + 0.4) * s
    r = max(2, int(0.15 * s))
    patch = img[int(cy) - r : int(cy) + r + 1, int(cx) - r : int(cx) + r + 1]
    # the viewer shades the discs: accept the robot's colour up to a moderate distance
    close = np.abs(patch - np.array(rgb)).sum(axis=2) <= 90
    return bool(close.mean() >= 0.4)


def _check_selection(plain: np.ndarray, selected: np.ndarray, frame: tuple[float, float, float],
                     cell: tuple[int, int]) -> None:  # fmt: skip
    """The selection outline is drawn, and only around the selected robot (disc and heading arrow)."""
    changed = np.abs(plain - selected).sum(axis=2) > 30
    ys, xs = np.nonzero(changed)
    assert len(xs) >= 20, f"selecting the robot changed {len(xs)} pixels: no highlight drawn"
    x0, y0, s = frame
    cx, cy = x0 + (cell[0] + 0.5) * s, y0 + (cell[1] + 0.5) * s
    near = np.maximum(np.abs(xs - cx), np.abs(ys - cy)) <= 1.0 * s
    assert near.mean() >= 0.95, f"{(~near).sum()} of {len(xs)} changed pixels are away from the robot"


def _fill_cells(res: RunResult, t: int) -> list[tuple[tuple[int, int], int]]:
    """(cell, robot) of step ``t``'s free cells that are an AUV of that robot alone and hold no robot."""
    owners: dict[tuple[int, int], set[int]] = {}
    for s in res.steps:
        if s.step == t:
            for rs in s.robots:
                for a in rs.auvs:
                    owners.setdefault(a.cell, set()).add(rs.robot)
            occupied = {rs.position for rs in s.robots}
            return [(c, min(r)) for c, r in sorted(owners.items())
                    if len(r) == 1 and c not in occupied and res.start.truth[c[1], c[0]] == 0]  # fmt: skip
    return []


def _check_fill(img: np.ndarray, frame: tuple[float, float, float], cells: list[tuple[tuple[int, int], int]],
                t: int) -> None:  # fmt: skip
    """Each cell is filled translucently in its robot's colour: the middle of the cell (its median
    colour: path lines, labels and goal dots cover less than half) lies between the free colour and the
    robot's, channel by channel, and at least a quarter of the way from the free colour to the robot's."""
    x0, y0, s = frame
    filled = []
    for (x, y), robot in cells:
        rows_, cols_ = (slice(int(o + (v + 0.2) * s), int(o + (v + 0.8) * s)) for o, v in ((y0, y), (x0, x)))
        px = np.median(img[rows_, cols_].reshape(-1, 3), axis=0)
        rgb = np.array(palette.robot_rgb(robot))
        between = np.all((px >= np.minimum(FREE_RGB, rgb) - 12) & (px <= np.maximum(FREE_RGB, rgb) + 12))
        filled.append(bool(between and np.abs(px - FREE_RGB).sum() >= 0.25 * np.abs(rgb - FREE_RGB).sum()))
    missed = len(filled) - sum(filled)
    assert missed <= 0.2 * len(filled), f"step {t}: {missed} of {len(filled)} AUV cells not filled"


def _check_run(tmp_path: Path, res: RunResult, rrd: Path, select: int | None) -> None:
    """``select``: the index of a robot to select, or None (summary recordings have no per-robot
    entities: one points batch draws every robot, so a single robot cannot be selected there). Standard
    recordings (``select`` given) fill the AUVs: a step with some is shot too."""
    truth = res.start.truth
    h, w = truth.shape
    T = res.end.steps
    steps = [0, T // 2, T]
    with_auvs = [s.step for s in res.steps if _fill_cells(res, s.step)] if select is not None else []
    if with_auvs and not any(_fill_cells(res, t) for t in steps):
        steps.insert(1, with_auvs[0])
    name = entity_names(res.start.robot_ids)[select] if select is not None else None
    shots = render(rrd, steps, tmp_path / "shots", select=name)
    plain, selected_shots = shots[: len(steps)], shots[len(steps) :] or [None] * len(steps)
    positions = {0: list(res.start.starts)}
    for s in res.steps:
        positions[s.step + 1] = [rs.next_position for rs in s.robots]
    for t, shot, selected in zip(steps, plain, selected_shots, strict=True):
        img = _image(shot)
        frame = _map_frame(img, w, h)
        obstacles = list(zip(*np.nonzero(truth == 1), strict=True))
        if obstacles:
            oy, ox = obstacles[len(obstacles) // 2]
            x0, y0, s = frame
            px = img[int(y0 + (oy + 0.5) * s), int(x0 + (ox + 0.5) * s)]
            assert np.abs(px - OBSTACLE_RGB).sum() <= 60 or any(
                tuple(p) == (int(ox), int(oy)) for p in positions[t]
            ), (t, px)
        missing = [
            res.start.robot_ids[i]
            for i, cell in enumerate(positions[t])
            if not _has_colour_at(img, frame, cell, palette.robot_rgb(i))
        ]
        assert not missing, f"step {t}: robots not drawn in their colour at their cell: {missing} ({shot})"
        if select is not None:
            _check_fill(img, frame, _fill_cells(res, t), t)
        if select is not None:
            assert selected is not None and selected.name.endswith(f"-{name}.png")
            _check_selection(img, _image(selected), frame, positions[t][select])


@needs_viewer
@pytest.mark.parametrize("detail", ["standard", "summary"])  # one entity per robot / the positions batch
def test_the_demo_as_the_viewer_draws_it(tmp_path: Path, detail: str) -> None:
    sc = load_scenario("paper/demo")
    rrd = tmp_path / "demo.rrd"
    _check_run(tmp_path, _record(sc, rrd, detail), rrd, select=0 if detail == "standard" else None)


@needs_viewer
def test_fifty_robots_are_each_drawn_in_their_own_colour(tmp_path: Path) -> None:
    rng = random.Random(7)
    size = 16
    cells = [(x, y) for y in range(size) for x in range(size) if not (x % 5 == 2 and y % 5 == 2)]
    starts, goals = rng.sample(cells, 50), rng.sample(cells, 50)
    rows = ["".join("@" if (x % 5 == 2 and y % 5 == 2) else "." for x in range(size)) for y in range(size)]
    robots = "\n".join(
        f'[[robots]]\nid = "R{i + 1}"\nstart = [{s[0]}, {s[1]}]\ngoal = [{g[0]}, {g[1]}]\n'
        for i, (s, g) in enumerate(zip(starts, goals, strict=True))
    )
    toml = tmp_path / "fifty.toml"
    toml.write_text(f'name = "fifty"\nmax_steps = 80\n[map]\nrows = {rows!r}\n'.replace("'", '"') + robots)
    sc = read_scenario(toml)
    rrd = tmp_path / "fifty.rrd"
    _check_run(tmp_path, _record(sc, rrd), rrd, select=6)


def _record(sc: Scenario, rrd: Path, detail: str = "standard") -> RunResult:
    """One run, recorded: the picture is checked against the very events that were recorded."""
    res = run(sc, "mrdstar")
    record_run(iter([res.start, *res.steps, res.end]), RerunRecorder(rrd, detail=detail))
    return res


@needs_viewer
def test_the_headless_viewer_listens_on_loopback_only_and_dies_with_its_parent(tmp_path: Path) -> None:
    """A killed test run (a CI timeout) used to leave its headless viewer serving on 0.0.0.0 for good.
    A child process opens the tool's viewer and says where it is; it is then SIGKILLed, and the viewer
    must go too (the death signal; no cleanup code runs in a SIGKILLed process)."""
    import signal
    import subprocess
    import sys
    import time

    from tools.viewer_screenshot import listening_sockets, listens_on

    repo = Path(__file__).resolve().parents[1]
    code = (
        "import os, sys, time\n"
        "from tools.viewer_screenshot import free_loopback_port, headless_viewer\n"
        "port = free_loopback_port()\n"
        "with headless_viewer(port):\n"
        "    kids = open(f'/proc/{os.getpid()}/task/{os.getpid()}/children').read().split()\n"
        "    print(port, *kids, flush=True)\n"
        "    time.sleep(3600)\n"
    )
    child = subprocess.Popen([sys.executable, "-c", code], cwd=repo, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        line = child.stdout.readline()  # readiness: the child prints once its viewer listens
        port, *kids = (int(v) for v in line.split())
        viewer = next(k for k in kids if listens_on(k, port))
        listening = listening_sockets(viewer)
        assert listening and all(a.startswith("127.") for a, _ in listening), listening
        child.send_signal(signal.SIGKILL)
        child.wait()
        deadline = time.monotonic() + 60  # a generous backstop; it normally goes at once
        while Path(f"/proc/{viewer}").exists() and _state(viewer) != "Z" and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not Path(f"/proc/{viewer}").exists() or _state(viewer) == "Z", "the viewer outlived its parent"
    finally:
        child.kill()
        child.wait()


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "gone"
