"""Regenerate ``mrd.palette.ROBOT_COLOURS``: 64 colours far apart in CIELAB (a greedy Glasbey-style pick).

The first four are the paper's R1 red, R2 green, R3 blue and R4 orange (not its white: it would vanish on
the white map). Each next colour is, among an sRGB grid of candidates with lightness 30-80 (visible on the
white free cells and against black obstacles), the one farthest (CIE76) from every colour already chosen.
Run: ``python tools/make_palette.py`` and paste the printed tuple.
"""

from __future__ import annotations

import numpy as np

SEED = ("#e6194b", "#3cb44b", "#4363d8", "#f58231")
N = 64


def srgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    c = rgb / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = lin @ m.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[:, 1] - 16, 500 * (f[:, 0] - f[:, 1]), 200 * (f[:, 1] - f[:, 2])], axis=1)


def hex_rgb(h: str) -> tuple[int, int, int]:
    return int(h[1:3], 16), int(h[3:5], 16), int(h[5:7], 16)


def main() -> None:
    axis = np.arange(0, 256, 15)
    cand = np.array(np.meshgrid(axis, axis, axis)).reshape(3, -1).T.astype(float)
    lab = srgb_to_lab(cand)
    keep = (lab[:, 0] >= 30) & (lab[:, 0] <= 80)
    cand, lab = cand[keep], lab[keep]
    chosen = [np.array(hex_rgb(h), float) for h in SEED]
    dist = np.min([np.linalg.norm(lab - srgb_to_lab(c[None])[0], axis=1) for c in chosen], axis=0)
    while len(chosen) < N:
        k = int(np.argmax(dist))
        chosen.append(cand[k])
        dist = np.minimum(dist, np.linalg.norm(lab - lab[k], axis=1))
    hexes = ["#" + "".join(f"{int(v):02x}" for v in c) for c in chosen]
    print("ROBOT_COLOURS: tuple[str, ...] = (")
    for i in range(0, N, 8):
        print("    " + ", ".join(f'"{h}"' for h in hexes[i : i + 8]) + ",")
    print(")  # fmt: skip")


if __name__ == "__main__":
    main()
