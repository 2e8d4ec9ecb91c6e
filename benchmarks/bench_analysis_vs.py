"""``mrd analyze`` against an earlier commit's, on the same recordings: the issue-11 speed check.

    python benchmarks/bench_analysis_vs.py [--base 40b215e] [--repeats 5] [--batch-seeds 2]

The earlier code (default: the commit before the fast loader) is checked out into a temporary git
worktree; its ``mrd/`` gets links to its ``analysis/``, ``recorders/`` and ``datasets/`` so that it
imports as a package without being installed. Two corpora are made once with the *base* tree's recorder
(its schema is one both readers take; the base reader refuses the newer schema 2):

* ``small``: 1,000 small standard-detail runs (20 paper scenes, copied round-robin);
* ``batch``: an ``mrd batch`` folder (paper + deadlock scenes x {mrdstar, naive} x seeds, summary detail).

The same two corpora are then made again with this tree's recorder (schema 2) and analysed by this tree
alone: rows marked "schema 2", without a base to compare (what a user of this tree reads today).

Each case runs the real CLI in a subprocess (``mrd analyze DIR`` with PYTHONPATH set to one tree, output
discarded), base and new interleaved, alternating which goes first. It reports CPU time (the child's
user + system from getrusage, so a process pool's workers count) and wall time, medians, the spread,
and the base / new ratio. Same files, same command, same output (checked: the JSON of both is equal
after sorting runs), so the two sides do the same work.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_BASE = "40b215e"
"""The last commit before the fast loader."""


def _worktree(rev: str, where: Path) -> Path:
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "-f", str(where), rev],
                   check=True, capture_output=True)  # fmt: skip
    for name in ("analysis", "recorders", "datasets"):
        link = where / "mrd" / name
        if not link.exists():
            link.symlink_to(Path("..") / name)
    return where


def _corpora(root: Path, seeds: int, tree: Path) -> dict[str, Path]:
    """The two corpora, recorded by ``tree``'s own code (the base's recorder writes the schema both
    readers take)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    small = root / "small"
    code = (
        "import shutil, sys; from pathlib import Path\n"
        "from mrd.recorders.base import record_run\n"
        "from mrd.recorders.rerun_recorder import RerunRecorder\n"
        "try:\n"
        "    from mrd.scenario_files import list_scenarios, load_scenario\n"
        "except ImportError:  # before the readers left mrd.scenario\n"
        "    from mrd.scenario import list_scenarios, load_scenario\n"
        "from mrd.simulate import iter_run\n"
        "out = Path(sys.argv[1]); src = out.parent / 'src'; src.mkdir(parents=True); out.mkdir()\n"
        "small = lambda m: load_scenario(m).width * load_scenario(m).height <= 32 * 32\n"
        "names = [m for m in list_scenarios('paper') if small(m)][:20]\n"
        "orig = []\n"
        "for name in names:\n"
        "    p = src / (name.replace('/', '_') + '.rrd')\n"
        "    record_run(iter_run(load_scenario(name), 'mrdstar'), RerunRecorder(p)); orig.append(p)\n"
        "for i in range(1000):\n"
        "    f = orig[i % len(orig)]; shutil.copy(f, out / f'{i:05d}-{f.name}')\n"
    )  # the scenes of bench_analysis.small_scenes(20), written out: the base tree may lack that module
    subprocess.run([sys.executable, "-c", code, str(small / "runs")], env=env, cwd=tree, check=True)
    spec = root / "batch.toml"
    spec.write_text(
        'scenarios = ["paper", "deadlock"]\nplanners = ["mrdstar", "naive"]\n'
        f'seeds = {list(range(seeds))}\ndetail = "summary"\n'
    )
    cli = [sys.executable, "-c", "from mrd.cli import main; main()"]
    batch = [*cli, "batch", str(spec), "--out", str(root / "batch"), "-j", "2"]
    subprocess.run(batch, env=env, cwd=tree, check=True, capture_output=True)
    return {"small": small / "runs", "batch": root / "batch" / "runs"}


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(tree: Path, args: list[str]) -> tuple[float, float, str]:
    """One CLI call in ``tree``'s code; paths in ``args`` must be absolute."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    c0, t0 = _child_cpu(), time.perf_counter()
    # cwd = the tree: ``python -c`` puts the working directory first on sys.path
    r = subprocess.run([sys.executable, "-c", "from mrd.cli import main; main()", *args], env=env, cwd=tree,
                       check=True, capture_output=True, text=True)  # fmt: skip
    return _child_cpu() - c0, time.perf_counter() - t0, r.stdout


def _same_json(a: str, b: str) -> bool:
    def norm(text: str) -> object:
        doc = json.loads(text)
        doc.get("runs", []).sort(key=lambda r: str(r.get("run")))
        return doc

    return norm(a) == norm(b)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=DEFAULT_BASE)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch-seeds", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="mrd-bench-") as d:
        root = Path(d)
        base = _worktree(args.base, root / "base")
        try:
            data = _corpora(root / "data", args.batch_seeds, base)
            data2 = _corpora(root / "data2", args.batch_seeds, REPO)
            small, batch = str(data["small"]), str(data["batch"])
            cases = {
                "analyze small runs (table)": ["analyze", small],
                "analyze batch folder (table)": ["analyze", batch],
                "analyze batch folder --format json": ["analyze", batch, "--format", "json"],
            }
            new_only = {
                "schema 2: analyze small runs (table)": ["analyze", str(data2["small"])],
                "schema 2: analyze batch folder (table)": ["analyze", str(data2["batch"])],
            }
            trees = {"base": base, "new": REPO}
            print(f"base = {args.base}, new = this tree; CPU s (child user+sys) and wall s, median of "
                  f"{args.repeats} (min-max), interleaved")  # fmt: skip
            print("| case | base CPU | new CPU | CPU ratio | base wall | new wall | runs/CPU-s new |")
            print("|---|---:|---:|---:|---:|---:|---:|")
            for name, argv in cases.items():
                res: dict[str, list[tuple[float, float]]] = {k: [] for k in trees}
                outs: dict[str, str] = {}
                for r in range(args.repeats):
                    for k in list(trees) if r % 2 == 0 else list(trees)[::-1]:
                        cpu, wall, out = _run(trees[k], argv)
                        res[k].append((cpu, wall))
                        outs[k] = out
                if "json" in argv and not _same_json(outs["base"], outs["new"]):
                    print(f"WARNING: {name}: the two JSON outputs differ")
                runs = len(list(Path(argv[1]).glob("*.rrd")))
                med = {k: (statistics.median(c for c, _ in v), statistics.median(w for _, w in v))
                       for k, v in res.items()}  # fmt: skip
                spread = {k: f"{min(c for c, _ in v):.2f}-{max(c for c, _ in v):.2f}" for k, v in res.items()}
                b, n = med["base"], med["new"]
                sb, sn = spread["base"], spread["new"]
                cells = [f"{name}, {runs} runs", f"{b[0]:.2f} ({sb})", f"{n[0]:.2f} ({sn})",
                         f"{b[0] / n[0]:.2f}x", f"{b[1]:.2f}", f"{n[1]:.2f}", f"{runs / n[0]:.0f}"]
                print("| " + " | ".join(cells) + " |")
            for name, argv in new_only.items():
                timed = [_run(REPO, argv)[:2] for _ in range(args.repeats)]
                runs = len(list(Path(argv[1]).glob("*.rrd")))
                c = statistics.median(t[0] for t in timed)
                w = statistics.median(t[1] for t in timed)
                lo, hi = min(t[0] for t in timed), max(t[0] for t in timed)
                cells = [f"{name}, {runs} runs", "-", f"{c:.2f} ({lo:.2f}-{hi:.2f})", "-", "-", f"{w:.2f}"]
                print("| " + " | ".join([*cells, f"{runs / c:.0f}"]) + " |")
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(base)],
                           capture_output=True)  # fmt: skip
            shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
