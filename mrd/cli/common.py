"""Scenario selection shared by ``mrd run``, ``mrd record`` and friends."""

from __future__ import annotations

from pathlib import Path

from mrd.errors import MrdError
from mrd.scenario import DEFAULT_MAX_STEPS, DEFAULT_SENSING_RADIUS, Scenario, list_scenarios, load_scenario


def scenarios_from_names(names: list[str]) -> list[Scenario]:
    """Files, built-in names, suite names (``paper``) and globs (``paper/cst3-*``), in the given order."""
    out: list[Scenario] = []
    for name in names:
        if any(ch in name for ch in "*?[") or (not Path(name).exists() and list_scenarios(name) and
                                                 name not in list_scenarios()):  # fmt: skip
            matches = list_scenarios(name)
            if not matches:
                raise MrdError(f"no built-in scenario matches {name!r} (see `mrd scenarios`)")
            out.extend(load_scenario(m) for m in matches)
        else:
            out.append(load_scenario(name))
    return out


def movingai_from_options(
    map_path: Path | None,
    scen_path: Path | None,
    agents: int | None,
    cost: str,
    corner_cutting: bool,
    sensing_radius: int = DEFAULT_SENSING_RADIUS,
    max_steps: int = DEFAULT_MAX_STEPS,
) -> Scenario | None:
    """The MovingAI scenario named by --map/--scen/--agents, None if none of them is given."""
    from mrd.scenario import movingai_scenario

    given = [x is not None for x in (map_path, scen_path, agents)]
    if not any(given):
        return None
    if not all(given):
        raise MrdError("MovingAI input needs all of --map, --scen and --agents")
    assert map_path is not None and scen_path is not None and agents is not None
    return movingai_scenario(
        map_path, scen_path, agents, cost=cost, corner_cutting=corner_cutting,
        sensing_radius=sensing_radius, max_steps=max_steps,
    )  # fmt: skip
