"""Commands that do not plan never import numba (issue 24, "Cold start"): each command line runs through the
console entry (``mrd.__main__.main``) in a fresh ``python -c`` process, which then reports the heavy
libraries it imported. ``mrd --version`` imports no third-party library at all, the help texts no Rerun and
no pandas. ``mrd run`` does import numba: the check sees an import when there is one."""

from __future__ import annotations

import json
import lzma
import os
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("numba", "rerun", "pandas", "pyarrow", "matplotlib", "scipy", "typer")
FIXTURE = Path(__file__).resolve().parent / "old_recordings" / "demo-standard.rrd.xz"

CHILD = """
import json, sys
argv, report = json.loads(sys.argv[1]), sys.argv[2]
sys.argv = ["mrd", *argv]
code = 0
try:
    from mrd.__main__ import main
    main()
except SystemExit as exc:
    code = exc.code
with open(report, "w") as fh:
    json.dump({"code": code, "modules": sorted(m for m in HEAVY if m in sys.modules)}, fh)
""".replace("HEAVY", repr(HEAVY))


def imported(argv: list[str], cwd: Path) -> tuple[object, set[str]]:
    """The exit status of ``mrd ARGV`` and the heavy modules it imported (in one process: MRD_NO_FORK)."""
    report = cwd / "report.json"
    env = {**os.environ, "MRD_NO_FORK": "1"}
    r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(argv), str(report)], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert report.is_file(), r.stderr[-3000:]
    got = json.loads(report.read_text())
    return got["code"], set(got["modules"])


@pytest.fixture(scope="module")
def rrd(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("startup") / "demo.rrd"
    path.write_bytes(lzma.decompress(FIXTURE.read_bytes()))
    return path


def test_version_imports_no_third_party_library(tmp_path: Path) -> None:
    code, mods = imported(["--version"], tmp_path)
    assert code in (0, None) and mods == set()


HELP = [["--help"], ["run", "--help"], ["record", "--help"], ["view", "--help"], ["analyze", "--help"],
        ["compare", "--help"], ["plot", "--help"], ["serve", "--help"], ["batch", "--help"],
        ["path", "--help"], ["replay", "--help"], ["scenarios"]]  # fmt: skip


@pytest.mark.parametrize("argv", HELP, ids=" ".join)
def test_help_and_listing_import_neither_numba_nor_rerun(tmp_path: Path, argv: list[str]) -> None:
    code, mods = imported(argv, tmp_path)
    assert code in (0, None)
    assert not mods & {"numba", "rerun", "pandas", "matplotlib", "scipy"}, mods


def test_commands_that_read_recordings_do_not_import_numba(tmp_path: Path, rrd: Path) -> None:
    """analyze, plot and compare decode recordings (Rerun, pandas) but plan nothing; view and serve start
    Rerun's own programs (here stopped by a bad argument, after their imports)."""
    (tmp_path / "a").mkdir()
    (tmp_path / "notes.txt").write_text("not a recording\n")
    cases = [
        (["analyze", str(rrd)], 0, {"rerun", "pandas"}),
        (["plot", str(rrd), "-o", str(tmp_path / "p.png")], 0, {"matplotlib"}),
        (["compare", str(rrd.parent), str(rrd.parent)], None, set()),
        (["view", str(tmp_path / "notes.txt")], 2, set()),
        (["serve", str(tmp_path / "a" / "missing")], 2, set()),
    ]
    for argv, want_code, needs in cases:
        code, mods = imported(argv, tmp_path)
        if want_code is not None:
            assert code == want_code, (argv, code)
        assert "numba" not in mods and needs <= mods, (argv, mods)
    assert (tmp_path / "p.png").stat().st_size > 0


def test_a_run_imports_numba_so_the_check_can_fail(tmp_path: Path) -> None:
    code, mods = imported(["run", "paper/demo"], tmp_path)
    assert code in (0, None) and "numba" in mods
