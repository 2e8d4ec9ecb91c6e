"""Start-up cost of ``mrd`` commands: CPU seconds of a whole ``mrd ...`` process, and the heavy libraries
each command imports.

Run: ``python benchmarks/bench_startup.py [--repeats 5] [--baseline DIR] [--python-only]``.

Every sample is a fresh ``python -c`` process that calls the console entry (``mrd.__main__.main``) with
the command line, the way the installed ``mrd`` script does; its CPU time (user + system, this child and
the children it reaped: ``mrd analyze`` runs in a forked child) comes from ``getrusage(RUSAGE_CHILDREN)``
around it, so it does not depend on what else shares the machine. ``--baseline DIR`` puts another checkout
of the repository (``git archive <commit> | tar -x -C /tmp/base``) first on ``PYTHONPATH`` and measures
it interleaved with this one (A, B, A, B, ...): medians, spread (min-max) and the ratio come from the same
run. The numba cache on disk is warm (run ``mrd run paper/demo`` once first); a fixture recording of
``paper/demo`` is written once into a temporary folder. A markdown table goes to stdout. The module
columns come from one extra run per command with ``MRD_NO_FORK=1`` (everything in one process).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numba", "rerun", "pandas", "pyarrow", "matplotlib", "scipy")

CHILD = """
import json, os, sys
sys.argv = ["mrd", *json.loads(sys.argv[1])]
try:
    from mrd.__main__ import main
    main()
except SystemExit:
    pass
finally:
    if os.environ.get("MRD_BENCH_MODULES"):
        with open(os.environ["MRD_BENCH_MODULES"], "w") as fh:
            json.dump([m for m in HEAVY if m in sys.modules], fh)
""".replace("HEAVY", repr(HEAVY))


def commands(rrd: Path) -> list[tuple[str, list[str]]]:
    return [
        ("mrd --version", ["--version"]),
        ("mrd --help", ["--help"]),
        ("mrd run --help", ["run", "--help"]),
        ("mrd analyze --help", ["analyze", "--help"]),
        ("mrd view --help", ["view", "--help"]),
        ("mrd serve --help", ["serve", "--help"]),
        ("mrd scenarios", ["scenarios"]),
        ("mrd analyze demo.rrd", ["analyze", str(rrd)]),
        ("mrd run paper/demo", ["run", "paper/demo"]),
    ]


def _env(tree: Path | None, extra: dict[str, str] | None = None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("MRD_NO_FORK", "MRD_BENCH_MODULES")}
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.update(extra or {})
    return env


def cpu_of(argv: list[str], env: dict[str, str], cwd: Path) -> float:
    """CPU seconds of one ``mrd`` process (and the children it waited for)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(argv)], env=env, cwd=cwd,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, check=False)  # fmt: skip
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"mrd {' '.join(argv)} failed ({r.returncode}): {r.stderr[-2000:]}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def modules_of(argv: list[str], env: dict[str, str], cwd: Path) -> list[str]:
    out = cwd / "modules.json"
    subprocess.run([sys.executable, "-c", CHILD, json.dumps(argv)], env={**env, "MRD_NO_FORK": "1",
                   "MRD_BENCH_MODULES": str(out)}, cwd=cwd, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=False)  # fmt: skip
    found: list[str] = json.loads(out.read_text())
    return found


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline", type=Path, default=None, help="another checkout, measured interleaved")
    args = ap.parse_args()
    trees: list[tuple[str, Path]] = [("this", REPO)]
    if args.baseline is not None:
        trees.insert(0, ("baseline", args.baseline.resolve()))
    with tempfile.TemporaryDirectory(prefix="mrd-bench-startup-") as tmp:
        cwd = Path(tmp)
        rrd = cwd / "demo.rrd"
        subprocess.run([sys.executable, "-m", "mrd", "record", "paper/demo", "-o", str(rrd)], env=_env(REPO),
                       cwd=cwd, check=True, capture_output=True)  # fmt: skip
        cmds = commands(rrd)
        cpu: dict[tuple[str, str], list[float]] = {}
        for _ in range(args.repeats):
            for label, argv in cmds:
                for name, tree in trees:
                    cpu.setdefault((name, label), []).append(cpu_of(argv, _env(tree), cwd))
        mods = {
            (name, label): modules_of(argv, _env(tree), cwd) for label, argv in cmds for name, tree in trees
        }
    head = "| command | " + " | ".join(f"{n} CPU s (median, min-max) | {n} imports" for n, _ in trees)
    if len(trees) == 2:
        head += " | ratio this/baseline"
    print(f"CPU per process, {args.repeats} interleaved repeats; Python {sys.version.split()[0]}\n")
    print(head + " |")
    print("|" + "---|" * (1 + 2 * len(trees) + (len(trees) == 2)))
    for label, _ in cmds:
        cells = []
        for name, _ in trees:
            xs = cpu[(name, label)]
            cells.append(f"{statistics.median(xs):.2f} ({min(xs):.2f}-{max(xs):.2f})")
            cells.append(", ".join(mods[(name, label)]) or "-")
        if len(trees) == 2:
            ratio = statistics.median(cpu[("this", label)]) / statistics.median(cpu[("baseline", label)])
            cells.append(f"{ratio:.2f}")
        print(f"| `{label}` | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
