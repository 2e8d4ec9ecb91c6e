"""``mrd run`` and ``mrd scenarios``: run a scenario with a planner and print what happened."""

from __future__ import annotations

import json
import time
from typing import Annotated, Any

import typer

from mrd.cli import app
from mrd.cli.common import (
    AgentsOption,
    AllowOutsideOption,
    ConnectivityOption,
    CornerOption,
    CostOption,
    MapOption,
    MaxMemoryOption,
    PlannerOption,
    ScenOption,
    SensingOption,
    StepsOption,
    check_memory,
    check_planner,
    movingai_from_options,
    outcome_line,
    scenarios_from_names,
    settings_given,
    with_overrides,
)
from mrd.errors import MrdError, quote
from mrd.events import ESCAPE_ACTIONS, Event, RunEnd, RunStart, StepRecord
from mrd.scenario import Scenario
from mrd.scenario_files import list_scenarios, load_scenario
from mrd.simulate import RunResult, iter_run, run
from mrd.validate import validate


class RunTimedOut(Exception):
    """``mrd run --time-limit``: the run went past its wall-clock limit after ``steps`` steps."""

    def __init__(self, steps: int, limit: float) -> None:
        super().__init__(steps, limit)
        self.steps, self.limit = steps, limit


def run_within(sc: Scenario, planner: str, limit: float | None) -> RunResult:
    """``mrd.simulate.run`` with a wall-clock limit (``time.monotonic``) on the whole run, planner set-up
    included, checked before each step: a run is stopped between steps, never inside one, so a limit of 0
    stops it before step 0 and a step that hangs is not interrupted."""
    if limit is None:
        return run(sc, planner, plans=False, keys=False)  # paths and D* Lite keys are not printed
    end = time.monotonic() + limit
    events = iter_run(sc, planner, plans=False, keys=False)
    start = next(events)
    assert isinstance(start, RunStart)
    steps: list[StepRecord] = []
    while True:
        if time.monotonic() >= end:
            raise RunTimedOut(len(steps), limit)
        ev = next(events)
        if isinstance(ev, StepRecord):
            steps.append(ev)
        elif isinstance(ev, RunEnd):
            return RunResult(start, ev, steps)


def run_summary(result: RunResult, obstacles: Any, model: Any) -> dict[str, Any]:
    """The JSON object of ``mrd run --json``: moves, lengths and event counts from ``mrd analyze``'s own
    metrics of the run (``mrd.analysis.from_events`` builds its tables from the events, no file), validation
    from the validator. One definition of each number for ``run``, ``analyze`` and ``batch``."""
    from mrd.analysis import names as n
    from mrd.analysis.from_events import RunCollector
    from mrd.analysis.metrics import robot_metrics
    from mrd.run_outcome import escape_state

    collector = RunCollector()
    events: list[Event] = [result.start, *result.steps, result.end]
    for ev in events:
        collector.add(ev)
    tables = collector.tables("run", model.connectivity)
    per_robot = robot_metrics(tables.steps, tables.robots).set_index(n.ROBOT)
    trajs = result.trajectories
    report = validate(trajs, obstacles, model)
    robots = []
    for i, rid in enumerate(result.start.robot_ids):
        robots.append(
            {
                "id": rid,
                "start": list(result.start.starts[i]),
                "goal": list(result.start.goals[i]),
                "reached": result.end.reached[i],
                "no_path": i in result.end.no_path,
                "moves": int(per_robot.loc[i, n.MOVES]),
                "length": round(float(per_robot.loc[i, n.LENGTH]), 9),
                "trajectory": [list(c) for c in trajs[i]],
            }
        )
    kinds = tables.conflicts[n.TYPE].value_counts() if len(tables.conflicts) else {}
    actions = tables.escapes[n.ACTION].value_counts() if len(tables.escapes) else {}
    return {
        "scenario": result.start.scenario,
        "planner": result.start.planner,
        "steps": result.end.steps,
        "status": result.end.status,
        "robots": robots,
        "validation": report.counts(),
        "conflicts": {str(k): int(v) for k, v in sorted(dict(kinds).items())},
        "escapes": {a: int(actions[a]) for a in ESCAPE_ACTIONS if a in actions},
        "escape_state": escape_state(result.steps).as_dict(result.start.robot_ids),
    }


@app.command("run")
def run_command(
    scenario: Annotated[
        str | None, typer.Argument(help="A scenario .toml file or a built-in name (see `mrd scenarios`).")
    ] = None,
    planner: PlannerOption = "mrdstar",
    map_path: MapOption = None,
    scen_path: ScenOption = None,
    agents: AgentsOption = None,
    cost: CostOption = None,
    corner_cutting: CornerOption = None,
    connectivity: ConnectivityOption = None,
    sensing_radius: SensingOption = None,
    max_steps: StepsOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    max_memory: MaxMemoryOption = None,
    allow_outside: AllowOutsideOption = False,
    time_limit: Annotated[
        float | None,
        typer.Option("--time-limit", min=0, metavar="SECONDS",
                     help="Stop the run after this much wall-clock time (checked between steps, the "
                     "first check before step 0): it prints 'timeout after N steps' and exits 1. "
                     "Default: no limit."),
    ] = None,
) -> None:
    """Run a scenario with a planner; report trajectories and the validator's findings."""
    check_planner(planner)
    given = settings_given(cost, corner_cutting, sensing_radius, max_steps, connectivity)
    sc = movingai_from_options(map_path, scen_path, agents, given)
    if sc is not None and scenario is not None:
        raise MrdError("give either a SCENARIO or --map/--scen/--agents, not both")
    if sc is None:
        if scenario is None:
            raise MrdError("give a SCENARIO (file or built-in name) or --map/--scen/--agents")
        found = scenarios_from_names([scenario], allow_outside or None)
        if len(found) != 1:
            raise MrdError(
                f"{quote(scenario)} names {len(found)} scenarios; `mrd run` takes one (try `mrd record`)"
            )
        sc = with_overrides(found[0], given)
    check_memory([sc], max_memory)
    try:
        result = run_within(sc, planner, time_limit)
    except RunTimedOut as exc:
        if as_json:
            typer.echo(json.dumps({"scenario": sc.name, "planner": planner, "status": "timeout",
                                   "steps": exc.steps, "time_limit": time_limit}))  # fmt: skip
        else:
            limit = f"time limit {exc.limit:g} s"
            typer.echo(f"{sc.name} with {planner}: timeout after {exc.steps} steps ({limit})")
        raise typer.Exit(1) from None
    summary = run_summary(result, sc.obstacles(), sc.model)
    if as_json:
        typer.echo(json.dumps(summary))
        return
    reached = sum(1 for r in summary["robots"] if r["reached"])
    typer.echo(
        outcome_line(
            summary["scenario"], planner, summary["status"], summary["steps"], reached, len(summary["robots"])
        )
    )
    if summary["status"] == "max_steps":
        from mrd.run_outcome import escape_state

        state = escape_state(result.steps).describe(result.start.robot_ids)
        typer.echo(f"max_steps ({sc.max_steps}) reached: {state}")
    typer.echo(f"{'robot':8} {'reached':8} {'moves':>6} {'length':>9}  start -> goal")
    for r in summary["robots"]:
        typer.echo(
            f"{r['id']:8} {('yes' if r['reached'] else 'no'):8} {r['moves']:6d} {r['length']:9.3f}  "
            f"{tuple(r['start'])} -> {tuple(r['goal'])}" + ("  (no path)" if r["no_path"] else "")
        )
    bad = {k: v for k, v in summary["validation"].items() if v}
    typer.echo("validation: " + (", ".join(f"{k} {v}" for k, v in bad.items()) if bad else "no violations"))
    if summary["conflicts"]:
        typer.echo("conflicts: " + ", ".join(f"{k} {v}" for k, v in summary["conflicts"].items()))
    if summary["escapes"]:
        typer.echo("escapes: " + ", ".join(f"{k} {v}" for k, v in summary["escapes"].items()))


@app.command("scenarios")
def scenarios_command(
    pattern: Annotated[str, typer.Argument(help="A suite name or glob, e.g. paper or 'paper/cst3-*'.")] = "*",
    long: Annotated[bool, typer.Option("--long", "-l", help="Also print each description.")] = False,
    planners: Annotated[
        bool,
        typer.Option("--planners", help="List the planners instead, plugins included (docs/batch.md)."),
    ] = False,
) -> None:
    """List the built-in scenarios (or, with --planners, every planner a run can use)."""
    if planners:
        from mrd.cli.common import planner_names

        for name in planner_names():
            typer.echo(name)
        return
    names = list_scenarios(pattern)
    if not names:
        raise MrdError(f"no built-in scenario matches {quote(pattern)}")
    for name in names:
        if long:
            sc = load_scenario(name)
            first = sc.description.strip().splitlines()[0] if sc.description else ""
            typer.echo(f"{name:28} {len(sc.robots)} robots {sc.width}x{sc.height}  {first}")
        else:
            typer.echo(name)
