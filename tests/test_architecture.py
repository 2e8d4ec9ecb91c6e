"""docs/architecture.md's rules, checked on the import graph: the planning core does no I/O through
Rerun, pandas, Arrow, the CLI, recorders or analysis (they depend on it, never the other way round)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

MRD = Path(__file__).resolve().parents[1] / "mrd"
CORE = [
    "auv", "conflicts", "dstar_fast", "dstar_kernel", "dstar_lite", "escape", "escape_plans", "escape_view",
    "dstar_layout", "dstar_python", "events", "grid", "joint_bfs", "lacam",
    "moves", "mrdstar", "naive", "plan_formats", "planner", "planner_base", "replay", "robot", "scenario",
    "schema", "schema_types", "settings", "simulate", "validate",
]  # fmt: skip
FORBIDDEN = ("rerun", "rerun_bindings", "pandas", "pyarrow", "typer", "rich", "matplotlib", "mrd.recorders",
             "mrd.analysis", "mrd.cli", "mrd.batch", "mrd.scenario_files", "mrd.movingai", "mrd.inputs",
             "mrd.builtin", "mrd.tempfiles")  # fmt: skip


def _imports(path: Path) -> set[str]:
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def test_the_core_list_names_real_modules() -> None:
    assert all((MRD / f"{m}.py").is_file() for m in CORE)


@pytest.mark.parametrize("module", CORE)
def test_core_modules_import_no_io_layer(module: str) -> None:
    bad = sorted(
        i for i in _imports(MRD / f"{module}.py") if i.split(".")[0] in FORBIDDEN or i.startswith(FORBIDDEN)
    )
    assert not bad, f"mrd.{module} imports {bad}"


# ---- layers above the core -------------------------------------------------------------------------------
ROOT = MRD.parent
LAYERS = {  # package -> (its folder, the packages it must never import)
    "mrd.analysis": (ROOT / "analysis", ("mrd.batch", "mrd.cli")),
    "mrd.recorders": (ROOT / "recorders", ("mrd.analysis", "mrd.batch", "mrd.cli")),
    "mrd.batch": (MRD / "batch", ("mrd.cli",)),
}
"""docs/architecture.md's layer contracts: analysis reads stored runs and knows nothing of how they were
run (batch) or asked for (cli); recorders write runs and read none back; batch is driven by the CLI, never
the other way round. Imports inside functions count too (``ast.walk`` sees every import statement)."""


def _layer_violations(package: str) -> list[str]:
    folder, forbidden = LAYERS[package]
    return sorted(
        f"{package}.{path.stem} imports {name}"
        for path in folder.glob("*.py")
        for name in _imports(path)
        if any(name == f or name.startswith(f + ".") for f in forbidden)
    )


def test_the_layers_name_real_packages() -> None:
    for folder, _ in LAYERS.values():
        assert (folder / "__init__.py").is_file(), folder


@pytest.mark.parametrize("package", sorted(LAYERS))
def test_layers_import_only_downwards(package: str) -> None:
    bad = _layer_violations(package)
    assert not bad, "; ".join(bad)


def test_the_layer_check_sees_a_forbidden_import(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The check fails on an added upward import, at module level or inside a function."""
    for i, source in enumerate(("from mrd.cli.run import run_summary\n",
                                "def f():\n    import mrd.batch.frames\n")):  # fmt: skip
        folder = tmp_path / str(i)
        folder.mkdir()
        (folder / "upward.py").write_text(source)
        monkeypatch.setitem(LAYERS, "mrd.analysis", (folder, ("mrd.batch", "mrd.cli")))
        assert _layer_violations("mrd.analysis") == [
            f"mrd.analysis.upward imports {'mrd.cli.run' if i == 0 else 'mrd.batch.frames'}"
        ]


SIZE_LIMITS = {"module": 500, "function": 80}
"""Issue 22's rooms: no module in mrd/, recorders/ or analysis/ over 500 lines, no function over 80."""


def test_modules_and_functions_stay_small() -> None:
    root = MRD.parent
    too_big: list[str] = []
    for folder in ("mrd", "recorders", "analysis"):
        for path in sorted((root / folder).rglob("*.py")):
            text = path.read_text()
            if text.count("\n") > SIZE_LIMITS["module"]:
                too_big.append(f"{path.relative_to(root)}: {text.count(chr(10))} lines")
            for node in ast.walk(ast.parse(text)):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    length = (node.end_lineno or node.lineno) - node.lineno + 1
                    if length > SIZE_LIMITS["function"]:
                        too_big.append(f"{path.relative_to(root)}:{node.lineno} {node.name}: {length} lines")
    assert not too_big, too_big
