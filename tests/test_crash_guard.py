"""`mrd analyze`/`compare`/`plot` survive the Rerun SDK aborting the process on a damaged recording.

The fixture is a real crash of rerun-sdk 0.47 found by the fuzz (tests/damaged_recordings/README.md), not
a stand-in: the unguarded run must die of SIGABRT, or the guard is not what the first tests show."""

from __future__ import annotations

import lzma
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent / "damaged_recordings"
pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the guard forks (POSIX)")


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("damaged")
    crash = d / "damaged run.rrd"
    crash.write_bytes(lzma.decompress((HERE / "sdk-abort.rrd.xz").read_bytes()))
    good = d / "good.rrd"
    mrd(["record", "paper/cst3-n", "-o", str(good), "--detail", "summary"], check=True)
    return {"crash": crash, "good": good, "dir": d}


def mrd(args: list[str], check: bool = False, **env: str) -> subprocess.CompletedProcess[str]:
    """The real entry point, as a user's shell runs it (``python -m mrd`` is the console script's main)."""
    full = {k: v for k, v in os.environ.items() if k != "RUST_BACKTRACE"}  # Rust's default unless asked
    full.update(env)
    p = subprocess.run([sys.executable, "-m", "mrd", *args], capture_output=True, text=True, env=full,
                       timeout=600)  # fmt: skip
    if check:
        assert p.returncode == 0, p.stderr
    return p


def test_without_the_guard_the_sdk_aborts_the_process(files: dict[str, Path]) -> None:
    p = mrd(["analyze", str(files["crash"])], MRD_NO_FORK="1")
    assert p.returncode == -signal.SIGABRT, (p.returncode, p.stderr[-2000:])
    assert "panicked" in p.stderr


@pytest.mark.parametrize("command", ["analyze", "compare", "plot"])
def test_a_crash_of_the_sdk_is_one_error_line_naming_the_file(files: dict[str, Path], command: str) -> None:
    crash, good = files["crash"], files["good"]
    args = {"analyze": ["analyze", str(crash)], "compare": ["compare", str(good), str(crash)],
            "plot": ["plot", str(crash), "-o", str(files["dir"] / "p.png")]}[command]  # fmt: skip
    p = mrd(args)
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error:")]
    assert errors == lines[-1:], lines  # the SDK's own panic message (3 lines) may come first
    assert "Rerun SDK crashed (SIGABRT)" in errors[0] and "damaged run.rrd" in errors[0], errors
    assert "Traceback" not in p.stderr
    assert not (files["dir"] / "p.png").exists()


def test_a_rust_backtrace_is_printed_only_when_asked_for(files: dict[str, Path]) -> None:
    quiet = mrd(["analyze", str(files["crash"])])
    loud = mrd(["analyze", str(files["crash"])], RUST_BACKTRACE="1")
    assert len(quiet.stderr.splitlines()) <= 6 < len(loud.stderr.splitlines()), quiet.stderr


def test_the_guarded_command_prints_and_exits_as_the_command_itself(files: dict[str, Path]) -> None:
    good, missing = str(files["good"]), str(files["dir"] / "no.rrd")
    for args in (["analyze", good, "--format", "json"], ["analyze", missing], ["compare", good],
                 ["analyze", "--help"]):  # fmt: skip
        guarded, direct = mrd(args), mrd(args, MRD_NO_FORK="1")
        assert (guarded.returncode, guarded.stdout, guarded.stderr) == (
            direct.returncode, direct.stdout, direct.stderr), args  # fmt: skip
