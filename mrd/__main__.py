"""The ``mrd`` console entry point (also ``python -m mrd``).

It imports nothing at module level: the command line itself (typer) and a command's libraries (numba,
Rerun, pandas) take a second or more to import, and a Ctrl-C in that time must end like a Ctrl-C at any
other moment, with status 130 and one line, never a traceback from inside an import. The commands that
decode recordings run in a forked child (``mrd.crash_guard``: the Rerun SDK can abort the process).
"""

from __future__ import annotations

import sys


def main() -> None:
    from mrd import crash_guard  # the standard library only, so that nothing has started a thread yet

    if crash_guard.wanted(sys.argv[1:]):  # fork first: importing Rerun starts threads
        sys.exit(crash_guard.run_forked(_run))
    _run()


def _run() -> None:
    if sys.argv[1:2] == ["--version"]:  # the root's eager option, answered before typer is imported
        from mrd import __version__

        sys.stdout.write(f"{__version__}\n")
        return
    try:
        from mrd.cli import main as cli_main

        cli_main()
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(130)


if __name__ == "__main__":
    main()
