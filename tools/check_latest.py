"""Find dependency drift on purpose: install the newest release of everything and run CI's checks.

CI installs from the lock (``requirements/ci.lock``), so a new release of ruff, mypy, numpy or
rerun-sdk never fails a submission by surprise. This script is the other half: in a fresh temporary
venv it installs the project with no lock and every tool at its newest release (the exact dev pins of
``pyproject.toml`` lifted), prints which packages moved against the lock, then runs ``ruff check``,
``tools/typecheck.py`` and the README's test command. Fix what broke, then ``python tools/lock.py``.

Run: ``python tools/check_latest.py [--keep DIR] [pytest args...]`` (several minutes: a full install and
the whole suite). Exit status: 0 when every check passed.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "ci.lock"
DEV_TOOLS = ("pytest", "pytest-xdist", "hypothesis", "ruff", "mypy", "uv", "scipy")
PIN = re.compile(r"^([A-Za-z0-9_.\-]+)==([^\s;]+)")


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def read_pins(text: str) -> dict[str, str]:
    """name -> version of every ``name==version`` line (a lock file or ``pip freeze``)."""
    pins = {}
    for line in text.splitlines():
        m = PIN.match(line.strip())
        if m:
            pins[_canonical(m.group(1))] = m.group(2)
    return pins


def moved(locked: dict[str, str], newest: dict[str, str]) -> list[tuple[str, str, str]]:
    """(package, locked, newest) for every package whose version differs or that is on one side only."""
    names = sorted(set(locked) | set(newest))
    return [(n, locked.get(n, "-"), newest.get(n, "-")) for n in names if locked.get(n) != newest.get(n)]


def _run(step: str, cmd: list[str], env: dict[str, str]) -> bool:
    print(f"\n== {step}: {' '.join(cmd)}", flush=True)
    ok = subprocess.run(cmd, cwd=ROOT, env=env, check=False).returncode == 0
    print(f"== {step}: {'passed' if ok else 'FAILED'}", flush=True)
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--keep", type=Path, help="build the venv here and keep it (default: a temp folder)")
    parser.add_argument("pytest_args", nargs="*", help="extra arguments for pytest")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="mrd-latest-") as tmp:
        venv = args.keep or Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True)
        py = str(venv / "bin" / "python")
        path = f"{venv / 'bin'}{os.pathsep}{os.environ['PATH']}"
        env = {**os.environ, "VIRTUAL_ENV": str(venv), "PATH": path}
        pip = [py, "-m", "pip", "install", "-q", "--upgrade"]
        subprocess.run([*pip, "pip"], check=True, env=env)
        # the project with its runtime ranges, then every dev tool at its newest release (pins lifted)
        subprocess.run([*pip, "-e", f"{ROOT}[peers,cluster,catalog]"], check=True, env=env)
        subprocess.run([*pip, *DEV_TOOLS], check=True, env=env)
        freeze = subprocess.run([py, "-m", "pip", "freeze", "--exclude-editable"], check=True, env=env,
                                capture_output=True, text=True).stdout
        changes = moved(read_pins(LOCK.read_text()), read_pins(freeze))
        print(f"\n{len(changes)} package(s) differ from {LOCK.relative_to(ROOT)}:")
        print(f"{'package':<28}{'lock':<16}newest")
        for name, old, new in changes:
            print(f"{name:<28}{old:<16}{new}")
        results = {
            "ruff": _run("ruff", [py, "-m", "ruff", "check", "."], env),
            "mypy": _run("mypy", [py, "tools/typecheck.py"], env),
            # the README's test command (one worker per CPU), plus any given arguments
            "pytest": _run("pytest", [py, "-m", "pytest", "-n", "auto", *args.pytest_args], env),
        }
    print("\nsummary: " + ", ".join(f"{k} {'passed' if v else 'FAILED'}" for k, v in results.items()))
    return 0 if all(results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
