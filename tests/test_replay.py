"""`mrd replay` and `mrd export` (docs/replay.md): other solvers' plans recorded as mrd runs, and back.

Plans are written here by hand or by helpers of this file (never by mrd's writers), and what comes out is
checked against known answers (hand-counted, the solver's own SoC and makespan) and against
``mrd.validate`` on the raw positions of the plan."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
from pathlib import Path
from typing import Any

import pytest
from mrd.analysis.load import load_run

from mrd.moves import MoveModel
from mrd.plan_formats import (
    Plan,
    PlanFormatError,
    TrackerRow,
    check_paths,
    decode_motions,
    decode_tracker,
    encode_motions,
    parse_csv,
    parse_lacam,
    parse_plan,
    parse_tracker_json,
)
from mrd.validate import validate
from tests import cli_server

BENCH = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
Cell = tuple[int, int]


def mrd(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return cli_server.run(list(args), cwd=cwd, timeout=600)


def one_error(out: subprocess.CompletedProcess[str]) -> str:
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert out.stderr.count("\n") == 1 and out.stderr.startswith("error: "), out.stderr
    return out.stderr


def write_result_txt(path: Path, paths: list[list[Cell]], fields: dict[str, Any]) -> None:
    """A LaCAM result.txt as LaCAM writes it (README of LaCAM3 / mapf-visualizer), independent of mrd."""
    T = max(len(p) for p in paths) - 1
    lines = [f"{k}={v}" for k, v in fields.items()]
    lines.append("starts=" + "".join(f"({p[0][0]},{p[0][1]})," for p in paths))
    lines.append("goals=" + "".join(f"({p[-1][0]},{p[-1][1]})," for p in paths))
    lines.append("solution=")
    for t in range(T + 1):
        lines.append(f"{t}:" + "".join("({},{}),".format(*p[min(t, len(p) - 1)]) for p in paths))
    path.write_text("\n".join(lines) + "\n")


def analyze_json(rrd: Path) -> dict[str, Any]:
    out = mrd("analyze", str(rrd), "--format", "json")
    assert out.returncode == 0, out.stderr
    runs: list[dict[str, Any]] = json.loads(out.stdout)["runs"]
    assert len(runs) == 1
    return runs[0]


def padded(paths: list[list[Cell]]) -> list[list[Cell]]:
    T = max(len(p) for p in paths)
    return [p + [p[-1]] * (T - len(p)) for p in paths]


# ---- a hand-made map, scen and plans ---------------------------------------------------------------------
MAP = """type octile
height 4
width 5
map
.....
.@...
.....
.....
"""


def scen_text(rows: list[tuple[Cell, Cell]]) -> str:
    out = ["version 1"]
    for (sx, sy), (gx, gy) in rows:
        out.append(f"0\thand.map\t5\t4\t{sx}\t{sy}\t{gx}\t{gy}\t0")
    return "\n".join(out) + "\n"


@pytest.fixture
def hand(tmp_path: Path) -> Path:
    (tmp_path / "hand.map").write_text(MAP)
    # A: (0,0) -> (4,0) along the top; B: (4,2) -> (0,2) along row 2
    (tmp_path / "hand.scen").write_text(scen_text([((0, 0), (4, 0)), ((4, 2), (0, 2))]))
    return tmp_path


def test_parse_lacam_by_hand() -> None:
    text = (
        "agents=2\nmap_file=hand.map\nsolver=x\nsoc=5\nstarts=(0,0),(4,2),\ngoals=(2,0),(1,2),\n"
        "solution=\n0:(0,0),(4,2),\n1:(1,0,X_PLUS),(3,2),\n2:(2,0),(2,2),\n3:(2,0),(1,2),\n"
    )
    plan = parse_lacam(text, "r.txt")
    assert plan.paths == (((0, 0), (1, 0), (2, 0), (2, 0)), ((4, 2), (3, 2), (2, 2), (1, 2)))
    assert plan.starts == ((0, 0), (4, 2)) and plan.goals == ((2, 0), (1, 2))
    assert plan.info["solver"] == "x" and plan.info["soc"] == "5"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("solution=\n0:(0,0),\n2:(1,0),\n", r"line 3: expected timestep 1, got '2'"),
        ("solution=\n0:(0,0),(1,1),\n1:(1,0),\n", r"line 3: timestep 1 has 1 agents, timestep 0 has 2"),
        ("solution=\n0:(0,0),(1,x),\n", r"line 2: timestep 0 must be cells"),
        ("agents=3\nsolution=\n0:(0,0),\n", r"agents=3 but the solution has 1 agents"),
        ("agents=1\n", r"no solution"),
        ("hello\nsolution=\n0:(0,0),\n", r"line 1: expected key=value"),
    ],
)
def test_parse_lacam_errors(text: str, match: str) -> None:
    with pytest.raises(PlanFormatError, match=match):
        parse_lacam(text, "r.txt")


def test_tracker_motions_by_hand() -> None:
    assert decode_motions("3u2lw", "p", 0) == "uuullw"
    assert decode_motions("u3l8u", "p", 0) == "u" + "lll" + "u" * 8  # a count belongs to the next letter
    assert encode_motions("uuullw") == "3u2lw" and encode_motions("") == ""
    with pytest.raises(
        PlanFormatError, match=r"agent 4: solution_plan must be motions .* 'x' at character 2"
    ):
        decode_motions("2ux", "p", 4)
    row = parse_tracker_json(
        json.dumps(
            {
                "map_name": "hand",
                "scen_type": "random",
                "type_id": 1,
                "agents": 2,
                "solution_plan": "2rd\nw2l",
            }
        )
    )
    assert row.scen_name == "hand-random-1.scen"
    plan = decode_tracker(row, [(0, 0), (4, 2)])
    assert plan.paths == (((0, 0), (1, 0), (2, 0), (2, 1)), ((4, 2), (4, 2), (3, 2), (2, 2)))
    flipped = parse_tracker_json(
        json.dumps(
            [
                {
                    "map_name": "h",
                    "scen_type": "even",
                    "type_id": 2,
                    "agents": 1,
                    "solution_plan": ["u"],
                    "flip_up_down": True,
                }
            ]
        )
    )
    assert decode_tracker(flipped, [(1, 1)]).paths == (((1, 1), (1, 2)),)


def test_parse_csv_by_hand() -> None:
    plan = parse_csv("t,agent,x,y,extra\n0,1,4,2,a\n0,0,0,0,b\n1,0,1,0,c\n1,1,3,2,d\n2,0,2,0,e\n")
    assert plan.paths == (((0, 0), (1, 0), (2, 0)), ((4, 2), (3, 2), (3, 2)))  # agent 1 stays
    with pytest.raises(PlanFormatError, match=r"agent 0 has no cell at step 1"):
        parse_csv("agent,t,x,y\n0,0,0,0\n0,2,1,0\n")
    with pytest.raises(PlanFormatError, match=r"missing y"):
        parse_csv("agent,t,x\n0,0,0\n")


def test_formats_are_detected_by_name_and_content() -> None:
    lacam = parse_plan("result.txt", "agents=1\nsolution=\n0:(0,0),\n")
    assert isinstance(lacam, Plan) and lacam.format == "lacam"
    plain = parse_plan("p.csv", "agent,t,x,y\n0,0,1,1\n")
    assert isinstance(plain, Plan) and plain.format == "csv"
    row = parse_plan(
        "row.json", '{"map_name": "m", "scen_type": "even", "type_id": 1, "agents": 1, "solution_plan": "u"}'
    )
    assert isinstance(row, TrackerRow) and row.map_name == "m"
    tracker_csv = parse_plan(
        "row.csv", 'map_name,scen_type,type_id,agents,solution_plan\nm,even,1,2,"u\nd"\n'
    )
    assert isinstance(tracker_csv, TrackerRow) and tracker_csv.motions == ("u", "d")


def test_check_paths_names_the_agent_and_the_step() -> None:
    ok = [[(0, 0), (1, 0)], [(4, 2), (3, 2)]]
    check_paths(ok, 5, 4, 4, [(0, 0), (4, 2)], [(1, 0), (3, 2)])
    cases = [
        (
            [[(0, 0), (1, 0)], [(4, 2), (5, 2)]],
            4,
            None,
            None,
            r"agent 1, step 1: cell \(5,2\) is off the 5x4 map",
        ),
        (
            [[(0, 0), (2, 0)], [(4, 2), (3, 2)]],
            4,
            None,
            None,
            r"agent 0, step 0: a jump from \(0,0\) to \(2,0\)",
        ),
        (
            [[(0, 0), (1, 1)], [(4, 2), (3, 2)]],
            4,
            None,
            None,
            r"agent 0, step 0: a diagonal move under 4-conn",
        ),
        (ok, 4, [(0, 0), (4, 1)], None, r"agent 1, step 0: starts at \(4,2\), but its start is \(4,1\)"),
        (ok, 4, None, [(1, 0), (2, 2)], r"agent 1, step 1: ends at \(3,2\), but its goal is \(2,2\)"),
    ]
    for paths, conn, starts, goals, match in cases:
        with pytest.raises(PlanFormatError, match=match):
            check_paths(paths, 5, 4, conn, starts, goals)
    check_paths([[(0, 0), (1, 1)]], 5, 4, 8)  # a diagonal move is fine at 8


def test_replay_a_colliding_plan_reports_the_collisions(hand: Path) -> None:
    a = [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]  # along row 0: arrives at t = 4
    b = [(4, 2), (3, 2), (3, 1), (2, 1), (2, 2), (1, 2), (0, 2)]  # a detour through row 1: arrives at t = 6
    b_hit = [(4, 2), (3, 2), (3, 1), (3, 0), (2, 0), (1, 0)]  # on (3,0) with A at t = 3: one vertex collision
    write_result_txt(hand / "ok.txt", [a, b], {"agents": 2, "solver": "hand"})
    out = mrd("replay", "ok.txt", "--map", "hand.map", "--scen", "hand.scen", "-o", "ok.rrd", cwd=hand)
    assert out.returncode == 0, out.stderr
    assert "solved after 6 steps (2/2 robots at their goal)" in out.stdout and "no violations" in out.stdout
    run = analyze_json(hand / "ok.rrd")
    assert (run["makespan"], run["sum_of_costs"], run["collisions_total"]) == (6, 4 + 6, 0)
    # b_hit does not end on B's goal: checked against the scen...
    write_result_txt(hand / "hit.txt", [a, b_hit], {"agents": 2})
    err = one_error(mrd("replay", "hit.txt", "--map", "hand.map", "--scen", "hand.scen", cwd=hand))
    assert "agent 1, step 5: ends at (1,0), but its goal is (0,2)" in err
    assert not list(hand.glob("hit*.rrd"))
    # ...and replayed without a scen (goals = where the plan ends), its collision is reported, not refused
    out = mrd("replay", "hit.txt", "--map", "hand.map", "-o", "hit.rrd", cwd=hand)
    assert out.returncode == 0, out.stderr
    assert "validation: vertex 1" in out.stdout
    raw = validate(padded([a, b_hit]), parse_map_blocked(hand / "hand.map"), MoveModel(connectivity=4))
    assert raw.counts()["vertex"] == 1 and sum(raw.counts().values()) == 1
    assert analyze_json(hand / "hit.rrd")["collisions_total"] == 1


def parse_map_blocked(path: Path) -> Any:
    import numpy as np

    rows = path.read_text().splitlines()[4:]
    return np.array([[ch != "." for ch in row] for row in rows], dtype=bool)


def test_replay_errors_are_one_line(hand: Path) -> None:
    a = [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]
    b = [(4, 2), (3, 2), (2, 2), (1, 2), (0, 2)]
    write_result_txt(hand / "r.txt", [a, b], {"agents": 2})
    base = ["--map", "hand.map", "--scen", "hand.scen"]
    (hand / "jump.txt").write_text((hand / "r.txt").read_text().replace("2:(2,0),", "2:(3,0),"))
    assert "agent 0, step 1: a jump from (1,0) to (3,0)" in one_error(
        mrd("replay", "jump.txt", *base, cwd=hand)
    )
    (hand / "off.txt").write_text((hand / "r.txt").read_text().replace("4:(4,0),(0,2)", "4:(4,0),(0,4)"))
    assert "agent 1, step 4: cell (0,4) is off the 5x4 map" in one_error(
        mrd("replay", "off.txt", *base, cwd=hand)
    )
    (hand / "other.scen").write_text(scen_text([((0, 0), (4, 0)), ((4, 3), (0, 2))]))
    err = one_error(mrd("replay", "r.txt", "--map", "hand.map", "--scen", "other.scen", cwd=hand))
    assert "agent 1, step 0: starts at (4,2), but its start is (4,3)" in err
    assert "hand.map: line 1: expected key=value" in one_error(
        mrd("replay", "hand.map", "--map", "hand.map", cwd=hand)
    )
    assert "give --map" in one_error(mrd("replay", "r.txt", cwd=hand))
    assert not list(hand.glob("*.rrd"))


def test_tracker_row_found_beside_and_csv_plans(hand: Path) -> None:
    (hand / "hand-random-1.scen").write_text((hand / "hand.scen").read_text())
    row = {"map_name": "hand", "scen_type": "random", "type_id": 1, "agents": 2, "solution_plan": "4r\n4l"}
    (hand / "row.json").write_text(json.dumps(row))
    out = mrd("replay", "row.json", cwd=hand)  # map and scen found beside it by their names
    assert out.returncode == 0, out.stderr
    run = analyze_json(hand / "row.rrd")
    assert (run["makespan"], run["sum_of_costs"], run["collisions_total"]) == (4, 8, 0)  # rows 0 and 2
    (hand / "p.csv").write_text("agent,t,x,y\n0,0,0,0\n0,1,1,0\n0,2,2,1\n1,0,4,2\n")
    out = mrd("replay", "p.csv", "--map", "hand.map", "-o", "p.rrd", cwd=hand)
    assert out.returncode == 0, out.stderr
    assert int(load_run(hand / "p.rrd").info["connectivity"]) == 8  # a diagonal move: 8-connected


# ---- export and round trips ------------------------------------------------------------------------------
ROOM = """type octile
height 6
width 7
map
.......
..@@...
.......
...@...
.......
.......
"""


def trajectories(rrd: Path) -> list[list[Cell]]:
    run = load_run(rrd)
    steps = run.steps.sort_values(["robot", "step"])
    return [
        [(int(x), int(y)) for x, y in zip(g["x"], g["y"], strict=True)] for _, g in steps.groupby("robot")
    ]


@pytest.mark.parametrize("conn", ["4", "8"])
def test_export_lacam_then_replay_gives_identical_trajectories(tmp_path: Path, conn: str) -> None:
    (tmp_path / "room.map").write_text(ROOM)
    rows = [((0, 0), (6, 5)), ((6, 0), (0, 5)), ((0, 2), (6, 2)), ((3, 5), (3, 0)), ((5, 4), (1, 1))]
    (tmp_path / "room-random-1.scen").write_text(
        "version 1\n" + "".join(f"0\troom.map\t7\t6\t{s[0]}\t{s[1]}\t{g[0]}\t{g[1]}\t0\n" for s, g in rows)
    )
    rec = mrd(
        "record",
        "--map",
        "room.map",
        "--scen",
        "room-random-1.scen",
        "--agents",
        "5",
        "--connectivity",
        conn,
        "-o",
        "orig.rrd",
        cwd=tmp_path,
    )
    assert rec.returncode == 0, rec.stderr
    assert "solved" in rec.stdout
    exp = mrd("export", "orig.rrd", "--format", "lacam", "-o", "result.txt", cwd=tmp_path)
    assert exp.returncode == 0, exp.stderr
    rep = mrd(
        "replay",
        "result.txt",
        "--map",
        "room.map",
        "--scen",
        "room-random-1.scen",
        "-o",
        "back.rrd",
        cwd=tmp_path,
    )
    assert rep.returncode == 0, rep.stderr
    assert trajectories(tmp_path / "back.rrd") == trajectories(tmp_path / "orig.rrd")
    assert int(load_run(tmp_path / "back.rrd").info["connectivity"]) == int(conn)
    tracker = mrd("export", "orig.rrd", "--format", "tracker", cwd=tmp_path)
    if conn == "8":
        assert "a diagonal move" in one_error(tracker)
    else:
        assert tracker.returncode == 0, tracker.stderr
        (tmp_path / "row.json").write_text(tracker.stdout)
        rep = mrd("replay", "row.json", "-o", "row.rrd", cwd=tmp_path)
        assert rep.returncode == 0, rep.stderr
        assert trajectories(tmp_path / "row.rrd") == trajectories(tmp_path / "orig.rrd")


def test_export_refuses_a_non_movingai_scenario_for_the_tracker(tmp_path: Path) -> None:
    rec = mrd(
        "record", "paper/demo", "--connectivity", "4", "-o", "demo.rrd", "--detail", "summary", cwd=tmp_path
    )
    assert rec.returncode == 0, rec.stderr
    err = one_error(mrd("export", "demo.rrd", "--format", "tracker", cwd=tmp_path))
    assert "is not a MovingAI map + scen" in err
    out = mrd("export", "demo.rrd", "--format", "lacam", cwd=tmp_path)
    assert out.returncode == 0 and out.stdout.startswith("agents=")


# ---- acceptance: a pymapf LaCAM solve on a MovingAI map ---------------------------------------------------
def _pymapf_or_skip() -> None:
    if importlib.util.find_spec("pymapf") is None:
        if os.environ.get("CI"):
            raise AssertionError("CI installs mrd[peers]: pymapf must be there")
        pytest.skip("needs the optional extra: pip install 'mrd[peers]'")


RANDOM_MAP = BENCH / "maps" / "random-32-32-10.map"
RANDOM_SCEN = BENCH / "scen" / "random-32-32-10-random-1.scen"


@pytest.fixture(scope="module")
def lacam_solve() -> tuple[list[list[Cell]], int, int]:
    """pymapf's LaCAM at 4-connectivity on the first 20 agents: (paths until parked, SoC, makespan)."""
    if not RANDOM_SCEN.is_file():
        pytest.skip(f"MovingAI benchmarks not at {BENCH}")
    _pymapf_or_skip()
    import pymapf

    lines = [ln.split("\t") for ln in RANDOM_SCEN.read_text().splitlines()[1:21]]
    grid_rows = RANDOM_MAP.read_text().splitlines()[4:]
    grid = pymapf.GridMap([[0 if ch == "." else 1 for ch in row] for row in grid_rows])
    agents = [
        pymapf.Agent(f"a{i}", (int(f[5]), int(f[4])), (int(f[7]), int(f[6]))) for i, f in enumerate(lines)
    ]
    solution = pymapf.LaCAM(time_limit=30, seed=0).solve(
        pymapf.MAPFProblem(grid, agents, allow_diagonals=False)
    )
    assert solution is not None
    paths = [[(int(c[1]), int(c[0])) for c in solution.paths[a.name]] for a in agents]
    return paths, int(solution.sum_of_costs), int(solution.makespan)


def test_acceptance_replay_of_a_lacam_solve(
    tmp_path: Path, lacam_solve: tuple[list[list[Cell]], int, int]
) -> None:
    paths, soc, makespan = lacam_solve
    write_result_txt(
        tmp_path / "result.txt",
        paths,
        {
            "agents": 20,
            "map_file": RANDOM_MAP.name,
            "solver": "LaCAM",
            "solved": 1,
            "soc": soc,
            "makespan": makespan,
        },
    )
    out = mrd(
        "replay",
        "result.txt",
        "--map",
        str(RANDOM_MAP),
        "--scen",
        str(RANDOM_SCEN),
        "-o",
        "r.rrd",
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    run = analyze_json(tmp_path / "r.rrd")
    assert (run["sum_of_costs"], run["makespan"], run["collisions_total"]) == (soc, makespan, 0)
    assert run["status"] == "solved" and run["n_robots"] == 20

    # a Tracker export decodes from the scen's starts onto its goals, at cost SoC (decoded here by hand)
    exp = mrd("export", "r.rrd", "--format", "tracker", cwd=tmp_path)
    assert exp.returncode == 0, exp.stderr
    row = json.loads(exp.stdout)
    assert (row["map_name"], row["scen_type"], row["type_id"], row["agents"]) == (
        "random-32-32-10",
        "random",
        1,
        20,
    )
    assert row["solution_cost"] == soc
    scen = [ln.split("\t") for ln in RANDOM_SCEN.read_text().splitlines()[1:21]]
    cost = 0
    step = {"u": (0, -1), "d": (0, 1), "l": (-1, 0), "r": (1, 0), "w": (0, 0)}
    for f, plan in zip(scen, row["solution_plan"].split("\n"), strict=True):
        x, y = int(f[4]), int(f[5])
        for count, letter in re.findall(r"(\d*)([udlrw])", plan):
            for _ in range(int(count or 1)):
                x, y = x + step[letter][0], y + step[letter][1]
                cost += 1
        assert (x, y) == (int(f[6]), int(f[7]))
    assert cost == soc


def test_acceptance_mutated_plans_report_the_validators_collisions(
    tmp_path: Path, lacam_solve: tuple[list[list[Cell]], int, int]
) -> None:
    import numpy as np

    paths, _, _ = lacam_solve
    blocked = np.array([[ch != "." for ch in row] for row in RANDOM_MAP.read_text().splitlines()[4:]])
    model = MoveModel(connectivity=4)
    mutants: list[tuple[list[list[Cell]], int]] = []
    for k in range(20):  # robot k starts `delay` steps late: legal moves, collisions likely
        for delay in (2, 5):
            mutated = [list(p) for p in paths]
            mutated[k] = [mutated[k][0]] * delay + mutated[k]
            total = sum(validate(padded(mutated), blocked, model).counts().values())
            if total:
                mutants.append((mutated, total))
        if len(mutants) >= 3:
            break
    assert len(mutants) >= 3
    for j, (mutated, total) in enumerate(mutants):
        write_result_txt(tmp_path / f"m{j}.txt", mutated, {"agents": 20, "solver": "mutant"})
        out = mrd(
            "replay",
            f"m{j}.txt",
            "--map",
            str(RANDOM_MAP),
            "--scen",
            str(RANDOM_SCEN),
            "-o",
            f"m{j}.rrd",
            cwd=tmp_path,
        )
        assert out.returncode == 0, out.stderr
        assert analyze_json(tmp_path / f"m{j}.rrd")["collisions_total"] == total
