"""Where the scenario files shipped with mrd live.

The repository keeps them in a top-level ``datasets/`` folder (the design card's layout). A wheel installs
that folder as ``mrd/datasets`` (data only, not an importable package: a top-level ``datasets`` import
name would shadow Hugging Face ``datasets``). An editable install leaves it beside ``mrd/``.
"""

from __future__ import annotations

from pathlib import Path

from mrd.errors import MrdError


def datasets_root() -> Path:
    here = Path(__file__).resolve().parent
    for candidate in (here / "datasets", here.parent / "datasets"):
        if candidate.is_dir():
            return candidate
    raise MrdError(f"the built-in datasets folder is missing (looked in {here / 'datasets'})")
