"""mrd: MR-D* Lite multi-robot path planning, step recordings and analysis.

Coordinates everywhere: a cell is ``(x, y)`` = (column, row), row 0 at the top (north), exactly as in
MovingAI files. Arrays are indexed ``[y, x]``.
"""

from __future__ import annotations

__version__ = "0.1.0"
