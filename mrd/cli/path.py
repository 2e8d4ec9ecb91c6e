"""``mrd path``: single-robot D* Lite shortest paths (placeholder until the readers land)."""

from __future__ import annotations

from mrd.cli import app


@app.command("path")
def path_command() -> None:
    """Shortest path for one robot with D* Lite."""
    raise NotImplementedError
