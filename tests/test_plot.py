"""Plots: exact pixel sizes, and the colours the paper's figures use where the cells are."""

from __future__ import annotations

import shutil
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from mrd.analysis import plot as pl
from mrd.recorders.base import record_run
from mrd.recorders.rerun_recorder import RerunRecorder
from typer.testing import CliRunner

from mrd.cli import _register, app
from mrd.scenario_files import load_scenario
from mrd.simulate import iter_run

runner = CliRunner()
_register()


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("plot-runs")
    for name, planner in (
        ("paper/demo", "mrdstar"),
        ("paper/cst1-ne", "mrdstar"),
        ("paper/cst1-ne", "naive"),
    ):
        record_run(iter_run(load_scenario(name), planner), RerunRecorder(root / f"{name[6:]}-{planner}.rrd"))
    return root


def test_run_plot_has_the_default_pixel_size(runs: Path, tmp_path: Path) -> None:
    out = tmp_path / "run.png"
    r = runner.invoke(app, ["plot", str(runs / "demo-mrdstar.rrd"), "-o", str(out)])
    assert r.exit_code == 0, r.stderr
    assert mpimg.imread(out).shape[:2] == (800, 800)


def test_run_plot_size_option(runs: Path, tmp_path: Path) -> None:
    out = tmp_path / "run.png"
    r = runner.invoke(app, ["plot", str(runs / "demo-mrdstar.rrd"), "-o", str(out), "--size", "640x480"])
    assert r.exit_code == 0, r.stderr
    assert mpimg.imread(out).shape[:2] == (480, 640)


def test_metric_plot_of_a_directory(runs: Path, tmp_path: Path) -> None:
    out = tmp_path / "m.png"
    r = runner.invoke(app, ["plot", str(runs), "--metric", "success_rate", "-o", str(out)])
    assert r.exit_code == 0, r.stderr
    assert mpimg.imread(out).shape[:2] == (600, 900)
    out2 = tmp_path / "d.png"
    r = runner.invoke(app, ["plot", str(runs), "--metric", "deviation", "-o", str(out2), "--size", "500x400"])
    assert r.exit_code == 0, r.stderr
    assert mpimg.imread(out2).shape[:2] == (400, 500)


def test_plot_errors_are_one_line(runs: Path, tmp_path: Path) -> None:
    r = runner.invoke(app, ["plot", str(runs), "--metric", "nonsense", "-o", str(tmp_path / "x.png")])
    assert r.exit_code == 2 and r.stderr.startswith("error: unknown metric")
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"not an rrd")
    r = runner.invoke(app, ["plot", str(bad), "-o", str(tmp_path / "x.png")])
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and str(bad) in r.stderr
    shutil.rmtree(tmp_path)


def test_cells_have_the_paper_colours(tmp_path: Path) -> None:
    # 8 x 6 map: obstacle (2,1), hidden obstacle (5,4) that was discovered. R1 (0,0) -> (3,3) -> goal (7,3),
    # R2 (3,5) -> (3,3) -> goal (3,0): both use (3,3), the overlap cell.
    truth = np.zeros((6, 8), dtype=np.uint8)
    truth[1, 2] = 1
    truth[4, 5] = 2
    sensed = truth == 2
    r1 = [(0, 0), (1, 1), (2, 2), (3, 3), (4, 3), (5, 3), (6, 3), (7, 3)]
    r2 = [(3, 5), (3, 4), (3, 3), (3, 2), (3, 1), (3, 0), (3, 0), (3, 0)]
    fig = pl.trajectory_figure(truth, [r1, r2], [(7, 3), (3, 0)], ["R1", "R2"], sensed, size=(600, 500))
    out = tmp_path / "cells.png"
    pl.save(fig, out)
    img = mpimg.imread(out)[:, :, :3]
    assert img.shape[:2] == (500, 600)
    ax = fig.axes[0]

    def colour(x: float, y: float) -> np.ndarray:
        px, py = ax.transData.transform((x, y))
        row, col = round(img.shape[0] - py), round(px)
        return img[row - 1 : row + 2, col - 1 : col + 2].reshape(-1, 3).mean(axis=0)

    def near(c: np.ndarray, rgb: tuple[float, float, float], tol: float = 0.12) -> bool:
        return bool(np.all(np.abs(c - np.asarray(rgb)) < tol))

    assert near(colour(2.5, 1.5), (0, 0, 0))  # known obstacle: black
    assert near(colour(1.5, 4.5), (1, 1, 1))  # free, untouched: white
    g = colour(0.15, 0.15)  # R1's start (off the line): green
    assert g[1] > 0.5 and g[0] < 0.35 and g[2] < 0.35
    red = colour(7.85, 3.85)  # R1's goal: red
    assert red[0] > 0.7 and red[1] < 0.35 and red[2] < 0.35
    y = colour(3.15, 3.85)  # the shared cell: yellow
    assert y[0] > 0.85 and y[1] > 0.8 and y[2] < 0.4
    hidden = np.mean([colour(5.2 + 0.15 * i, 4.2 + 0.15 * j) for i in range(5) for j in range(5)], axis=0)
    assert 0.3 < hidden.mean() < 0.7 and np.ptp(hidden) < 0.1  # discovered hidden obstacle: grey (hatched)


def test_the_trajectory_legend_says_how_many_robots_it_omits() -> None:
    truth = np.zeros((10, 10), dtype=np.uint8)
    trajs = [[(i % 10, i // 10), (i % 10, i // 10)] for i in range(30)]
    goals = [(i % 10, i // 10) for i in range(30)]
    fig = pl.trajectory_figure(truth, trajs, goals)
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert [t for t in texts if t.startswith("R")] == [f"R{i + 1}" for i in range(12)]
    assert "+18 more robots not listed" in texts
    few = pl.trajectory_figure(truth, trajs[:5], goals[:5])
    assert not [t.get_text() for t in few.axes[0].get_legend().get_texts() if "more" in t.get_text()]


def test_animate_writes_a_gif_with_a_frame_per_step(runs: Path, tmp_path: Path) -> None:
    from mrd.analysis.load import load_run
    from PIL import Image

    rrd = runs / "demo-mrdstar.rrd"
    out = tmp_path / "run.gif"
    r = runner.invoke(app, ["plot", str(rrd), "--animate", str(out), "--size", "300x300"])
    assert r.exit_code == 0, r.stderr
    steps = int(load_run(rrd).info["steps"])
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.size == (300, 300)
        assert gif.n_frames == steps + 1  # the starts, then the cells after each step
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"), dtype=np.int64)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"), dtype=np.int64)
    assert (np.abs(first - last).sum(axis=2) > 60).sum() > 50  # the robots moved


def test_animation_errors_are_one_line(runs: Path, tmp_path: Path) -> None:
    import matplotlib.animation as animation

    rrd = str(runs / "demo-mrdstar.rrd")
    r = runner.invoke(app, ["plot", rrd, "-o", str(tmp_path / "x.gif")])
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and "--animate" in r.stderr
    r = runner.invoke(app, ["plot", rrd, "--animate", str(tmp_path / "x.webm")])
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and ".gif" in r.stderr
    r = runner.invoke(app, ["plot", str(runs), "--animate", str(tmp_path / "x.gif")])
    assert r.exit_code == 2 and r.stderr.startswith("error: --animate draws one run")
    r = runner.invoke(app, ["plot", rrd])
    assert r.exit_code == 2 and r.stderr.startswith("error: ")
    mp4 = tmp_path / "x.mp4"
    r = runner.invoke(app, ["plot", rrd, "--animate", str(mp4), "--size", "200x200"])
    if animation.writers.is_available("ffmpeg"):
        assert r.exit_code == 0 and mp4.stat().st_size > 0, r.stderr
    else:
        assert r.exit_code == 2 and r.stderr.count("\n") == 1 and "ffmpeg" in r.stderr, r.stderr
        assert r.stderr.startswith("error: ") and not mp4.exists()
    assert {p.name for p in tmp_path.iterdir()} <= {"x.mp4"}  # nothing half-written
