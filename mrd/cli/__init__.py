"""The ``mrd`` command line. Each command lives in its own module and registers itself on ``app``.

Errors a user can cause (bad files, bad arguments) print ``error: <message>`` on one line of stderr and
exit with status 2, never a traceback: ``MrdError``s from the commands and click's usage errors (a bad
option value, an unknown option or command, a missing argument) alike, all in ``main``.
"""

from __future__ import annotations

import sys

import typer

from mrd.errors import MrdError, one_line, shown

app = typer.Typer(
    name="mrd",
    help="MR-D* Lite multi-robot path planning: plan, record every step to Rerun, analyse runs.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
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
    typer.echo(f"error: {one_line(message)}", err=True)
    return typer.Exit(code)


COMMANDS = {
    "path": "path", "run": "run", "scenarios": "run", "record": "record", "view": "record",
    "analyze": "analyze", "compare": "analyze", "plot": "analyze", "batch": "batch", "replay": "replay",
    "export": "replay", "serve": "serve",
}  # fmt: skip
"""The module of each command. A call of a command imports only its module (``mrd analyze`` starts without
the planners, ``mrd view`` without the analysis); ``mrd --help`` and an unknown command import them all.
No command module imports numba (``mrd.dstar_fast`` loads the kernel on its first search):
tests/test_startup.py."""


def _register(command: str | None = None) -> None:
    """Add the commands to ``app`` (modules register theirs when imported): all of them, or only the
    module of ``command``."""
    if command in COMMANDS:
        __import__(f"mrd.cli.{COMMANDS[command]}")
        return
    for name in ("path", "run", "record", "analyze", "batch", "replay", "serve"):
        try:
            __import__(f"mrd.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"mrd.cli.{name}":
                raise


def main(argv: list[str] | None = None) -> None:
    """The ``mrd`` entry point: runs the command and turns every user error into one ``error:`` line.

    Typer's usage errors (a bad option value, an unknown option or command, a missing argument) are
    ``typer.TyperException``s carrying click's context. A command called without the arguments it needs
    (``mrd``, ``mrd batch``) raises one with an empty message after printing its help: status 2."""
    args = sys.argv[1:] if argv is None else argv
    if sys.stderr.isatty():  # one line before the kernel's first compilation (mrd.kernel_cache)
        from mrd import kernel_cache

        kernel_cache.on_cold = lambda cache: typer.echo(kernel_cache.note(cache), err=True)
    _register(next((a for a in args if not a.startswith("-")), None))  # the root takes no option values
    try:
        code = app(args=argv, prog_name="mrd", standalone_mode=False)
    except typer.TyperException as exc:
        ctx = getattr(exc, "ctx", None)
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        if not message.strip():  # the help was shown
            sys.exit(2)
        where = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
        typer.echo(f"error: {one_line(message)}{where}", err=True)
        sys.exit(2)
    except typer.Abort:
        typer.echo("error: interrupted", err=True)
        sys.exit(130)
    except MrdError as exc:
        typer.echo(f"error: {one_line(str(exc))}", err=True)
        sys.exit(exc.exit_code)
    except MemoryError as exc:  # an allocation no estimate caught (mrd.memory checks the known ones first)
        detail = one_line(str(exc), 200)
        typer.echo(f"error: out of memory{f' ({detail})' if detail else ''}", err=True)
        sys.exit(2)
    except OSError as exc:  # a path the OS refuses (name too long, permissions...), not mapped nearer
        where = f"{shown(exc.filename)}: " if exc.filename else ""
        typer.echo(f"error: {where}{one_line(exc.strerror or str(exc))}", err=True)
        sys.exit(2)
    except RuntimeError as exc:  # Path.resolve() before Python 3.13: "Symlink loop from '<path>'"
        if not str(exc).startswith("Symlink loop from "):
            raise
        path = str(exc).removeprefix("Symlink loop from ")
        typer.echo(f"error: {one_line(path, 200)}: too many levels of symbolic links (a loop)", err=True)
        sys.exit(2)
    except ValueError as exc:
        if "null byte" not in str(exc):  # os functions refuse a NUL in a path with ValueError
            raise
        typer.echo("error: a file name contains a NUL byte", err=True)
        sys.exit(2)
    sys.exit(code if isinstance(code, int) else 0)
