"""Static figures of stored runs with matplotlib's Agg canvas (no display, no global pyplot state).

* ``trajectory_figure``: one run drawn like the paper's Figs. 43-54: obstacles black, hidden obstacles
  grey and hatched (darker when some robot discovered them during the run), start cells green, goal cells
  red, cells visited by two or more robots yellow, one coloured line per robot through the cell centres.
* ``metric_figure``: a metric across runs, e.g. success rate vs number of robots, one line per planner.

Figures have an exact pixel size (``size`` at ``dpi``; saved without tight bounding boxes) so that
callers and tests can rely on it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon, Rectangle
from matplotlib.ticker import MaxNLocator
from mrd.analysis import metrics as m
from mrd.analysis import names as n

from mrd import palette, tempfiles

DEFAULT_SIZE = (800, 800)
DEFAULT_DPI = 100
RUN_METRICS = (
    n.SUCCESS_RATE,
    n.MAKESPAN,
    n.SUM_OF_COSTS,
    n.SUM_OF_LENGTHS,
    n.STEPS_TAKEN,
    n.COLLISIONS,
    n.CONFLICTS,
    n.STALLS,
    n.LIVELOCKS,
    n.REVISITS,
)
ROBOT_METRICS = (n.LENGTH, n.DEVIATION, n.DEVIATION_VS_SOLO, n.WAITS, n.MOVES, n.REPLANS)
METRIC_CHOICES = RUN_METRICS + ROBOT_METRICS
START, GOAL, OVERLAP = "#2ca02c", "#d62728", (1.0, 0.92, 0.2)
LEGEND_ROBOTS = 12
"""A trajectory figure's legend lists this many robots; beyond, one entry says how many it omits."""


def _figure(size: tuple[int, int], dpi: int) -> Figure:
    w, h = size
    if w < 50 or h < 50:
        raise ValueError(f"figure size must be at least 50x50 pixels, got {w}x{h}")
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: str | os.PathLike[str]) -> None:
    """Write the figure at its own size and dpi (PNG, SVG, PDF... by extension), whole or not at all."""
    dest = Path(path)
    fmt = dest.suffix.lstrip(".").lower() or "png"
    with tempfiles.atomic_file(dest) as fh:
        fig.savefig(fh, dpi=fig.dpi, format=fmt)


def trajectory_figure(
    truth: npt.ArrayLike,
    trajectories: Sequence[npt.ArrayLike],
    goals: Sequence[tuple[int, int]],
    robot_ids: Sequence[str] | None = None,
    sensed: npt.ArrayLike | None = None,
    title: str = "",
    size: tuple[int, int] = DEFAULT_SIZE,
    dpi: int = DEFAULT_DPI,
) -> Figure:
    """A run's trajectories over its true map (``truth`` [y, x]: 0 free, 1 obstacle, 2 hidden obstacle)."""
    grid = np.asarray(truth, dtype=np.uint8)
    h, w = grid.shape
    trajs = [np.asarray(t, dtype=np.int64).reshape(-1, 2) for t in trajectories]
    ids = list(robot_ids) if robot_ids is not None else [f"R{i + 1}" for i in range(len(trajs))]
    seen = np.zeros_like(grid, dtype=bool) if sensed is None else np.asarray(sensed, dtype=bool)

    fig = _figure(size, dpi)
    ax = fig.add_axes((0.08, 0.16, 0.86, 0.76))
    side = max(1.0, max(w, h) / 45.0)  # marks at least ~1/45 of the map wide: visible on large maps
    cells = _draw_map(ax, grid, trajs, seen, side)
    _draw_ends(ax, trajs, goals, side)
    _draw_paths(ax, trajs, ids, w, h)

    if max(w, h) <= 64:
        ax.set_xticks(np.arange(0, w + 1), minor=True)
        ax.set_yticks(np.arange(0, h + 1), minor=True)
        ax.grid(which="minor", color="0.85", lw=0.4)
        ax.tick_params(which="minor", length=0)
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (column)")
    ax.set_ylabel("y (row)")
    if title:
        ax.set_title(title, fontsize=10)
    _trajectory_legend(ax, grid, *cells)
    return fig


def _draw_map(
    ax: Any, grid: npt.NDArray[np.uint8], trajs: list[npt.NDArray[np.int64]], seen: npt.NDArray[np.bool_],
    side: float,
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """The map (obstacles, hidden obstacles by whether they were sensed) and the overlap squares; returns
    the overlap, hidden-found and hidden-unseen masks."""
    h, w = grid.shape
    rgb = np.ones((h, w, 3))
    rgb[grid == 1] = 0.0
    hidden_found = (grid == 2) & seen
    hidden_unseen = (grid == 2) & ~seen
    rgb[hidden_found] = 0.55
    rgb[hidden_unseen] = 0.8

    # cells used by two or more robots (at any time): the paper's yellow overlap squares
    visits = np.zeros((h, w), dtype=np.int64)
    for t in trajs:
        cells = np.unique(t, axis=0)
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < w) & (cells[:, 1] >= 0) & (cells[:, 1] < h)
        cells = cells[inside]
        visits[cells[:, 1], cells[:, 0]] += 1
    overlap = (visits >= 2) & (grid == 0)
    rgb[overlap] = OVERLAP
    ax.imshow(rgb, extent=(0, w, h, 0), interpolation="nearest", zorder=0)
    if side > 1.0:
        ys, xs = np.nonzero(overlap)
        for x, y in list(zip(xs.tolist(), ys.tolist(), strict=True))[:5000]:
            ax.add_patch(
                Rectangle((x + 0.5 - side / 2, y + 0.5 - side / 2), side, side, color=OVERLAP, zorder=1)
            )

    for mask, hatch in ((hidden_found, "////"), (hidden_unseen, "..")):
        ys, xs = np.nonzero(mask)
        if 0 < len(xs) <= 20_000:
            for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
                ax.add_patch(
                    Rectangle((x, y), 1, 1, fill=False, hatch=hatch, edgecolor="0.3", lw=0, zorder=1)
                )
    return overlap, hidden_found, hidden_unseen


def _draw_ends(
    ax: Any, trajs: list[npt.NDArray[np.int64]], goals: Sequence[tuple[int, int]], side: float
) -> None:
    """Starts and goals; a cell that is one robot's start and another's goal is split diagonally (start
    lower left)."""
    starts = {(int(t[0, 0]), int(t[0, 1])) for t in trajs}
    ends = {(int(g[0]), int(g[1])) for g in goals}
    for cell in starts | ends:
        x0, y0 = cell[0] + 0.5 - side / 2, cell[1] + 0.5 - side / 2
        if cell in starts and cell in ends:
            ax.add_patch(Polygon([(x0, y0), (x0, y0 + side), (x0 + side, y0 + side)], color=START, zorder=2))
            ax.add_patch(Polygon([(x0, y0), (x0 + side, y0), (x0 + side, y0 + side)], color=GOAL, zorder=2))
        else:
            colour = START if cell in starts else GOAL
            ax.add_patch(Rectangle((x0, y0), side, side, color=colour, alpha=0.9, zorder=2))


def _draw_paths(ax: Any, trajs: list[npt.NDArray[np.int64]], ids: list[str], w: int, h: int) -> None:
    """Each robot's path in its colour, its start dot and (for at most 20 robots) its id."""
    lw = max(1.0, min(3.0, 300.0 / max(w, h)))
    for i, t in enumerate(trajs):
        c = palette.robot_hex(i)
        ax.plot(
            t[:, 0] + 0.5, t[:, 1] + 0.5, "-", color=c, lw=lw, zorder=3, label=ids[i], solid_capstyle="round"
        )
        ax.plot([t[0, 0] + 0.5], [t[0, 1] + 0.5], "o", color=c, ms=lw * 2.5, zorder=4, mec="white", mew=0.8)
        if len(trajs) <= 20:
            ax.annotate(
                ids[i],
                (t[0, 0] + 0.5, t[0, 1] + 0.5),
                xytext=(3, 3),
                textcoords="offset points",
                fontsize=8,
                color="black",
                zorder=5,
            )


def _trajectory_legend(
    ax: Any,
    grid: npt.NDArray[np.uint8],
    overlap: npt.NDArray[np.bool_],
    hidden_found: npt.NDArray[np.bool_],
    hidden_unseen: npt.NDArray[np.bool_],
) -> None:
    extra = [Patch(facecolor=START, label="start"), Patch(facecolor=GOAL, label="goal")]
    if overlap.any():
        extra.append(Patch(facecolor=OVERLAP, label="overlap"))
    if (grid == 1).any():
        extra.append(Patch(facecolor="black", label="obstacle"))
    if hidden_found.any():
        extra.append(Patch(facecolor="0.55", hatch="////", label="hidden, discovered"))
    if hidden_unseen.any():
        extra.append(Patch(facecolor="0.8", hatch="..", label="hidden, never seen"))
    lines, _ = ax.get_legend_handles_labels()
    handles: list[Any] = [*lines[:LEGEND_ROBOTS], *extra]
    if len(lines) > LEGEND_ROBOTS:  # say so: a legend that stops at R12 reads as a run of 12 robots
        omitted = len(lines) - LEGEND_ROBOTS
        handles.append(Line2D([], [], linestyle="none", label=f"+{omitted} more robots not listed"))
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.07),
        ncol=min(6, len(handles)),
        fontsize=7,
        frameon=False,
    )


def metric_figure(
    run_table: pd.DataFrame,
    robot_table: pd.DataFrame | None = None,
    metric: str = n.SUCCESS_RATE,
    size: tuple[int, int] = (900, 600),
    dpi: int = DEFAULT_DPI,
) -> Figure:
    """A metric across runs against the number of robots, one series per planner.

    Run metrics are averaged per (planner, robots) (success_rate = successes / runs); robot metrics are
    shown as box plots per (planner, robots).
    """
    if metric not in METRIC_CHOICES:
        raise ValueError(f"unknown metric {metric!r}; choose from {', '.join(METRIC_CHOICES)}")
    if run_table.empty:
        raise ValueError("no runs to plot")
    fig = _figure(size, dpi)
    ax = fig.add_axes((0.1, 0.12, 0.85, 0.78))
    planners = sorted(run_table[n.PLANNER].astype(str).unique())
    if metric in RUN_METRICS:
        _run_metric_series(ax, run_table, metric, planners)
    else:
        _robot_metric_boxes(ax, run_table, robot_table, metric, planners)
    if metric in RUN_METRICS:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("robots")
    else:
        ax.set_xlabel("planner / robots")
    ax.grid(alpha=0.3)
    band_note = (
        " (band: Wilson 95%)"
        if metric == n.SUCCESS_RATE
        else (" (band: IQR)" if metric in RUN_METRICS else "")
    )
    ax.set_title(f"{metric} vs number of robots ({len(run_table)} runs){band_note}", fontsize=11)
    if metric in RUN_METRICS:
        ax.legend(fontsize=8)
    return fig


def _run_metric_series(ax: Any, run_table: pd.DataFrame, metric: str, planners: list[str]) -> None:
    """A run metric's mean per (planner, robots), with its band (Wilson 95% for rates, else the IQR)."""
    t = run_table.copy()
    value = n.SUCCESS if metric == n.SUCCESS_RATE else metric
    if value not in t.columns:
        raise ValueError(f"the runs have no {metric!r} column")
    t[value] = pd.to_numeric(t[value].astype("Float64"), errors="coerce")
    for j, planner in enumerate(planners):
        grouped = t[t[n.PLANNER] == planner].groupby(n.ROBOTS)[value]
        g = grouped.mean().sort_index()
        counts = grouped.count().reindex(g.index)
        xs, colour = g.index.to_numpy(), palette.robot_hex(j)
        ax.plot(xs, g.to_numpy(dtype=float), "o-", color=colour, label=planner)
        if metric == n.SUCCESS_RATE:  # Wilson 95% interval of each rate
            sums = grouped.sum().reindex(g.index)
            band = [m.wilson(int(k), int(c)) for k, c in zip(sums, counts, strict=True)]
        else:  # interquartile range of the runs
            band = list(
                zip(
                    grouped.quantile(0.25).reindex(g.index),
                    grouped.quantile(0.75).reindex(g.index),
                    strict=True,
                )
            )
        lo, hi = (np.asarray(b, dtype=float) for b in zip(*band, strict=True))
        ax.fill_between(xs, lo, hi, color=colour, alpha=0.15, linewidth=0)
        for x, y, c in zip(xs, g.to_numpy(dtype=float), counts, strict=True):
            ax.annotate(
                f"n={int(c)}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7, color=colour
            )
    if metric == n.SUCCESS_RATE:
        ax.set_ylim(-0.03, 1.05)
    ax.set_ylabel(metric if metric == n.SUCCESS_RATE else f"mean {metric}")


def _robot_metric_boxes(
    ax: Any, run_table: pd.DataFrame, robot_table: pd.DataFrame | None, metric: str, planners: list[str]
) -> None:
    """A robot metric as box plots per (planner, robots)."""
    if robot_table is None or metric not in robot_table.columns:
        raise ValueError(f"{metric!r} needs the per-robot table")
    r = robot_table.merge(run_table[[n.RUN, n.PLANNER, n.ROBOTS]], on=n.RUN, how="left")
    groups = sorted(r.groupby([n.PLANNER, n.ROBOTS]).groups)
    data = [
        pd.to_numeric(r.loc[(r[n.PLANNER] == p) & (r[n.ROBOTS] == k), metric], errors="coerce")
        .dropna()
        .to_numpy(dtype=float)
        for p, k in groups
    ]
    positions = np.arange(1, len(groups) + 1)
    bp = ax.boxplot(data, positions=positions, widths=0.6, patch_artist=True)
    for patch, (p, _) in zip(bp["boxes"], groups, strict=True):
        patch.set_facecolor(palette.robot_hex(planners.index(str(p))))
        patch.set_alpha(0.6)
    ax.set_xticks(positions, [f"{p}\n{k}" for p, k in groups], fontsize=8)
    ax.set_ylabel(metric)
    ax.legend(
        handles=[Patch(facecolor=palette.robot_hex(j), alpha=0.6, label=p) for j, p in enumerate(planners)],
        fontsize=8,
    )
