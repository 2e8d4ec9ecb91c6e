"""A run's trajectories as an animation (``mrd plot RUN.rrd --animate run.gif``): the trajectory figure of
``mrd.analysis.plot`` with its paths faded, and the robots drawn at their cells, one frame per step
``0..T`` (``T + 1`` frames: the starts, then the cells after each step). GIF through matplotlib's
``PillowWriter`` (Pillow is a matplotlib dependency); MP4 through its ``FFMpegWriter`` when an ``ffmpeg``
binary is on the PATH, else a ``ValueError`` naming what is missing."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib import animation
from matplotlib.figure import Figure

from mrd import palette, tempfiles

from .plot import DEFAULT_DPI, DEFAULT_SIZE, trajectory_figure

ANIMATION_FORMATS = (".gif", ".mp4")
DEFAULT_FPS = 4
"""Frames (steps) per second: the viewer's playback speed."""
PATH_ALPHA = 0.3
"""The whole paths stay drawn, faded, under the moving robots."""


def animation_figure(
    truth: npt.ArrayLike,
    trajectories: Sequence[npt.ArrayLike],
    goals: Sequence[tuple[int, int]],
    robot_ids: Sequence[str] | None = None,
    sensed: npt.ArrayLike | None = None,
    title: str = "",
    size: tuple[int, int] = DEFAULT_SIZE,
    dpi: int = DEFAULT_DPI,
) -> tuple[Figure, animation.FuncAnimation]:
    """The figure and its animation: frame ``k`` shows every robot at its cell after step ``k`` (a robot
    whose trajectory is shorter stays at its last cell)."""
    fig = trajectory_figure(truth, trajectories, goals, robot_ids, sensed, title, size, dpi)
    ax = fig.axes[0]
    for line in ax.lines:
        line.set_alpha(PATH_ALPHA)
    trajs = [np.asarray(t, dtype=np.int64).reshape(-1, 2) for t in trajectories]
    frames = max((len(t) for t in trajs), default=1)
    colours = [palette.robot_hex(i) for i in range(len(trajs))]
    h, w = np.asarray(truth).shape
    size_pt = max(9.0, min(120.0, (0.8 * ax.bbox.width / max(w, h)) ** 2))
    dots = ax.scatter([], [], s=size_pt, c=[], edgecolors="white", linewidths=0.8, zorder=6)
    label = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=9, zorder=7,
                    bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})  # fmt: skip

    def at(k: int) -> npt.NDArray[np.float64]:
        cells = [t[min(k, len(t) - 1)] for t in trajs if len(t)]
        return np.asarray(cells, dtype=np.float64).reshape(-1, 2) + 0.5

    def draw(k: int) -> tuple[Any, ...]:
        dots.set_offsets(at(k))
        dots.set_facecolor(colours)
        label.set_text(f"step {k} / {frames - 1}")
        return dots, label

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False, repeat=False)
    return fig, anim


def writer_for(path: str | os.PathLike[str], fps: int = DEFAULT_FPS) -> animation.AbstractMovieWriter:
    """The writer of ``path``'s format (``.gif``: ``PillowWriter``; ``.mp4``: ``FFMpegWriter``); a
    ``ValueError`` naming what is missing, before anything is drawn."""
    dest = Path(path)
    suffix = dest.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        raise ValueError(f"{dest}: an animation is written as {' or '.join(ANIMATION_FORMATS)}, not "
                         f"{suffix or 'a file without a suffix'}")  # fmt: skip
    if suffix == ".gif":
        return animation.PillowWriter(fps=fps)
    if animation.writers.is_available("ffmpeg"):
        return animation.FFMpegWriter(fps=fps)
    raise ValueError(f"{dest}: an .mp4 needs an ffmpeg binary on the PATH (matplotlib's FFMpegWriter), "
                     "and none was found; install ffmpeg or write a .gif")  # fmt: skip


def save_animation(
    anim: animation.FuncAnimation, path: str | os.PathLike[str], writer: animation.AbstractMovieWriter
) -> None:
    """Write the animation to ``path`` with ``writer`` (``writer_for(path)``), whole or not at all."""
    dest = Path(path)
    with tempfile.TemporaryDirectory(prefix="mrd-animation-") as tmp:
        made = Path(tmp) / f"animation{dest.suffix.lower()}"
        anim.save(made, writer=writer)
        with tempfiles.atomic_file(dest) as fh:
            fh.write(made.read_bytes())
