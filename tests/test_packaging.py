"""The wheel users install: everything inside the ``mrd`` namespace, the scenes shipped as data, and no
generic top-level import names (a top-level ``datasets`` would shadow Hugging Face ``datasets``)."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_wheel_contents(tmp_path: Path) -> None:
    res = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(REPO)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    (wheel,) = tmp_path.glob("mrd-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith((".dist-info", ".data"))}
    assert top == {"mrd"}, top
    for family in ("paper", "deadlock"):
        scenes = [n for n in names if n.startswith(f"mrd/datasets/{family}/") and n.endswith(".toml")]
        assert len(scenes) == len(list((REPO / "datasets" / family).glob("*.toml"))), family
    assert "mrd/datasets/batches/paper.toml" in names
    for pkg in ("cli", "recorders", "analysis", "batch", "peers"):
        assert f"mrd/{pkg}/__init__.py" in names, pkg
    assert "mrd/py.typed" in names
