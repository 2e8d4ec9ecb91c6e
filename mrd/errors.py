"""Exceptions that carry a one-line message fit for a command-line user."""

from __future__ import annotations


class MrdError(Exception):
    """Base class: anything the CLI reports as ``error: <message>`` with a non-zero exit."""

    exit_code = 2
    """The CLI's exit status for this error (``mrd.cli.main`` reads it): 2, a usage or input error."""


class MapFormatError(MrdError):
    """A map, scenario or scen file is malformed; the message names the file and line."""

    def __init__(self, message: str, source: str | None = None, line: int | None = None) -> None:
        self.source = source
        self.line = line
        where = ""
        if source is not None:
            where = f"{source}:{line}: " if line is not None else f"{source}: "
        super().__init__(f"{where}{message}")


class ScenarioError(MrdError):
    """A scenario is well formed but makes no sense (start on an obstacle, duplicate goals, ...)."""


class WriteError(MrdError):
    """An output file could not be written whole (a full disk, a failed write): nothing was left under
    its name."""


class NoPathError(MrdError):
    """No path exists between start and goal on the current map."""

    exit_code = 1
    """A result, not a usage error: ``mrd path`` exits 1 when there is no path."""
