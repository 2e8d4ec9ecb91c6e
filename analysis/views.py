"""Derived views of a steps table that every metric and detector starts from: the rows sorted by (run,
robot, step) and checked, with each row's goal beside it. Pure functions of DataFrames; a ``RunTables``
(``mrd.analysis.tables``) computes each view once and keeps it."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pandas as pd
from mrd.analysis import names as n


def require(df: pd.DataFrame, cols: list[str], what: str) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ValueError(f"{what} table lacks column(s) {', '.join(missing)}")


def group_starts(s: pd.DataFrame) -> npt.NDArray[np.bool_]:
    """True at the first row of every (run, robot) group of a sorted steps table."""
    run = s[n.RUN].to_numpy()
    robot = s[n.ROBOT].to_numpy()
    first = np.ones(len(s), dtype=bool)
    first[1:] = (run[1:] != run[:-1]) | (robot[1:] != robot[:-1])
    return first


def sorted_steps(steps: pd.DataFrame) -> pd.DataFrame:
    """Steps sorted by (run, robot, step), checked to run 0..T without gaps for every robot.

    The checks matter because every metric relies on row t+1 following row t of the same robot.
    """
    require(steps, [n.RUN, n.ROBOT, n.STEP, n.X, n.Y], "steps")
    s = steps.sort_values([n.RUN, n.ROBOT, n.STEP], kind="stable").reset_index(drop=True)
    if s.empty:
        return s
    first = group_starts(s)
    step = s[n.STEP].to_numpy(np.int64)
    expected = np.arange(len(s)) - np.repeat(
        np.flatnonzero(first), np.diff(np.r_[np.flatnonzero(first), len(s)])
    )
    if not np.array_equal(step, expected):
        bad = int(np.flatnonzero(step != expected)[0])
        raise ValueError(
            f"steps of run {s[n.RUN].iat[bad]!r} robot {s[n.ROBOT].iat[bad]} do not run 0..T without gaps "
            f"(found step {step[bad]} where {expected[bad]} was expected)"
        )
    return s


def with_goals(s: pd.DataFrame, robots: pd.DataFrame) -> pd.DataFrame:
    """A sorted steps table with each row's goal_x, goal_y from the robots table: the left merge on
    (run, robot), done as one lookup per robot (the rows of a robot are contiguous) instead of per row."""
    require(robots, [n.RUN, n.ROBOT, n.GOAL_X, n.GOAL_Y], "robots")
    goals = robots[[n.RUN, n.ROBOT, n.GOAL_X, n.GOAL_Y]]
    if s.empty or goals.duplicated([n.RUN, n.ROBOT]).any():  # the merge raises the MergeError for these
        out = s.merge(goals, on=[n.RUN, n.ROBOT], how="left", validate="many_to_one", sort=False)
    else:
        first = group_starts(s)
        starts = np.flatnonzero(first)
        keys = pd.MultiIndex.from_arrays([goals[n.RUN], goals[n.ROBOT]])
        wanted = pd.MultiIndex.from_arrays([s[n.RUN].to_numpy()[starts], s[n.ROBOT].to_numpy()[starts]])
        found = keys.get_indexer(wanted)
        if (found < 0).any():
            i = int(starts[np.flatnonzero(found < 0)[0]])
            run, robot = s[n.RUN].iat[i], s[n.ROBOT].iat[i]
            raise ValueError(f"no goal for run {run!r} robot {robot} in the robots table")
        rows = np.repeat(found, np.diff(np.r_[starts, len(s)]))
        out = s.assign(**{c: goals[c].to_numpy()[rows] for c in (n.GOAL_X, n.GOAL_Y)})
    if out[n.GOAL_X].isna().any():
        row = out[out[n.GOAL_X].isna()].iloc[0]
        raise ValueError(f"no goal for run {row[n.RUN]!r} robot {row[n.ROBOT]} in the robots table")
    return out


def steps_with_goals(steps: pd.DataFrame, robots: pd.DataFrame) -> pd.DataFrame:
    """``sorted_steps`` with each row's goal_x, goal_y."""
    return with_goals(sorted_steps(steps), robots)
