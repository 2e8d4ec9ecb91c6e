"""From a spec to runs: every scenario x planner x seed, each with an id that is a hash of everything
that determines its result (scenario contents and settings, planner, seed, mrd version), so the same
inputs get the same id on any machine and a changed scenario file gets a new one."""

from __future__ import annotations

import hashlib
import json
import os
import re
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

from mrd import __version__
from mrd.batch.plan_sources import PlanSource, ReplayedPlan, failed_plan_id, plan_digest, replay_plan
from mrd.batch.results import RUNS_DIR
from mrd.batch.spec import BatchSpec, BuiltinSource, FileSource, MovingAISource, SpecError
from mrd.errors import MrdError
from mrd.grid import Cell
from mrd.inputs import read_input_text
from mrd.scenario import Scenario
from mrd.scenario_files import read_toml


# ---- runs ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (picklable; the scenario travels with it)."""

    run_id: str
    scenario: Scenario | None
    """None only for a plan file that cannot run (``failure`` says why)."""
    planner: str
    source: str
    map_name: str
    detail: str
    time_limit: float
    plugins: tuple[str, ...] = ()
    version: str = __version__
    rrd: str | None = None
    """Absolute path of the recording to write, None when ``detail = "none"``."""
    rrd_rel: str | None = None
    paths: tuple[tuple[Cell, ...], ...] | None = None
    """A replayed plan's paths (``mrd.batch.plan_sources``): the run replays them instead of planning."""
    extra: tuple[tuple[str, str], ...] = ()
    """A replayed plan's ``RunStart.extra`` (its file and format, the file's fields)."""
    failure: str = ""
    """Why a plan file cannot run: the worker writes this ``error`` row and runs nothing."""
    label: str = ""
    """The scenario column of a run without a scenario (the plan file's stem)."""


def run_id(scenario: Scenario, planner: str, version: str = __version__, plan: str | None = None) -> str:
    """Short hash of a run's canonical inputs: the same on every machine and Python process; ``plan``
    (a replayed plan's ``plan_digest``) is a key only when given, so other runs keep their ids."""
    import numpy as np

    truth = np.ascontiguousarray(scenario.truth, dtype=np.uint8)
    canon = {
        "mrd": version,
        "planner": planner,
        "scenario": scenario.name,
        "truth": [int(truth.shape[0]), int(truth.shape[1]), hashlib.sha256(truth.tobytes()).hexdigest()],
        "robots": [[r.id, *r.start, *r.goal] for r in scenario.robots],
        **scenario.settings.as_dict(),  # cost, corner_cutting, connectivity, sensing_radius, max_steps, seed
        # was Scenario.extra (never set, since removed): kept as {} so that every run id, and so the resume of
        # an existing batch folder, stays what it was
        "extra": {},
        **({"plan": plan} if plan is not None else {}),
    }
    text = json.dumps(canon, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


NAME_LIMIT = 80
"""Characters of the scenario part of a recording's file name (the run id keeps it unique)."""


def recording_name(scenario: Scenario, planner: str, rid: str) -> str:
    """``<scenario>-<planner>-s<seed>-<run id>.rrd`` (``paper/cst1-ne`` -> ``paper-cst1-ne``; characters
    other than letters, digits, ``.``, ``_`` and ``-`` become ``-``), so ``ls`` and ``mrd view`` say which
    run a file is; the run id at the end keeps names unique."""

    def slug(text: str) -> str:
        return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-.") or "run"

    return f"{slug(scenario.name)[:NAME_LIMIT]}-{slug(planner)}-s{scenario.seed}-{rid}.rrd"


def _map_name_of(path: Path, default: str) -> str:
    """The map's file stem when a scenario file takes its map from a file, else ``default``."""
    try:
        data = read_toml(read_input_text(path))
        mf = data.get("map", {}).get("file")
    except (MrdError, tomllib.TOMLDecodeError, AttributeError):
        return default
    return Path(mf).stem if isinstance(mf, str) else default


def scenarios_of(spec: BatchSpec) -> Iterator[tuple[Scenario, str, str]]:
    """(scenario with the spec's shared settings applied, source label, map name), seeds not yet applied."""
    from mrd.builtin import datasets_root
    from mrd.scenario_files import load_scenario, movingai_scenario, read_scenario

    src = str(spec.path)
    shared = spec.shared_settings
    for source in spec.sources:
        try:
            if isinstance(source, BuiltinSource):
                for name in source.names:
                    sc = load_scenario(name)
                    mname = _map_name_of(datasets_root() / f"{name}.toml", sc.name)
                    yield sc.with_settings(**shared), source.pattern, mname
            elif isinstance(source, FileSource):
                for path in source.paths:
                    sc = read_scenario(path)
                    yield sc.with_settings(**shared), source.pattern, _map_name_of(path, sc.name)
            elif isinstance(source, MovingAISource):
                for agents in source.agents:
                    sc = movingai_scenario(source.map, source.scen, agents, **shared)
                    yield sc, f"{source.map.name} + {source.scen.name}", source.map.stem
        except SpecError:
            raise
        except MrdError as exc:
            raise SpecError(src, source.key, str(exc)) from None


def _connectivity_sweep(
    scenarios: Iterator[tuple[Scenario, str, str]], values: tuple[int, ...] | None
) -> Iterator[tuple[Scenario, str, str]]:
    """Each scenario once per value of the spec's ``connectivity`` (its own when the spec has none)."""
    for sc, source, mname in scenarios:
        for conn in values or (sc.connectivity,):
            yield sc.with_settings(connectivity=conn), source, mname


@dataclass
class Plan:
    tasks: list[RunTask]
    duplicates: int = 0
    """Runs named twice by the spec (overlapping sources): run once."""


def _replay_task(rp: ReplayedPlan, source: PlanSource, spec: BatchSpec, out_dir: Path) -> RunTask:
    """The run of one plan file (``mrd.batch.plan_sources``): a replay, or an error row to write."""
    task = RunTask("", rp.scenario, rp.planner, source.pattern, source.map.stem, spec.detail, spec.time_limit,
                   spec.plugins)  # fmt: skip
    if rp.scenario is None:
        rid = failed_plan_id(rp.path, __version__)
        return replace(task, run_id=rid, failure=rp.error, label=rp.path.stem)
    rid = run_id(rp.scenario, rp.planner, plan=plan_digest(rp.paths))
    rel = f"{RUNS_DIR}/{recording_name(rp.scenario, rp.planner, rid)}" if spec.detail != "none" else None
    rrd = str(out_dir / rel) if rel else None
    return replace(task, run_id=rid, rrd=rrd, rrd_rel=rel, paths=rp.paths, extra=rp.extra)


def plan_runs(spec: BatchSpec, out: str | os.PathLike[str]) -> Plan:
    """Every run of the spec, loading (and so validating) every scenario; raises SpecError."""
    out_dir = Path(out).resolve()
    tasks: dict[str, RunTask] = {}
    dup = 0
    for plans in spec.sources:
        if isinstance(plans, PlanSource):
            for path in plans.paths:
                task = _replay_task(replay_plan(path, plans, spec.shared_settings), plans, spec, out_dir)
                dup += task.run_id in tasks
                tasks.setdefault(task.run_id, task)
    for sc, source, mname in _connectivity_sweep(scenarios_of(spec), spec.connectivity):
        seeds = spec.seeds if spec.seeds is not None else (sc.seed,)
        for seed in seeds:
            seeded = sc.with_settings(seed=seed)
            for planner in spec.planners:
                rid = run_id(seeded, planner)
                if rid in tasks:
                    dup += 1
                    continue
                rel = f"{RUNS_DIR}/{recording_name(seeded, planner, rid)}" if spec.detail != "none" else None
                tasks[rid] = RunTask(
                    run_id=rid,
                    scenario=seeded,
                    planner=planner,
                    source=source,
                    map_name=mname,
                    detail=spec.detail,
                    time_limit=spec.time_limit,
                    plugins=spec.plugins,
                    rrd=str(out_dir / rel) if rel else None,
                    rrd_rel=rel,
                )
    return Plan(list(tasks.values()), dup)


