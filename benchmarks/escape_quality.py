"""Escape-plan quality (issue 24): every escape plan's length against its lower bound, before and after.

Run: ``python benchmarks/escape_quality.py --base DIR [--movingai DIR] [--agents 20 40 60] [--cpu 300]
[--maps M ...] [--no-deadlock]``
where DIR is a source tree of the commit to compare with (``git archive 3ec99b4 | tar -x -C DIR``). Each
run is a child process (this tree, or DIR on ``PYTHONPATH``) under ``RLIMIT_CPU`` (``--cpu`` seconds; a
run that hits it is reported as killed, with the plans it had made). Per family/map (MovingAI maps per
agent count) and version it prints: runs solved, escape plans (start/replan), median and max plan
length / lower bound, the share of robot moves made under escape plans, group sizes, how many escapes
ran at once, and CPU seconds.

The lower bound is computed here, the same way for both versions, from positions alone: at the step of
the event, on the scene's true map with the robots outside the group as obstacles, the longest solo
breadth-first distance of the group, raised by the pair bound (``mrd.escape_bounds.pair_bound`` of this
tree: two-robot searches of the pairs whose shortest walks collide; a true lower bound, see its
docstring); plans of length 0 are left out. A move is "under an escape plan" when its robot belongs to the
group of an escape running at that step (from a start/replan to its done/failed; several may run at
once). Group sizes are those of the start/replan events; "at once" is the most escapes running in one
step.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MAPS = ("random-32-32-10", "room-32-32-4", "maze-32-32-2")

_CHILD = r"""
import json, sys, time
from pathlib import Path
from mrd.scenario_files import load_scenario, movingai_scenario
from mrd.simulate import iter_run
from mrd.events import StepRecord, RunEnd
kind, arg, agents = sys.argv[1], sys.argv[2], int(sys.argv[3])
if kind == "toml":
    sc = load_scenario(Path(arg))
else:
    root, name = arg.split("::")
    folder = Path(root)
    sc = movingai_scenario(folder / "maps" / f"{name}.map", folder / "scen" / f"{name}-random-1.scen", agents)
t0 = time.process_time()
for ev in iter_run(sc, "mrdstar", plans=False):
    if isinstance(ev, StepRecord):
        moved = [[r.robot, list(r.position), list(r.next_position)] for r in ev.robots
                 if r.position != r.next_position]
        out = {"step": ev.step, "moves": moved,
               "escapes": [[e.action, list(e.group), e.plan_steps] for e in ev.escapes]}
        print(json.dumps(out), flush=True)
    elif isinstance(ev, RunEnd):
        print(json.dumps({"end": ev.status, "reached": sum(ev.reached), "robots": len(ev.reached),
                          "cpu": time.process_time() - t0}), flush=True)
"""


def _bound(sc: Any, pos: list[tuple[int, int]], goals: list[tuple[int, int]], group: list[int]) -> int:
    """The solo and pair bound of ``group`` standing at ``pos`` (the others obstacles), on the true map."""
    import numpy as np

    from mrd.escape_bounds import pair_bound
    from mrd.lacam import JointGraph, JointPlanner

    walls = sc.obstacles()
    occupied = np.zeros_like(walls)
    inside = set(group)
    for k, (x, y) in enumerate(pos):
        if k not in inside:
            occupied[y, x] = True
    graph = JointGraph.build(walls, occupied, sc.model)
    w = sc.width
    starts = tuple(pos[i][1] * w + pos[i][0] for i in group)
    ends = tuple(goals[i][1] * w + goals[i][0] for i in group)
    return pair_bound(graph, starts, ends, JointPlanner(graph, starts, ends).dist)


def one(tree: Path, kind: str, arg: str, agents: int, cpu: int) -> dict[str, Any]:
    """One run in a child process of ``tree``'s mrd; its plans, their bounds and its moves."""
    from mrd.scenario_files import load_scenario, movingai_scenario

    if kind == "toml":
        sc = load_scenario(Path(arg))
    else:
        root, name = arg.split("::")
        sc = movingai_scenario(
            Path(root) / "maps" / f"{name}.map", Path(root) / "scen" / f"{name}-random-1.scen", agents
        )
    env = {**os.environ, "PYTHONPATH": str(tree)}

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))

    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, kind, arg, str(agents)],
        capture_output=True, text=True, env=env, preexec_fn=limit, check=False, cwd=str(tree),
    )  # fmt: skip
    pos = [r.start for r in sc.robots]
    goals = [r.goal for r in sc.robots]
    running: list[set[int]] = []
    ratios: list[float] = []
    sizes: list[int] = []
    at_once = 0
    moves = escape_moves = 0
    end: dict[str, Any] = {"end": "killed", "reached": 0, "robots": len(pos), "cpu": float(cpu)}
    for line in proc.stdout.splitlines():
        rec = json.loads(line)
        if "end" in rec:
            end = rec
            continue
        for action, group, plan_steps in rec["escapes"]:
            members = set(group)
            if action in ("start", "replan", "done", "failed"):
                running = [g for g in running if not g & members]
            if action in ("start", "replan"):
                running.append(members)
                sizes.append(len(group))
                bound = _bound(sc, pos, goals, list(group))
                if bound > 0:
                    ratios.append(plan_steps / bound)
        at_once = max(at_once, len(running))
        inside = set().union(*running)
        for robot, _frm, to in rec["moves"]:
            moves += 1
            escape_moves += robot in inside
            pos[robot] = (to[0], to[1])
        done = [set(g) for a, g, _p in rec["escapes"] if a == "done"]
        running = [g for g in running if g not in done]
    return {**end, "ratios": ratios, "moves": moves, "escape_moves": escape_moves, "sizes": sizes,
            "at_once": at_once}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="source tree of the commit to compare with")
    ap.add_argument(
        "--movingai", type=Path, default=ROOT.parent / "shared" / "benchmarks" / "movingai",
        help="MovingAI folder with maps/ and scen/ (default ../shared/benchmarks/movingai)",
    )  # fmt: skip
    ap.add_argument("--agents", type=int, nargs="+", default=[20, 40, 60], help="agent counts on the maps")
    ap.add_argument("--maps", nargs="*", default=list(MAPS), help="MovingAI maps (none: only deadlock/)")
    ap.add_argument("--no-deadlock", action="store_true", help="leave out the deadlock/ family")
    ap.add_argument("--cpu", type=int, default=300, help="CPU seconds per run before it is killed")
    ap.add_argument("--json", type=Path, help="also write the raw rows here")
    args = ap.parse_args()
    jobs: list[tuple[str, str, str, int]] = []
    for toml in [] if args.no_deadlock else sorted((ROOT / "datasets" / "deadlock").glob("*.toml")):
        jobs.append(("deadlock/", "toml", str(toml), 0))
    for m in args.maps:
        for a in args.agents:
            jobs.append((f"{m} {a}", "movingai", f"{args.movingai}::{m}", a))
    rows = []
    for family, kind, arg, agents in jobs:
        for version, tree in (("before", args.base.resolve()), ("after", ROOT)):  # interleaved
            r = one(tree, kind, arg, agents, args.cpu)
            r.update(
                family=family, version=version, scene=Path(arg).stem if kind == "toml" else arg, agents=agents
            )
            rows.append(r)
            print(f"  {family} {r['scene']} {agents} {version}: {r['end']} {r['reached']}/{r['robots']}, "
                  f"{len(r['ratios'])} plans, max ratio {max(r['ratios'], default=0):.2f}, "
                  f"{r['cpu']:.1f} s", file=sys.stderr, flush=True)  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    print("| family / map | version | runs solved | escape plans | median plan/bound | max plan/bound "
          "| plans > 2x | moves under escape plans | group sizes: median / max | at once "
          "| CPU s |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for family in dict.fromkeys(r["family"] for r in rows):
        for version in ("before", "after"):
            sel = [r for r in rows if r["family"] == family and r["version"] == version]
            ratios = [x for r in sel for x in r["ratios"]]
            solved = sum(r["end"] == "solved" for r in sel)
            killed = sum(r["end"] == "killed" for r in sel)
            moves, esc = sum(r["moves"] for r in sel), sum(r["escape_moves"] for r in sel)
            med = f"{statistics.median(ratios):.2f}" if ratios else "-"
            mx = f"{max(ratios):.2f}" if ratios else "-"
            sizes = [x for r in sel for x in r["sizes"]]
            gs = f"{statistics.median(sizes):g} / {max(sizes)}" if sizes else "-"
            print(
                f"| {family} | {version} | {solved}/{len(sel)}{f' ({killed} killed)' if killed else ''} | "
                f"{len(ratios)} | {med} | {mx} | {sum(x > 2 for x in ratios)} | "
                f"{100 * esc / max(moves, 1):.1f}% of {moves} | {gs} | {max(r['at_once'] for r in sel)} | "
                f"{sum(r['cpu'] for r in sel):.1f} |"
            )


if __name__ == "__main__":
    main()
