"""The ``mrd`` command line. Each command lives in its own module and registers itself on ``app``.

Errors a user can cause (bad files, bad arguments) are ``MrdError``s: they print ``error: <message>`` on
stderr and exit with status 2, never a traceback.
"""

from __future__ import annotations

import sys

import typer

from mrd.errors import MrdError

app = typer.Typer(
    name="mrd",
    help="MR-D* Lite multi-robot path planning: plan, record every step to Rerun, analyse runs.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback(invoke_without_command=True)
def _root(
    ctx: typer.Context,
    version: bool = typer.Option(False, "--version", help="Print the mrd version and exit.", is_eager=True),
) -> None:
    """MR-D* Lite multi-robot path planning: plan, record every step to Rerun, analyse runs."""
    if version:
        from mrd import __version__

        typer.echo(__version__)
        raise typer.Exit(0)
    if ctx.invoked_subcommand is None:
        typer.echo(ctx.get_help())
        raise typer.Exit(0)


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print a one-line error and return the Exit to raise."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


def _register() -> None:
    # imported for their side effect of adding commands to ``app``
    from mrd.cli import path as _path  # noqa: F401

    for name in ("run", "record", "analyze", "batch"):
        try:
            __import__(f"mrd.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"mrd.cli.{name}":
                raise


def main() -> None:
    _register()
    try:
        app()
    except MrdError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)
