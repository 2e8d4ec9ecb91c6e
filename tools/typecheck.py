"""``mypy --strict`` over the whole installed package: ``mrd/`` plus ``recorders/`` and ``analysis/``.

The two top-level folders are installed as ``mrd.recorders`` and ``mrd.analysis`` (package-dir in
pyproject.toml), a mapping mypy cannot follow from the source tree. This builds that package tree from
symlinks in a temp folder and runs mypy on it with the project's settings, so every module is checked
under the name it is imported by. Run: ``python tools/typecheck.py`` (CI does).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAPPED = {"recorders": "recorders", "analysis": "analysis"}


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="mrd-typecheck-") as d:
        pkg = Path(d) / "mrd"
        pkg.mkdir()
        for entry in (ROOT / "mrd").iterdir():
            if entry.name != "__pycache__":
                (pkg / entry.name).symlink_to(entry)
        for name, folder in MAPPED.items():
            (pkg / name).symlink_to(ROOT / folder)
        cmd = [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"), "mrd"]
        return subprocess.run(cmd, cwd=d, check=False).returncode


if __name__ == "__main__":
    sys.exit(main())
