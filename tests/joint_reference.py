"""The joint planner's graph and distance tables as they were built before they were vectorised and
made lazy (issue 24): the references ``mrd.lacam.JointGraph`` and ``mrd.joint_bfs.DistTable`` must match.

``reference_neighbours`` is the old ``JointGraph.build`` (per-cell neighbour tuples from
``MoveModel.neighbours(walls | occupied, walls)``); ``reference_distances`` the eager breadth-first table
from the goal over those tuples, in plain Python.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from mrd.moves import MoveModel

UNREACHABLE = 1 << 40


def reference_neighbours(
    walls: np.ndarray, occupied: np.ndarray, model: MoveModel
) -> tuple[tuple[int, ...], ...]:
    return model.neighbours(walls | occupied, walls)


def reference_open(walls: np.ndarray, occupied: np.ndarray) -> tuple[bool, ...]:
    return tuple((~(walls | occupied)).ravel().tolist())


def reference_distances(
    goal: int, neighbours: tuple[tuple[int, ...], ...], open_cells: tuple[bool, ...]
) -> list[int]:
    dist = [UNREACHABLE] * len(neighbours)
    if not open_cells[goal]:
        return dist
    dist[goal] = 0
    queue = deque([goal])
    while queue:
        s = queue.popleft()
        for t in neighbours[s]:
            if dist[t] == UNREACHABLE:
                dist[t] = dist[s] + 1
                queue.append(t)
    return dist
