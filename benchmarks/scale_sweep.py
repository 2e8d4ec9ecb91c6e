"""Scale sweep: mrdstar beside LaCAM3 and pymapf's PIBT on the shared MovingAI maps, up to 1,000 agents.

Run: ``nice -n 10 python benchmarks/scale_sweep.py [--quick] [--connectivity 8|4] [--cpu-limit S]``
(``--quick``: a few minutes; the default is the full sweep). Needs the ``peers`` extra for PIBT and LaCAM3
sources for ``benchmarks/lacam3.py`` (it says how to get them; without them the LaCAM3 columns say
``unavailable``). Maps and scens are read from ``../shared/benchmarks/movingai`` (``--movingai DIR``).

**Not the same problem.** LaCAM3 and PIBT solve the *full-knowledge* problem *offline*: one central
search over the joint configuration with the whole map known, then the plan is executed. mrdstar solves
the *online* one: every robot replans with D* Lite each step from what it has sensed, conflicts are
resolved locally by priority, with joint escape plans only for stuck groups; it is built for unknown
terrain (in these MovingAI instances every obstacle happens to be known from the start, as in the scen).
The comparison is how close the online planner gets, in quality and CPU, to the offline state of the art.

Per instance (map, the first N rows of ``<map>-random-1.scen``; unit costs, no corner cutting; 8-connected
by default, LaCAM3 then in the 8-connected variant that ``benchmarks/lacam3.py`` builds) and solver:

* ``solved``: every robot at its goal at the end **and** 0 collisions by ``mrd.validate`` (every plan,
  ours and the peers', is validated from positions alone; the peers do not check diagonal crossings).
* ``SoC/LB``, ``mks/LB``: sum of costs and makespan (a robot's cost is the step it last arrived at its
  goal) over their lower bounds: the sum and the maximum of each robot's solo breadth-first distance in
  the same move model (unit steps; the scen's ``optimal_length`` is an octile length, not a step count).
  Shown whenever every robot ends home, also for a plan with collisions (then ``solved`` says so).
* ``esc``: escapes started (mrdstar), ``group``: the largest escape group, ``coll``: collisions.
* ``CPU s``: mrdstar and PIBT: ``time.process_time`` around the solve inside a child process (imports,
  map parsing and, for mrdstar, loading its compiled kernels on a tiny run outside; ``proc s`` is the
  whole child's CPU). LaCAM3 runs single-threaded
  (``--no-multi-thread``) and stops at its first solution (``--no-star``); its ``proc s`` is the whole
  process's CPU (``getrusage(RUSAGE_CHILDREN)``: parsing and distance tables included) and is the LaCAM3
  time the ratios and the acceptance use; its ``CPU s`` column is its own ``comp_time``, a *wall* clock
  around its search, shown for reference only (on a loaded machine it overstates LaCAM3's time).
  ``lacam3*`` (full sweep only) is LaCAM3's default anytime run (LaCAM*, refiners, threads) for
  ``--anytime`` wall seconds: its quality only; its time is the limit by construction.
* Every run is a child with an ``RLIMIT_CPU`` bound (``--cpu-limit``); a run that hits it is ``timeout``:
  no ratio is computed from a timeout. No wall-clock limit decides anything (LaCAM3's own ``-t`` is
  wall-clock but set far above what its first solution needs; if it ever fires, that is ``failed``).

Ratios: mrdstar CPU / LaCAM3 process CPU, / LaCAM3's own (wall) clock, / PIBT CPU. Growth: the
least-squares slope of log(mrdstar CPU per step) on log N per map (1.0 = time per step linear in N).
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
SHARED = HERE.parents[1] / "shared" / "benchmarks" / "movingai"
WAREHOUSE = "warehouse-10-20-10-2-1"
FULL: dict[str, tuple[int, ...]] = {
    "random-32-32-10": (50, 100, 200, 400),
    "room-32-32-4": (50, 100, 200, 300),
    "maze-32-32-2": (25, 50, 100),
    "den312d": (100, 200, 400, 1000),
    WAREHOUSE: (100, 200, 400),
}
QUICK: dict[str, tuple[int, ...]] = {
    "random-32-32-10": (50, 100),
    "room-32-32-4": (50,),
    "maze-32-32-2": (25,),
    "den312d": (100, 200),
    WAREHOUSE: (100,),
}
SOLVERS = ("mrdstar", "lacam3", "lacam3*", "pibt")


def paths_of(name: str) -> tuple[Path, Path]:
    return SHARED / "maps" / f"{name}.map", SHARED / "scen" / f"{name}-random-1.scen"


def scenario(name: str, agents: int, connectivity: int) -> Any:
    from mrd.scenario_files import movingai_scenario

    m, s = paths_of(name)
    return movingai_scenario(m, s, agents, connectivity=connectivity, max_steps=None)


def arrivals(paths: list[list[tuple[int, int]]], goals: list[tuple[int, int]]) -> list[int]:
    """Per robot, the step after which it stays on its goal (its cost); -1 if it ends off its goal."""
    out = []
    for p, g in zip(paths, goals, strict=True):
        if tuple(p[-1]) != tuple(g):
            out.append(-1)
            continue
        t = len(p) - 1
        while t > 0 and tuple(p[t - 1]) == tuple(g):
            t -= 1
        out.append(t)
    return out


def judge(sc: Any, paths: list[list[tuple[int, int]]]) -> dict[str, Any]:
    """Positions only: collisions (mrd.validate), all home, SoC and makespan."""
    from mrd.validate import validate

    goals = [r.goal for r in sc.robots]
    report = validate(paths, sc.obstacles(), sc.model)
    arr = arrivals(paths, goals)
    home = sum(1 for a in arr if a >= 0)
    out: dict[str, Any] = {"collisions": report.collisions(), "violations": len(report.violations),
                           "home": home, "agents": len(goals)}  # fmt: skip
    if home == len(goals):
        out["soc"], out["makespan"] = sum(arr), max(arr)
    return out


# ---- workers (one child process per run, RLIMIT_CPU set by the parent) --------------------------------
def work_mrdstar(name: str, agents: int, connectivity: int) -> dict[str, Any]:
    from mrd.simulate import run

    sc = scenario(name, agents, connectivity)
    warm_up_mrdstar(connectivity)
    t0 = time.process_time()
    res = run(sc, "mrdstar", plans=False)
    cpu = time.process_time() - t0
    starts = [e for s in res.steps for e in s.escapes if e.action == "start"]
    groups = [len(e.group) for s in res.steps for e in s.escapes if e.action in ("start", "replan")]
    failed = sum(1 for s in res.steps for e in s.escapes if e.action == "failed")
    out = judge(sc, res.trajectories)
    out.update(status=res.end.status, steps=res.end.steps, cpu_s=cpu, escapes=len(starts),
               group=max(groups, default=0), failed_escapes=failed, max_steps=sc.max_steps)  # fmt: skip
    return out


def warm_up_mrdstar(connectivity: int) -> None:
    """Load every compiled kernel mrdstar may use (numba's cache is read on a function's first call, a
    fixed ~1 s per process that is not the solve: like imports, it stays in ``proc s`` only)."""
    import numpy as np

    from mrd import joint_bfs
    from mrd.simulate import run

    run(scenario("empty-8-8", 4, connectivity), "mrdstar", plans=False)
    ptr, idx = np.array([0, 1, 2], dtype=np.int64), np.array([1, 0], dtype=np.int64)
    joint_bfs.DistTable(0, ptr, idx, 99)[1]
    joint_bfs.compiled_bfs()(0, ptr, idx, 99)


def work_pymapf(name: str, agents: int, connectivity: int, planner: str = "pymapf-pibt") -> dict[str, Any]:
    """pymapf's solver with no time limit of its own (its default is 10 s of wall clock): RLIMIT_CPU."""
    from mrd.peers.pymapf_adapter import solve_with_pymapf

    sc = scenario(name, agents, connectivity)
    t0 = time.process_time()
    solve = solve_with_pymapf(sc, planner, time_limit=None)
    cpu = time.process_time() - t0
    out: dict[str, Any] = {"status": solve.status, "cpu_s": cpu, "detail": solve.detail}
    if solve.status == "solved":
        out.update(judge(sc, [list(p) for p in solve.paths]))
    return out


WORKERS = {
    "mrdstar": work_mrdstar,
    "pibt": work_pymapf,
    **{p: lambda m, n, c, p=p: work_pymapf(m, n, c, p) for p in ("pymapf-pibt", "pymapf-lacam", "pymapf-pp")},
}


def spawn(solver: str, name: str, agents: int, connectivity: int, cpu_limit: int) -> dict[str, Any]:
    """One worker in a child with RLIMIT_CPU; ``timeout`` if the bound killed it."""

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_CPU, (cpu_limit, cpu_limit + 5))

    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--worker",
        solver,
        name,
        str(agents),
        str(connectivity),
    ]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(cmd, capture_output=True, text=True, check=False, preexec_fn=limit)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode in (-24, -9) or (done.returncode != 0 and proc >= cpu_limit):
        return {"status": "timeout", "cpu_s": None, "proc_s": proc}
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["?"])[-1]
        return {"status": "error", "cpu_s": None, "proc_s": proc, "detail": tail}
    out: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    out["proc_s"] = proc
    return out


def run_lacam3(name: str, agents: int, connectivity: int, cpu_limit: int, anytime: int) -> dict[str, Any]:
    import lacam3

    m, s = paths_of(name)
    sc = scenario(name, agents, connectivity)
    try:
        if anytime:
            res = lacam3.solve(m, s, agents, connectivity=connectivity, time_limit_s=anytime,
                               cpu_limit_s=cpu_limit)  # fmt: skip
        else:
            res = lacam3.solve(m, s, agents, connectivity=connectivity, time_limit_s=max(60, cpu_limit),
                               star=False, cpu_limit_s=cpu_limit, extra=("--no-multi-thread",))  # fmt: skip
    except lacam3.Lacam3Unavailable as exc:
        return {"status": "unavailable", "cpu_s": None, "detail": str(exc)}
    out: dict[str, Any] = {"status": res.status, "proc_s": res.cpu_s}
    out["cpu_s"] = float(res.info["comp_time"]) / 1000 if "comp_time" in res.info else None
    if res.plan is not None:
        out.update(judge(sc, [list(p) for p in res.plan.paths]))
        out["lacam_soc_lb"] = res.info.get("soc_lb")
    return out


# ---- lower bounds --------------------------------------------------------------------------------------
def lower_bounds(name: str, agents: int, connectivity: int) -> list[int]:
    """Each robot's solo breadth-first distance (unit steps) in the run's move model."""
    sc = scenario(name, agents, connectivity)
    blocked = sc.obstacles()
    w = blocked.shape[1]
    nbrs = sc.model.neighbours(blocked)
    out = []
    for r in sc.robots:
        goal, start = r.goal[1] * w + r.goal[0], r.start[1] * w + r.start[0]
        dist = np.full(blocked.size, -1, dtype=np.int64)
        dist[goal] = 0
        frontier = [goal]
        while frontier and dist[start] < 0:
            nxt = []
            for c in frontier:
                d = dist[c] + 1
                for t in nbrs[c]:  # moves are symmetric in every model mrd has
                    if dist[t] < 0:
                        dist[t] = d
                        nxt.append(t)
            frontier = nxt
        out.append(int(dist[start]))
    return out


# ---- the table -------------------------------------------------------------------------------------------
@dataclass
class Row:
    name: str
    agents: int
    solver: str
    r: dict[str, Any]


def solved(r: dict[str, Any]) -> bool:
    return r.get("home") == r.get("agents") and r.get("collisions", 1) == 0 and "soc" in r


def fmt(v: float | None, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def cell_status(r: dict[str, Any]) -> str:
    if r["status"] in ("timeout", "unavailable", "error"):
        return r["status"]
    if solved(r):
        return "yes"
    if "home" in r:
        why = f"{r['home']}/{r['agents']} home" if r["home"] < r["agents"] else "home"
        return why + (f", {r['collisions']} coll" if r.get("collisions") else "")
    return r["status"]


def ratio(me: dict[str, Any], other: dict[str, Any], key: str = "cpu_s") -> str:
    """mrdstar's CPU over the peer's ``key``; never a ratio from a timeout."""
    if me.get("status") == "timeout":
        return "timeout"
    if other.get("status") == "timeout":
        return "peer timeout"
    a, b = me.get("cpu_s"), other.get(key)
    return "-" if a is None or not b else f"{a / b:.2f}"


def print_tables(
    rows: list[Row], lbs: dict[tuple[str, int], list[int]], args: argparse.Namespace
) -> dict[str, float]:
    print(f"\n## Scale sweep ({args.connectivity}-connected, unit cost, no corner cutting; RLIMIT_CPU "
          f"{args.cpu_limit} s per run)\n")  # fmt: skip
    print("LaCAM3 and PIBT solve the full-knowledge problem offline (one central search, whole map known);")
    print("mrdstar solves the online one (each robot replans each step from what it sensed; built for")
    print("unknown terrain, here every obstacle is known from the start as in the scen).\n")
    print("| map | N | solver | solved | SoC/LB | mks/LB | esc | group | coll | CPU s | proc s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        r, lb = row.r, lbs[(row.name, row.agents)]
        soc = r["soc"] / sum(lb) if "soc" in r else None  # also for a plan with collisions: as if valid
        mks = r["makespan"] / max(lb) if "soc" in r else None
        esc = str(r["escapes"]) if "escapes" in r else "-"
        grp = str(r["group"]) if "group" in r else "-"
        coll = str(r["collisions"]) if "collisions" in r else "-"
        print(f"| {row.name} | {row.agents} | {row.solver} | {cell_status(r)} | {fmt(soc, '.3f')} | "
              f"{fmt(mks, '.3f')} | {esc} | {grp} | {coll} | {fmt(r.get('cpu_s'), '.3f')} | "
              f"{fmt(r.get('proc_s'), '.2f')} |")  # fmt: skip
    print("\n| map | N | mrdstar CPU s | steps | ms/step | /LaCAM3 CPU | /LaCAM3 own clock | /PIBT |")
    print("|---|---|---|---|---|---|---|---|")
    by = {(x.name, x.agents, x.solver): x.r for x in rows}
    for name, agents in dict.fromkeys((x.name, x.agents) for x in rows):
        me = by.get((name, agents, "mrdstar"), {})
        la = by.get((name, agents, "lacam3"), {})
        pi = by.get((name, agents, "pibt"), {})

        steps = me.get("steps")
        per = 1000 * me["cpu_s"] / steps if me.get("cpu_s") and steps else None
        cells = [fmt(me.get("cpu_s"), ".3f"), str(steps or "-"), fmt(per, ".3f"),
                 ratio(me, la, "proc_s"), ratio(me, la), ratio(me, pi)]  # fmt: skip
        print(f"| {name} | {agents} | " + " | ".join(cells) + " |")
    print()
    slopes: dict[str, float] = {}
    for name in dict.fromkeys(x.name for x in rows):
        done = [x for x in rows if x.name == name and x.solver == "mrdstar" and x.r.get("status") == "solved"]
        pts = [(math.log(x.agents), math.log(1000 * x.r["cpu_s"] / x.r["steps"])) for x in done]
        if len(pts) >= 2:
            xs, ys = zip(*pts, strict=True)
            mx, my = statistics.fmean(xs), statistics.fmean(ys)
            slope = sum((a - mx) * (b - my) for a, b in pts) / sum((a - mx) ** 2 for a in xs)
            slopes[name] = slope
            ns = ", ".join(str(round(math.exp(a))) for a in xs)
            print(f"{name}: mrdstar time per step grows as N^{slope:.2f} (N = {ns})")
        else:
            print(f"{name}: fewer than two finished mrdstar runs, no growth exponent")
    return slopes


def acceptance(rows: list[Row], slopes: dict[str, float]) -> None:
    by = {(x.name, x.agents, x.solver): x.r for x in rows}
    inst = list(dict.fromkeys((x.name, x.agents) for x in rows))
    missed = [f"{m}-{n}" for m, n in inst
              if (solved(by.get((m, n, "lacam3"), {})) or solved(by.get((m, n, "pibt"), {})))
              and not solved(by.get((m, n, "mrdstar"), {}))]  # fmt: skip
    coll = [f"{m}-{n}" for m, n in inst if by.get((m, n, "mrdstar"), {}).get("collisions", 0)]
    print("\n## Acceptance (issue 24)\n")
    verdict = "met" if not missed else "NOT met: " + ", ".join(missed)
    print(f"- mrdstar solves every instance LaCAM3 or PIBT solves: {verdict}")
    print(f"- mrdstar collisions: {'0 everywhere' if not coll else 'NOT 0 on ' + ', '.join(coll)}")
    over = []
    for m, n in inst:
        me, la = by.get((m, n, "mrdstar"), {}), by.get((m, n, "lacam3"), {})
        if 200 <= n <= 400 and me.get("status") == "solved" and la.get("proc_s"):
            if me["cpu_s"] / la["proc_s"] > 3:
                over.append(f"{m}-{n} ({me['cpu_s'] / la['proc_s']:.1f}x)")
        elif 200 <= n <= 400 and me.get("status") == "timeout":
            over.append(f"{m}-{n} (mrdstar timeout)")
    verdict = "met" if not over else "NOT met: " + ", ".join(over)
    print(f"- CPU within 3x LaCAM3's (process CPU, first solution) at 200-400 agents: {verdict}")
    steep = [f"{m} (N^{k:.2f})" for m, k in slopes.items() if k > 1.1]
    verdict = "met" if not steep else "NOT met: " + ", ".join(steep)
    print(f"- time per step growth <= N^1.1 on every map: {verdict}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few small instances (minutes)")
    ap.add_argument("--connectivity", type=int, choices=(4, 8), default=8)
    ap.add_argument("--cpu-limit", type=int, default=300, help="RLIMIT_CPU per run, seconds")
    ap.add_argument("--anytime", type=int, default=5, help="LaCAM3* anytime run, wall seconds (0: skip)")
    ap.add_argument("--maps", nargs="+", default=None, help="subset of the maps")
    ap.add_argument("--agents", type=int, nargs="+", default=None, help="agent counts (every map)")
    ap.add_argument("--json", type=Path, default=None, help="also write every row here, as it finishes")
    ap.add_argument("--from-json", type=Path, nargs="+", default=None, help="only print the tables of these")
    ap.add_argument("--movingai", type=Path, default=None)
    ap.add_argument("--worker", nargs=4, metavar=("SOLVER", "MAP", "N", "CONN"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    global SHARED
    if args.movingai is not None:
        SHARED = args.movingai
    if args.worker:
        solver, name, n, conn = args.worker
        print(json.dumps(WORKERS[solver](name, int(n), int(conn))))
        return 0
    if not (SHARED / "maps").is_dir():
        print(f"error: no MovingAI maps at {SHARED} (--movingai DIR)", file=sys.stderr)
        return 2
    plan = QUICK if args.quick else FULL
    anytime = 0 if args.quick else args.anytime
    rows: list[Row] = []
    lbs: dict[tuple[str, int], list[int]] = {}
    if args.from_json:
        for f in args.from_json:
            rows += [Row(**d) for d in json.loads(f.read_text())]
        for row in rows:
            lbs.setdefault((row.name, row.agents), lower_bounds(row.name, row.agents, args.connectivity))
        acceptance(rows, print_tables(rows, lbs, args))
        return 0
    from mrd.errors import ScenarioError

    spawn("mrdstar", "random-32-32-10", 5, args.connectivity, args.cpu_limit)  # warm the kernel cache
    for name in args.maps or plan:
        rows_of = plan.get(name, FULL[name])
        for agents in args.agents or rows_of:
            try:
                lbs[(name, agents)] = lower_bounds(name, agents, args.connectivity)
            except ScenarioError as exc:  # e.g. a scen with fewer rows than agents: skipped, said why
                print(f"# {name} N={agents}: skipped ({exc})", file=sys.stderr, flush=True)
                continue
            for solver in SOLVERS:
                if solver == "lacam3*" and not anytime:
                    continue
                if solver.startswith("lacam3"):
                    r = run_lacam3(name, agents, args.connectivity, args.cpu_limit,
                                   anytime if solver == "lacam3*" else 0)  # fmt: skip
                else:
                    r = spawn(solver, name, agents, args.connectivity, args.cpu_limit)
                rows.append(Row(name, agents, solver, r))
                if args.json:
                    args.json.write_text(json.dumps([row.__dict__ for row in rows], indent=1))
                print(f"# {name} N={agents} {solver}: {cell_status(r)} cpu={fmt(r.get('cpu_s'), '.3f')}",
                      file=sys.stderr, flush=True)  # fmt: skip
    acceptance(rows, print_tables(rows, lbs, args))
    return 0


if __name__ == "__main__":
    sys.exit(main())
