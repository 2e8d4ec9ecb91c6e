"""Test-only planners for ``mrd batch`` fault tests, loaded as a plugin (``plugins = ["tests.batch_plugins"]``
or ``MRD_PLANNER_PLUGINS=tests.batch_plugins``; docs/batch.md).

Each is the naive planner with one misbehaviour, so that the batch runner's fault handling can be tested
without a real planner bug:

* ``test-slow``: sleeps ``MRD_TEST_SLOW_DELAY`` seconds (default 0.1) per step; otherwise a normal run.
* ``test-raise``: raises ``RuntimeError`` at step 1.
* ``test-sleep``: sleeps ``MRD_TEST_SLEEP_SECONDS`` (default 0.4) per step (goes past a short
  ``time_limit`` between steps).
* ``test-hang``: sleeps an hour inside step 0 (only the driver's hard guard can stop it).
* ``test-kill``: kills its own worker process with ``os._exit(17)`` at step 0.

If ``MRD_TEST_RUN_LOG`` names a file, every run of these planners appends ``scenario<TAB>planner`` to it
when it starts, which lets a test count which runs were (re)done.
"""

from __future__ import annotations

import os
import time

from mrd.events import StepRecord
from mrd.naive import NaivePlanner
from mrd.planner_base import GridPlanner
from mrd.scenario import Scenario
from mrd.simulate import PLANNERS


class _Faulty(NaivePlanner):
    behaviour = "slow"

    def __init__(self, scenario: Scenario, capture_fields: bool = False) -> None:
        super().__init__(scenario, capture_fields)
        log = os.environ.get("MRD_TEST_RUN_LOG")
        if log:
            fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            try:
                os.write(fd, f"{scenario.name}\ttest-{self.behaviour}\n".encode())
            finally:
                os.close(fd)

    def decide(self, step: int) -> StepRecord:
        b = self.behaviour
        if b == "slow":
            time.sleep(float(os.environ.get("MRD_TEST_SLOW_DELAY", "0.1")))
        elif b == "raise" and step == 1:
            raise RuntimeError("boom from test-raise")
        elif b == "sleep":
            time.sleep(float(os.environ.get("MRD_TEST_SLEEP_SECONDS", "0.4")))
        elif b == "hang":
            time.sleep(3600)
        elif b == "kill":
            os._exit(17)
        return super().decide(step)


def _factory(behaviour: str) -> type[_Faulty]:
    return type(
        f"Test{behaviour.title()}Planner", (_Faulty,), {"behaviour": behaviour, "name": f"test-{behaviour}"}
    )


def _register() -> None:
    for behaviour in ("slow", "raise", "sleep", "hang", "kill"):
        cls = _factory(behaviour)

        def make(sc: Scenario, capture: bool, cls: type[_Faulty] = cls) -> GridPlanner:
            return cls(sc, capture)

        PLANNERS[f"test-{behaviour}"] = make


_register()
