"""Robot colours, shared by the Rerun recorder and ``mrd plot`` so R1 looks the same everywhere.

R1 red, R2 green, R3 blue as in the paper's figures (43-54); R4 orange instead of the paper's white,
which would vanish on a white map; then distinct colours, cycled.
"""

from __future__ import annotations

ROBOT_COLOURS: tuple[str, ...] = (
    "#e6194b", "#3cb44b", "#4363d8", "#f58231", "#d61ad6", "#42d4f4", "#9a6324", "#808000",
    "#911eb4", "#469990", "#000075", "#f032e6", "#800000", "#bfef45", "#fabed4",
)  # fmt: skip


def robot_hex(i: int) -> str:
    return ROBOT_COLOURS[i % len(ROBOT_COLOURS)]


def robot_rgb(i: int) -> tuple[int, int, int]:
    h = robot_hex(i)
    return (int(h[1:3], 16), int(h[3:5], 16), int(h[5:7], 16))
