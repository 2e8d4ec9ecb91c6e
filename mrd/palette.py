"""Robot colours, shared by the Rerun recorder and ``mrd plot`` so R1 looks the same everywhere.

R1 red, R2 green, R3 blue as in the paper's figures (43-54); R4 orange instead of the paper's white,
which would vanish on a white map; then 60 more, each as far as possible (CIELAB) from those before it,
with lightness 30-80 so that every one shows on white free cells and next to black obstacles
(``tools/make_palette.py`` makes the list; any two differ by CIE76 >= 22). Beyond 64 robots the colours
repeat: labels and per-robot entities tell those robots apart.
"""

from __future__ import annotations

ROBOT_COLOURS: tuple[str, ...] = (
    "#e6194b", "#3cb44b", "#4363d8", "#f58231", "#2dd2f0", "#ff00ff", "#5a4b3c", "#ffa5e1",
    "#0000ff", "#d2c300", "#960078", "#c3c387", "#005a87", "#1e8769", "#00e100", "#6900b4",
    "#872d0f", "#96b4ff", "#5a6900", "#ff1e00", "#ffa596", "#e178ff", "#ff0096", "#b44b69",
    "#a596a5", "#875a96", "#a5783c", "#87c300", "#00e1a5", "#004bff", "#87d2b4", "#f0b44b",
    "#a51eff", "#00691e", "#e11ec3", "#b40000", "#1e8796", "#a5d269", "#692d96", "#b496ff",
    "#788769", "#ff69a5", "#f0695a", "#00a5e1", "#0096ff", "#875af0", "#2d4b96", "#a5961e",
    "#d269c3", "#96002d", "#a57869", "#0fe15a", "#96c3d2", "#5a4b0f", "#2d5a4b", "#69964b",
    "#69960f", "#c30f69", "#a55a00", "#5a6978", "#d2c3b4", "#ffa500", "#783c5a", "#f0b4c3",
)  # fmt: skip


def robot_hex(i: int) -> str:
    return ROBOT_COLOURS[i % len(ROBOT_COLOURS)]


def robot_rgb(i: int) -> tuple[int, int, int]:
    h = robot_hex(i)
    return (int(h[1:3], 16), int(h[3:5], 16), int(h[5:7], 16))
