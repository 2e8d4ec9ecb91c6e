"""Writes the two-robot conflict families of datasets/paper/ (run from the repository root).

Each family has base scenes where Ri (R1, the higher priority) moves north and, where the paper has
them, northeast; the other headings are the base scenes rotated by 90, 180 and 270 degrees (the
planner's tie-breaks are relative to the heading, so a rotated scene behaves like its base). Geometries
come from docs/auv-templates.md (which cue each one checks). 12x12 open grids, unit costs, corner
cutting allowed (the paper's plain 8-connected grid).
"""

from __future__ import annotations

from pathlib import Path

N = 12
NAMES = ("n", "ne", "e", "se", "s", "sw", "w", "nw")

# family -> list of (heading index of Ri in the base, R1 start, R1 goal, R2 start, R2 goal, figure)
BASES: dict[
    str, list[tuple[int, tuple[int, int], tuple[int, int], tuple[int, int], tuple[int, int], str]]
] = {
    "cst1": [(3, (3, 3), (9, 9), (5, 3), (2, 9), "Fig. 4 / 33 / 43")],
    "cst2": [
        (0, (5, 8), (5, 0), (5, 7), (11, 6), "Fig. 5 / 34 / 44"),
        (1, (3, 8), (9, 2), (4, 7), (11, 11), "Fig. 5 / 44"),
    ],
    "cst3": [
        (0, (5, 8), (5, 0), (5, 7), (5, 11), "Fig. 6 / 35 / 45"),
        (1, (3, 8), (9, 2), (4, 7), (0, 11), "Fig. 7 / 46"),
    ],
    "cst4": [
        (4, (5, 3), (5, 11), (6, 3), (0, 9), "Fig. 18 / 36"),
        (1, (3, 8), (9, 2), (4, 8), (4, 0), "Fig. 15 / 48"),
    ],
    "cst5": [
        (0, (5, 8), (5, 0), (4, 6), (9, 11), "Fig. 22 / 37 / 49"),
        (1, (3, 8), (9, 2), (5, 7), (0, 7), "Fig. 26 / 50"),
    ],
}


def rot(c: tuple[int, int], k: int) -> tuple[int, int]:
    """Rotate a cell k quarter turns clockwise (y down) on the N x N grid."""
    x, y = c
    for _ in range(k % 4):
        x, y = N - 1 - y, x
    return (x, y)


def scene_toml(name: str, description: str, r1: tuple, r2: tuple) -> str:
    rows = ",\n".join(f'  "{"." * N}"' for _ in range(N))
    return f'''name = "{name}"
description = "{description}"
cost = "unit"
corner_cutting = true
sensing_radius = 3
max_steps = 100
seed = 0

[map]
rows = [
{rows},
]

[[robots]]
id = "R1"
start = [{r1[0][0]}, {r1[0][1]}]
goal = [{r1[1][0]}, {r1[1][1]}]

[[robots]]
id = "R2"
start = [{r2[0][0]}, {r2[0][1]}]
goal = [{r2[1][0]}, {r2[1][1]}]
'''


def main() -> None:
    out = Path("datasets/paper")
    out.mkdir(parents=True, exist_ok=True)
    for family, bases in BASES.items():
        for heading, s1, g1, s2, g2, fig in bases:
            for k in range(4):
                h = (heading + 2 * k) % 8
                name = f"{family}-{NAMES[h]}"
                desc = (
                    f"{family.upper()} when Ri (R1) moves {NAMES[h].upper()} ({fig}"
                    + (f", rotated {90 * k} degrees" if k else "")
                    + "). Two robots, 12x12, no obstacles; geometry reconstructed (the figure is lost)."
                )
                r1 = (rot(s1, k), rot(g1, k))
                r2 = (rot(s2, k), rot(g2, k))
                (out / f"{name}.toml").write_text(scene_toml(name, desc, r1, r2))


if __name__ == "__main__":
    main()
