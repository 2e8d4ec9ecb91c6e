"""The robot palette: 64 colours far apart, the paper's first three, one definition for viewer and plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrd import palette


def _lab(hexes: tuple[str, ...]) -> np.ndarray:
    """sRGB (D65) -> CIELAB, written out here rather than taken from the palette script."""
    rgb = np.array([[int(h[k : k + 2], 16) for k in (1, 3, 5)] for h in hexes], float) / 255
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    xyz = lin @ np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]).T
    xyz /= np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.stack([116 * f[:, 1] - 16, 500 * (f[:, 0] - f[:, 1]), 200 * (f[:, 1] - f[:, 2])], axis=1)


def test_64_distinct_colours_visible_on_the_map() -> None:
    cols = palette.ROBOT_COLOURS
    assert len(cols) >= 64 and len(set(cols)) == len(cols)
    lab = _lab(cols)
    d = np.linalg.norm(lab[:, None] - lab[None], axis=2)
    np.fill_diagonal(d, np.inf)
    assert d.min() >= 20  # CIE76: clearly different side by side
    assert lab[:, 0].min() >= 29 and lab[:, 0].max() <= 81  # neither lost on white nor on black


def test_the_paper_colours_come_first() -> None:
    r, g, b = (palette.robot_rgb(i) for i in range(3))
    assert r[0] > 200 > r[1] and g[1] > g[0] and g[1] > g[2] and b[2] > b[0] and b[2] > b[1]


def test_viewer_and_plot_use_the_one_palette() -> None:
    import mrd.analysis.plot as plot_module
    import mrd.recorders.channels as channels_module
    import mrd.recorders.static_entities as static_module

    for module in (plot_module, channels_module, static_module):  # the recorder's colours live in these
        src = Path(module.__file__ or "").read_text()
        assert "palette." in src or "from mrd.palette import" in src
        assert "#e6194b" not in src  # no copy of the colours
    assert palette.robot_hex(64) == palette.robot_hex(0)  # cycles beyond the palette
