"""A test-only planner for the driver-death test (``plugins = ["tests.search_plugins"]``): ``test-search`` is
the naive planner, except that at step 0 it runs the compiled D* Lite search over and over, for ever: a
flood of an N x N open grid (``MRD_TEST_SEARCH_SIZE``, default 700) towards a start walled in, so each
search expands every cell. Nearly all its time is spent inside the numba kernel. When ``MRD_TEST_RUN_LOG``
names a file it appends ``searching<TAB>PID`` there before the first search.

``test-probe`` is the naive planner that, when it is made (before its run's first step), appends to
``MRD_TEST_RUN_LOG`` ``probe<TAB>PID<TAB>`` and how many compiled signatures the kernel's entry points
have in this process: 0 in a worker that was not warmed up before the run."""

from __future__ import annotations

import os

import numpy as np

from mrd.dstar_fast import FastDStarLite, KernelBackend
from mrd.events import StepRecord
from mrd.naive import NaivePlanner
from mrd.planner_base import GridPlanner
from mrd.scenario import Scenario
from mrd.simulate import PLANNERS


def endless_search() -> None:
    n = int(os.environ.get("MRD_TEST_SEARCH_SIZE", "700"))
    grid = np.zeros((n, n), dtype=bool)
    grid[0:3, 0:3] = True
    grid[1, 1] = False  # the start, walled in: the search from the goal floods the whole grid
    search = FastDStarLite(grid, (1, 1), (n - 1, n - 1))
    backend = search.backend
    assert isinstance(backend, KernelBackend)
    arrays = backend.arrays()
    saved = [a.copy() for a in arrays]
    log = os.environ.get("MRD_TEST_RUN_LOG")
    if log:
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(f"searching\t{os.getpid()}\n")
    while True:
        for a, b in zip(arrays, saved, strict=True):
            np.copyto(a, b)
        search.compute_shortest_path()


class SearchPlanner(NaivePlanner):
    name = "test-search"

    def decide(self, step: int) -> StepRecord:
        if step == 0:
            endless_search()
        return super().decide(step)


class ProbePlanner(NaivePlanner):
    name = "test-probe"

    def __init__(self, scenario: Scenario, capture_fields: bool = False) -> None:
        from mrd import dstar_kernel as k

        compiled = min(len(f.signatures) for f in (k.compute_shortest_path, k.repair, k.argmin, k.path))
        log = os.environ.get("MRD_TEST_RUN_LOG")
        if log:
            with open(log, "a", encoding="utf-8") as fh:
                fh.write(f"probe\t{os.getpid()}\t{compiled}\n")
        super().__init__(scenario, capture_fields)


def _make(sc: Scenario, capture: bool) -> GridPlanner:
    return SearchPlanner(sc, capture)


def _probe(sc: Scenario, capture: bool) -> GridPlanner:
    return ProbePlanner(sc, capture)


PLANNERS["test-search"] = _make
PLANNERS["test-probe"] = _probe
