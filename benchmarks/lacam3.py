"""LaCAM3 (Okumura, AAMAS-24; github.com/Kei18/lacam3, MIT) as a benchmark-only reference solver.

Never a dependency of mrd, never committed: this script builds LaCAM3 from a source tree you provide with
cmake and the system C++ compiler into a cache folder outside the package, runs it on a MovingAI map +
scen + N and reads its ``result.txt`` with ``mrd.plan_formats.parse_lacam``.

Sources (``--source DIR`` or ``$LACAM3_SRC``; default ``<cache>/src/lacam3``)::

    git clone --recursive https://github.com/Kei18/lacam3 ~/.cache/mrd-benchmarks/lacam3/src/lacam3

(the ``third_party/argparse`` submodule is needed). Cache folder: ``$MRD_BENCH_CACHE`` or
``${XDG_CACHE_HOME:-~/.cache}/mrd-benchmarks``; builds go to ``<cache>/lacam3/build-4`` and ``build-8``.

Connectivity: LaCAM3 itself is **4-connected** (its ``Graph`` links N, E, S, W). ``--connectivity 8``
builds a variant in which this script adds, to a copy of the sources, the four diagonal edges where both
orthogonal neighbours are free (no corner cutting, MovingAI's rule and mrd's default) and widens PIBT's
candidate array from 5 to 9. LaCAM3 checks vertex and swap conflicts only, so its 8-connected plans may
cross diagonals; the sweep validates them with ``mrd.validate`` and counts that.

Timing: LaCAM3 is anytime (LaCAM*: it keeps refining until its time limit unless it proves optimality),
so its full run takes about ``--time-limit`` wall seconds on every hard instance. ``--no-star`` stops at
the first solution: that run's CPU time is LaCAM3's *solve time* here. CPU time is the child's
``getrusage(RUSAGE_CHILDREN)`` (all its threads), bounded by ``RLIMIT_CPU``.

Run: ``python benchmarks/lacam3.py --map M.map --scen S.scen -N 100 [--connectivity 4|8] [--no-star]``;
``--build-only`` just builds. Missing sources or cmake: one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from mrd.plan_formats import Plan, parse_lacam

CLONE = "git clone --recursive https://github.com/Kei18/lacam3"


class Lacam3Unavailable(Exception):
    """LaCAM3 cannot be built here (no sources, no cmake/compiler, a failed build): one line why."""


def cache_root() -> Path:
    given = os.environ.get("MRD_BENCH_CACHE")
    if given:
        return Path(given)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "mrd-benchmarks"


def default_source() -> Path:
    return Path(os.environ.get("LACAM3_SRC") or cache_root() / "lacam3" / "src" / "lacam3")


# The 8-connected variant: edits on a copy of LaCAM3's sources (graph.cpp's edge loop, pibt.hpp's array).
_EDGE_ANCHOR = "      // down\n"
_DIAGONALS = """      // diagonals, no corner cutting (added by mrd's benchmarks/lacam3.py)
      for (int dy = -1; dy <= 1; dy += 2) {
        for (int dx = -1; dx <= 1; dx += 2) {
          int nx = x + dx, ny = y + dy;
          if (nx < 0 || nx >= width || ny < 0 || ny >= height) continue;
          auto u = U[width * ny + nx];
          if (u == nullptr || U[width * y + nx] == nullptr || U[width * ny + x] == nullptr) continue;
          v->neighbor.push_back(u);
        }
      }
"""


def _patch_8(tree: Path) -> None:
    graph = tree / "lacam3" / "src" / "graph.cpp"
    text = graph.read_text()
    if text.count(_EDGE_ANCHOR) != 1:
        raise Lacam3Unavailable(f"{graph}: not the LaCAM3 version this script knows how to make 8-connected")
    graph.write_text(text.replace(_EDGE_ANCHOR, _DIAGONALS + _EDGE_ANCHOR))
    pibt = tree / "lacam3" / "include" / "pibt.hpp"
    text = pibt.read_text()
    if text.count("std::array<Vertex *, 5>") != 1:
        raise Lacam3Unavailable(f"{pibt}: not the LaCAM3 version this script knows how to make 8-connected")
    pibt.write_text(text.replace("std::array<Vertex *, 5>", "std::array<Vertex *, 9>"))
    (tree / "lacam3" / "src" / "pibt.cpp").write_text(
        (tree / "lacam3" / "src" / "pibt.cpp")
        .read_text()
        .replace("std::array<Vertex *, 5>", "std::array<Vertex *, 9>")
    )


def build(connectivity: int = 4, source: Path | None = None, quiet: bool = True) -> Path:
    """The LaCAM3 ``main`` binary for ``connectivity`` (built once into the cache)."""
    src = source or default_source()
    if not (src / "CMakeLists.txt").is_file() or not (src / "main.cpp").is_file():
        raise Lacam3Unavailable(
            f"no LaCAM3 sources at {src}: get them with `{CLONE} {src}` (or set LACAM3_SRC)"
        )
    if not (src / "third_party" / "argparse" / "CMakeLists.txt").is_file():
        raise Lacam3Unavailable(
            f"{src}/third_party/argparse is empty: run `git -C {src} submodule update --init`"
        )
    if shutil.which("cmake") is None:
        raise Lacam3Unavailable(
            "cmake is not installed (LaCAM3 builds with cmake >= 3.16 and a C++17 compiler)"
        )
    out = cache_root() / "lacam3" / f"build-{connectivity}"
    binary = out / "build" / "main"
    if binary.is_file():
        return binary
    tree = out / "tree"
    if tree.exists():
        shutil.rmtree(tree)
    shutil.copytree(src, tree, ignore=shutil.ignore_patterns(".git", "build"))
    if connectivity == 8:
        _patch_8(tree)
    log = out / "build.log"
    steps = (
        ["cmake", "-S", str(tree), "-B", str(out / "build"), "-DCMAKE_BUILD_TYPE=Release"],
        ["cmake", "--build", str(out / "build"), "--target", "main", "-j", "2"],
    )
    with log.open("w") as fh:
        for cmd in steps:
            done = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, check=False)
            if done.returncode != 0:
                raise Lacam3Unavailable(f"building LaCAM3 failed ({' '.join(cmd[:2])}): see {log}")
    if not binary.is_file():
        raise Lacam3Unavailable(f"the LaCAM3 build made no {binary}: see {log}")
    return binary


def source_commit(source: Path | None = None) -> str:
    """The sources' git commit if known (a ``COMMIT`` file or ``git rev-parse``), else ``?``."""
    src = source or default_source()
    if (src / "COMMIT").is_file():
        return (src / "COMMIT").read_text().strip()
    done = subprocess.run(
        ["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True, check=False
    )
    return done.stdout.strip() if done.returncode == 0 else "?"


@dataclass(frozen=True)
class Lacam3Result:
    status: str
    """``solved``, ``failed`` (LaCAM3 found no solution in its time limit) or ``timeout`` (RLIMIT_CPU)."""
    cpu_s: float
    """CPU seconds of the whole child process (all threads): map and scen parsing included."""
    plan: Plan | None = None
    info: dict[str, str] = field(default_factory=dict)

    @property
    def soc(self) -> int | None:
        return int(self.info["soc"]) if "soc" in self.info else None

    @property
    def makespan(self) -> int | None:
        return int(self.info["makespan"]) if "makespan" in self.info else None


def _limit_cpu(seconds: int) -> None:
    resource.setrlimit(resource.RLIMIT_CPU, (seconds, seconds + 1))


def solve(
    map_path: Path,
    scen_path: Path,
    agents: int,
    *,
    connectivity: int = 4,
    time_limit_s: int = 10,
    star: bool = True,
    cpu_limit_s: int = 120,
    seed: int = 0,
    source: Path | None = None,
    extra: tuple[str, ...] = (),
) -> Lacam3Result:
    """Run LaCAM3 once; CPU via ``RUSAGE_CHILDREN`` around this child only (children are waited for)."""
    binary = build(connectivity, source)
    with tempfile.TemporaryDirectory(prefix="mrd-lacam3-") as tmp:
        out = Path(tmp) / "result.txt"
        cmd = [str(binary), "-m", str(map_path), "-i", str(scen_path), "-N", str(agents),
               "-s", str(seed), "-t", str(time_limit_s), "-o", str(out), "-v", "0"]  # fmt: skip
        if not star:
            cmd.append("--no-star")
        cmd.extend(extra)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        done = subprocess.run(cmd, capture_output=True, text=True, check=False,
                              preexec_fn=lambda: _limit_cpu(cpu_limit_s))  # fmt: skip
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if done.returncode < 0 or not out.is_file():
            why = "timeout" if done.returncode in (-24, -9) else "failed"
            return Lacam3Result(why, cpu, info={"stderr": done.stderr[-300:], "rc": str(done.returncode)})
        text = out.read_text()
    info_only = {
        k: v for k, _, v in (ln.partition("=") for ln in text.splitlines() if "=" in ln and ":(" not in ln)
    }
    if info_only.get("solved") != "1":
        return Lacam3Result("failed", cpu, info=info_only)
    plan = parse_lacam(text, "result.txt")
    return Lacam3Result("solved", cpu, plan, dict(plan.info))


def main() -> int:
    ap = argparse.ArgumentParser(description="Build and run LaCAM3 (benchmark-only tool).")
    ap.add_argument("--map", type=Path)
    ap.add_argument("--scen", type=Path)
    ap.add_argument("-N", "--agents", type=int, default=10)
    ap.add_argument("--connectivity", type=int, choices=(4, 8), default=4)
    ap.add_argument("--time-limit", type=int, default=10, help="LaCAM3's own (wall-clock) limit, seconds")
    ap.add_argument("--cpu-limit", type=int, default=120, help="RLIMIT_CPU of the child, seconds")
    ap.add_argument(
        "--no-star", action="store_true", help="stop at the first solution (no LaCAM* refinement)"
    )
    ap.add_argument(
        "--source", type=Path, default=None, help="LaCAM3 source tree (default: $LACAM3_SRC or cache)"
    )
    ap.add_argument("--build-only", action="store_true")
    args = ap.parse_args()
    try:
        binary = build(args.connectivity, args.source)
        if args.build_only:
            print(binary)
            return 0
        if args.map is None or args.scen is None:
            print("error: give --map and --scen (or --build-only)", file=sys.stderr)
            return 2
        res = solve(args.map, args.scen, args.agents, connectivity=args.connectivity,
                    time_limit_s=args.time_limit, star=not args.no_star, cpu_limit_s=args.cpu_limit,
                    source=args.source)  # fmt: skip
    except Lacam3Unavailable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    keys = ("soc", "soc_lb", "makespan", "makespan_lb", "comp_time", "comp_time_initial_solution")
    shown = " ".join(f"{k}={res.info[k]}" for k in keys if k in res.info)
    print(f"{res.status} cpu_s={res.cpu_s:.3f} {shown}")
    return 0 if res.status == "solved" else 1


if __name__ == "__main__":
    sys.exit(main())
