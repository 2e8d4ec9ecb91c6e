"""D* Lite reproduces MovingAI's published optimal lengths (octile costs, no corner cutting).

The optimal lengths in the .scen files were computed by the benchmark's authors, so they are a fully
external oracle. Every ``*-random-1.scen`` in ../shared/benchmarks/movingai/scen is checked:

* maps of at most 32x32 cells: every row;
* larger maps (den312d, warehouse-10-20-10-2-1, Berlin_1_256): 200 rows spread evenly over the file
  (rows 0, 5, 10, ... of 1000), which keeps this file to ~12 s on a 2-core machine (Berlin_1_256 costs
  ~50 ms a row; all 1000 would add ~40 s). Set MRD_SCEN_ALL_ROWS=1 to check every row of every file.

Lengths are printed with 8 decimals, so they match to within 1e-6.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from mrd.dstar_lite import DStarLite
from mrd.moves import MoveModel
from mrd.movingai import ScenRow, read_map, read_scen

BENCH = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "movingai"
if not (BENCH / "scen").is_dir():
    pytest.skip(
        f"MovingAI benchmark files not found at {BENCH} (they live in ../shared next to the repo)",
        allow_module_level=True,
    )

SCENS = sorted((BENCH / "scen").glob("*-random-1.scen"))
SMALL_MAP_CELLS = 32 * 32
ROWS_PER_LARGE_FILE = 200
TOL = 1e-6
MODEL = MoveModel("octile", corner_cutting=False)


def spread(rows: list[ScenRow], k: int) -> list[ScenRow]:
    """``k`` rows evenly spread over the file (all of them if there are no more than ``k``)."""
    if len(rows) <= k:
        return rows
    return [rows[i * len(rows) // k] for i in range(k)]


def test_benchmark_files_present() -> None:
    assert len(SCENS) >= 10, f"expected the 10 *-random-1.scen files in {BENCH / 'scen'}, found {len(SCENS)}"


@pytest.mark.parametrize("scen", SCENS, ids=lambda p: p.stem)
def test_dstar_lite_matches_optimal_length(scen: Path) -> None:
    rows = read_scen(scen)
    assert rows, f"{scen} has no rows"
    grid = read_map(BENCH / "maps" / rows[0].map_name)
    if os.environ.get("MRD_SCEN_ALL_ROWS") == "1" or grid.width * grid.height <= SMALL_MAP_CELLS:
        selected = rows
    else:
        selected = spread(rows, ROWS_PER_LARGE_FILE)
    assert len(selected) >= min(ROWS_PER_LARGE_FILE, len(rows))
    blocked = grid.obstacles()
    mismatches = []
    for row in selected:
        assert (row.width, row.height) == (grid.width, grid.height)
        grid.check_free_cell(row.start, f"row {row.index} start")
        grid.check_free_cell(row.goal, f"row {row.index} goal")
        planner = DStarLite(blocked, row.start, row.goal, MODEL)
        planner.compute_shortest_path()
        if not abs(planner.path_cost - row.optimal_length) < TOL:
            mismatches.append((row.index, row.start, row.goal, planner.path_cost, row.optimal_length))
    assert not mismatches, f"{len(mismatches)} of {len(selected)} rows differ, first: {mismatches[:5]}"
