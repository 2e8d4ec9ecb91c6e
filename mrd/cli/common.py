"""Scenario selection shared by ``mrd run``, ``mrd record`` and friends."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated, Any

import typer

from mrd.errors import MrdError, quote
from mrd.scenario import Scenario
from mrd.scenario_files import list_scenarios, load_scenario
from mrd.settings import (
    COSTS,
    RECORDING_DETAILS,
    SETTING_FIELDS,
    setting_problem,
    unknown_planner,
)


def setting_check(name: str) -> Any:
    """A typer callback that checks an option's value by the rule of run setting ``name``."""

    def check(value: Any) -> Any:
        why = None if value is None else setting_problem(name, value)
        if why is not None:
            raise typer.BadParameter(why)
        return value

    return check


def _choice(values: tuple[str, ...]) -> Any:
    """A typer callback that accepts one of ``values`` (plain strings, not an Enum: one vocabulary)."""

    def check(value: str | None) -> str | None:
        if value is not None and value not in values:
            raise typer.BadParameter(f"must be one of {', '.join(values)}; not {quote(value)}")
        return value

    return check


def _setting_help(name: str, default_note: str) -> str:
    return f"{SETTING_FIELDS[name].metadata['help']} Overrides the scenario's ({default_note})."


def connectivity_option(value: int | None) -> int | None:
    """Checks a ``--connectivity`` value by the run settings' rule (click has no integer choice)."""
    checked: int | None = setting_check("connectivity")(value)
    return checked


def planner_names() -> list[str]:
    """Every planner name: mrd's own, the ``mrd.planners`` entry points and the ``MRD_PLANNER_PLUGINS``
    modules (a plugin that cannot be imported is left out here; running it names the error)."""
    from mrd.plugins import load_all
    from mrd.simulate import PLANNERS

    with contextlib.suppress(MrdError):
        load_all()
    return sorted(PLANNERS)


# ---- options shared by run and record (declared once) -----------------------------------------------
PlannerOption = Annotated[
    str,
    typer.Option("--planner", metavar="NAME",
                 help=f"One of: {', '.join(planner_names())} (plugins: docs/batch.md, Planner plugins)."),
]  # fmt: skip
MapOption = Annotated[Path | None, typer.Option("--map", metavar="FILE.map", help="MovingAI .map file.")]
ScenOption = Annotated[Path | None, typer.Option("--scen", metavar="FILE.scen", help="MovingAI .scen file.")]
AgentsOption = Annotated[
    int | None, typer.Option("--agents", min=1, metavar="N", help="Robots from the first N rows of --scen.")
]
CostOption = Annotated[
    str | None,
    typer.Option("--cost", metavar="|".join(COSTS), callback=setting_check("cost"),
                 help=_setting_help("cost", "MovingAI default: unit")),
]  # fmt: skip
CornerOption = Annotated[
    bool | None,
    typer.Option("--corner-cutting/--no-corner-cutting",
                 help=_setting_help("corner_cutting", "MovingAI default: no")),
]  # fmt: skip
SensingOption = Annotated[
    int | None,
    typer.Option("--sensing-radius", min=0, metavar="R", help=_setting_help("sensing_radius", "default 3")),
]  # fmt: skip
ConnectivityOption = Annotated[
    int | None,
    typer.Option("--connectivity", metavar="4|8", callback=connectivity_option,
                 help=_setting_help("connectivity", "MovingAI default: 8")),
]  # fmt: skip
StepsOption = Annotated[
    int | None,
    typer.Option("--max-steps", min=1, metavar="N", help=_setting_help(
        "max_steps", "default 500; MovingAI: max(500, 4 x the longest optimal length of the agents used)"
    )),
]  # fmt: skip
DetailOption = Annotated[
    str,
    typer.Option("--detail", metavar="|".join(RECORDING_DETAILS),
                 callback=_choice(RECORDING_DETAILS),
                 help="What to keep (docs/recording-schema.md)."),
]  # fmt: skip

MaxMemoryOption = Annotated[
    str | None,
    typer.Option("--max-memory", metavar="SIZE",
                 help="Refuse a run whose memory estimate (robots x cells, docs/scenario-format.md) is above "
                 "SIZE (4GiB, 512MiB; 0 = no check). Default: $MRD_MAX_MEMORY, else 80% of the physical "
                 "memory (less under ulimit -v or a cgroup)."),
]  # fmt: skip


def check_memory(scenarios: list[Scenario], max_memory: str | None) -> None:
    """Every scenario's memory estimate against the limit, before any run starts (mrd.memory)."""
    from mrd.memory import check_scenario

    for sc in scenarios:
        check_scenario(sc, max_memory)


def is_pattern(name: str) -> bool:
    """A glob or a suite name (``paper``): it may name any number of scenarios."""
    if any(ch in name for ch in "*?["):
        return True
    return not Path(name).exists() and name not in list_scenarios() and bool(list_scenarios(name))


AllowOutsideOption = Annotated[
    bool,
    typer.Option("--allow-outside-paths",
                 help="Let a scenario's [map] file name a file outside the scenario's folder (default: "
                 "refused, unless MRD_ALLOW_OUTSIDE_PATHS=1; docs/scenario-format.md)."),
]  # fmt: skip


def scenarios_from_names(names: list[str], allow_outside: bool | None = None) -> list[Scenario]:
    """Files, built-in names, suite names (``paper``) and globs (``paper/cst3-*``), in the given order."""
    out: list[Scenario] = []
    for name in names:
        if is_pattern(name):
            matches = list_scenarios(name)
            if not matches:
                raise MrdError(f"no built-in scenario matches {quote(name)} (see `mrd scenarios`)")
            out.extend(load_scenario(m) for m in matches)
        else:
            out.append(load_scenario(name, allow_outside=allow_outside))
    return out


def outcome_line(scenario: str, planner: str, status: str, steps: int, reached: int, robots: int) -> str:
    """The one-line outcome of a run, as ``mrd run`` and ``mrd record`` print it."""
    return (
        f"{scenario} with {planner}: {status} after {steps} steps ({reached}/{robots} robots at their goal)"
    )


def check_planner(name: str) -> None:
    """Fail early (before any file is touched) on an unknown planner name; plugins are loaded first
    (``mrd.plugins``: entry points and ``MRD_PLANNER_PLUGINS``)."""
    from mrd.plugins import load_all
    from mrd.simulate import PLANNERS

    load_all()
    if name not in PLANNERS:
        raise MrdError(unknown_planner(name, PLANNERS))


def settings_given(
    cost: str | None = None,
    corner_cutting: bool | None = None,
    sensing_radius: int | None = None,
    max_steps: int | None = None,
    connectivity: int | None = None,
) -> dict[str, Any]:
    """The run settings given on the command line (None: not given), as ``RunSettings`` keywords."""
    return {"cost": cost, "corner_cutting": corner_cutting, "sensing_radius": sensing_radius,
            "max_steps": max_steps, "connectivity": connectivity}  # fmt: skip


def with_overrides(sc: Scenario, given: dict[str, Any]) -> Scenario:
    """The scenario with the settings given on the command line replaced (validated again)."""
    return sc.with_settings(**given)


def movingai_from_options(
    map_path: Path | None, scen_path: Path | None, agents: int | None, given: dict[str, Any]
) -> Scenario | None:
    """The MovingAI scenario named by --map/--scen/--agents, None if none of them is given.

    Settings not given are ``RunSettings``' defaults: unit cost, no corner cutting (the benchmark's
    rule), 8-connectivity, sensing radius 3, and the instance's scaled step limit
    (``mrd.movingai.scaled_max_steps``).
    """
    from mrd.scenario_files import movingai_scenario

    given_inputs = [x is not None for x in (map_path, scen_path, agents)]
    if not any(given_inputs):
        return None
    if not all(given_inputs) or map_path is None or scen_path is None or agents is None:
        raise MrdError("MovingAI input needs all of --map, --scen and --agents")
    return movingai_scenario(map_path, scen_path, agents, **{k: v for k, v in given.items() if v is not None})
