"""Saving a failing fuzz case so that it can be replayed: its files, argv and outcome in one folder."""

from __future__ import annotations

import json
from pathlib import Path

from tests.fuzz.harness import Case, Outcome


def save_case(case: Case, outcome: Outcome, root: Path) -> Path:
    folder = root / f"{case.surface}-{case.seed}"
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in case.files.items():
        (folder / name).write_bytes(data)
    doc = {
        "surface": case.surface,
        "seed": case.seed,
        "argv": list(case.argv),
        "replay": "python -m tests.fuzz --replay " + str(case.seed),
        "kind": outcome.kind,
        "code": outcome.code,
        "detail": outcome.detail,
        "stderr": outcome.stderr[-4000:],
    }
    (folder / "case.json").write_text(json.dumps(doc, indent=1) + "\n")
    return folder
