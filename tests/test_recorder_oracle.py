"""The fast recorder against the plain one: the same events recorded by ``RerunRecorder`` (channels, Arrow
columns, a few record batches per flush) and by tests/log_recorder.py (one ``rr.log`` per entity and step,
written the obvious way) read back through the analysis loader to equal tables, on several scenes
(conflicts, escapes, discovered obstacles, 20 robots, a run cut short) at every detail level and with
rows sent in one block and in many."""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mrd.analysis.load import load_many, load_run
from mrd.recorders import RerunRecorder, record_run

from mrd.events import Event
from mrd.scenario_files import load_scenario
from mrd.simulate import iter_run
from tests.log_recorder import LogRecorder

CASES = [
    ("paper/demo", "standard", 1024),
    ("paper/demo", "summary", 1024),
    ("paper/demo", "full", 4),
    ("deadlock/door-2", "standard", 5),
    ("deadlock/door-2", "summary", 1024),
    ("deadlock/room-8x8-20", "standard", 1024),
    ("paper/crowding-fig38", "full", 1024),
    ("paper/demo@6", "summary", 2),
]
TABLES = ("robots", "steps", "conflicts", "escapes", "planner")


def _events(scene: str, detail: str) -> list[Event]:
    name, _, limit = scene.partition("@")
    sc = load_scenario(name)
    sc = replace(sc, max_steps=int(limit)) if limit else sc
    tick = itertools.count()  # a deterministic clock: replan_us is the same in both files
    return list(iter_run(sc, "mrdstar", capture_fields=detail == "full", plans=detail != "summary",
                         clock=lambda: next(tick) * 1e-6))  # fmt: skip


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Path, Path]]:
    d = tmp_path_factory.mktemp("oracle")
    (d / "fast").mkdir()
    (d / "plain").mkdir()
    out = []
    for k, (scene, detail, flush_every) in enumerate(CASES):
        events = _events(scene, detail)
        fast, plain = d / "fast" / f"{k}.rrd", d / "plain" / f"{k}.rrd"  # the same run key
        record_run(iter(events), RerunRecorder(fast, detail, flush_every=flush_every))
        record_run(iter(events), LogRecorder(plain, detail))
        out.append((fast, plain))
    return out


@pytest.mark.parametrize("case", range(len(CASES)), ids=[f"{s}-{d}-{f}" for s, d, f in CASES])
def test_fast_and_plain_recordings_load_to_equal_tables(recorded: list[tuple[Path, Path]], case: int) -> None:
    fast, plain = (load_run(p) for p in recorded[case])
    assert len(fast.steps) > 0
    for table in TABLES:
        pd.testing.assert_frame_equal(getattr(fast, table), getattr(plain, table), obj=table)
    np.testing.assert_array_equal(fast.truth, plain.truth)
    np.testing.assert_array_equal(fast.sensed, plain.sensed)
    keep = {k: v for k, v in fast.info.items() if k != "file"}
    assert keep == {k: v for k, v in plain.info.items() if k != "file"}


def test_the_cases_exercise_what_analysis_reads(recorded: list[tuple[Path, Path]]) -> None:
    runs = [load_run(fast) for fast, _ in recorded]
    assert any(len(r.conflicts) for r in runs) and any(len(r.escapes) for r in runs)
    assert any(r.sensed.any() for r in runs) and any(r.robots.shape[0] > 16 for r in runs)
    assert any(r.info.get("status") == "max_steps" for r in runs)


def test_batch_loading_gives_the_same_tables(recorded: list[tuple[Path, Path]]) -> None:
    """The batch decoder (many files at once) on the fast files, the per-file decoder on the plain ones."""
    fast = load_many([f for f, _ in recorded], workers=1)
    assert not fast.skipped
    for f, p in recorded:
        run = fast.runs.loc[[Path(x).name == f.name for x in fast.runs.file], "run"].iloc[0]
        plain = load_run(p)
        for table in TABLES:
            got = getattr(fast, table)
            got = got[got.run == run].drop(columns="run").reset_index(drop=True)
            want = getattr(plain, table).drop(columns="run").reset_index(drop=True)
            pd.testing.assert_frame_equal(got, want, obj=table, check_dtype=False, check_categorical=False)
