"""MR-D* Lite's structure (docs/architecture.md, "MR-D* Lite"): named variants instead of flags, and an
escape layer that decides over a read-only view and writes no robot state."""

from __future__ import annotations

import ast
from dataclasses import FrozenInstanceError, fields, replace
from pathlib import Path

import pytest

from mrd.mrdstar import (
    MRDSTAR,
    MRDSTAR_NO_ESCAPE,
    MRDSTAR_PAPER,
    VARIANTS,
    MRDStarLite,
    Variant,
    VariantChanges,
)
from mrd.scenario_files import load_scenario
from mrd.simulate import PLANNERS, make_planner, run
from mrd.validate import validate

MRD = Path(__file__).resolve().parents[1] / "mrd"
ESCAPE_MODULES = ("escape", "escape_plans", "escape_view")


def test_every_named_variant_is_a_registered_planner() -> None:
    assert [v.name for v in VARIANTS] == ["mrdstar", "mrdstar-paper", "mrdstar-no-escape"]
    sc = load_scenario("paper/cst1-se")
    for v in VARIANTS:
        assert v.name in PLANNERS
        p = make_planner(v.name, sc)
        assert isinstance(p, MRDStarLite) and p.variant is v
        assert (p.escaper is None) == (not v.escape)


def test_the_paper_variant_has_none_of_the_extensions_and_mrdstar_all() -> None:
    switches = [f.name for f in fields(Variant) if f.type == "bool"]
    assert switches == ["parked_as_obstacles", "recheck", "avoid_crossings", "escape"]
    assert not any(getattr(MRDSTAR_PAPER, s) for s in switches)
    assert all(getattr(MRDSTAR, s) for s in switches)
    assert replace(MRDSTAR, name="mrdstar-no-escape", escape=False) == MRDSTAR_NO_ESCAPE


def test_keyword_changes_are_the_variant_fields() -> None:
    assert set(VariantChanges.__annotations__) == {f.name for f in fields(Variant)} - {"name"}
    sc = load_scenario("paper/cst1-se")
    p = MRDStarLite(sc, recheck=False, escape=False)
    assert p.variant == replace(MRDSTAR, recheck=False, escape=False) and p.escaper is None


def test_variants_are_values() -> None:
    switch = "recheck"
    with pytest.raises(FrozenInstanceError):
        setattr(MRDSTAR, switch, False)
    assert hash(MRDSTAR) == hash(Variant("mrdstar"))


@pytest.mark.parametrize("module", ESCAPE_MODULES)
def test_escape_code_holds_no_robot_and_writes_no_robot_state(module: str) -> None:
    """The escape layer is a decision: it imports no ``RobotAgent`` and assigns no robot attribute
    (``status``, ``forced``, ...) of anything but its own objects (``MRDStarLite.decide`` applies its
    ``EscapeDecision``)."""
    tree = ast.parse((MRD / f"{module}.py").read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert "mrd.robot" not in imported
    targets = [
        t
        for n in ast.walk(tree)
        if isinstance(n, (ast.Assign, ast.AugAssign, ast.AnnAssign))
        for t in (n.targets if isinstance(n, ast.Assign) else [n.target])
    ]
    written = {
        t.attr
        for t in targets
        if isinstance(t, ast.Attribute) and not (isinstance(t.value, ast.Name) and t.value.id == "self")
    }
    assert not written & {"status", "forced", "temp", "belief", "pos", "heading", "keep"}


@pytest.mark.parametrize("module", ("mrdstar", *ESCAPE_MODULES))
def test_mrdstar_and_escape_modules_stay_small(module: str) -> None:
    src = (MRD / f"{module}.py").read_text()
    assert len(src.splitlines()) <= 500
    long = [
        (n.name, n.end_lineno - n.lineno + 1)
        for n in ast.walk(ast.parse(src))
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno is not None
        if n.end_lineno - n.lineno + 1 > 80
    ]
    assert not long


def test_an_unsolvable_group_is_stopped_by_the_planner_from_the_decision() -> None:
    """The escape layer's ``stopped`` robots end as ``stopped`` (RunEnd.no_path), found unsolvable once."""
    sc = load_scenario("deadlock/pocket-swap-beside-room")
    res = run(sc, "mrdstar", plans=False)
    unsolvable = [e for rec in res.steps for e in rec.escapes if e.cause.startswith("unsolvable")]
    assert len(unsolvable) == 1
    stopped = set(res.end.no_path)
    assert stopped and stopped <= set(unsolvable[0].group)
    assert not validate(res.trajectories, sc.obstacles(), sc.model).collisions()
