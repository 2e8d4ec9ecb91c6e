"""Every Python and shell example in README.md and docs/ is run, so a documented call that fails or silently
returns nothing fails the suite (``analyze_files(["runs/"])`` once returned an empty table).

How a fenced block is treated:

* ``python`` blocks run: with ``>>>`` prompts as doctests (the shown output is the expected answer),
  otherwise as a script, each in a fresh copy of a sandbox folder that holds what the docs name
  (``runs/``, ``sweep.toml``, ``mrd-paper-demo.rrd``, ...; see ``sandbox``);
* shell blocks (``bash``/``sh``/``shell``, or untagged blocks whose every command starts with ``mrd``,
  ``python``, ``pip`` or ``dask``) run line by line under ``bash -e`` there, with this interpreter's
  ``mrd``; ``pip install`` lines are not run (the test environment has every extra installed);
* a block after ``<!-- docs-test: synopsis -->`` is a grammar, not a call (``[--opt]``, ``MAP``): each
  ``mrd`` command in it must exist with every option it names (its ``--help``), each script or module
  named must exist;
* a block after ``<!-- docs-test: skip: <reason> -->`` is not run; the reason is required.
"""

from __future__ import annotations

import atexit
import doctest
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

from tests import cli_server

ROOT = Path(__file__).resolve().parents[1]
DOC_FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(
    r"(?:^<!--\s*docs-test:\s*(?P<mark>[^>]*?)\s*-->\s*\n)?^```(?P<lang>[\w-]*)[ \t]*\n(?P<body>.*?)^```",
    re.M | re.S,
)
SHELL_LANGS = ("bash", "sh", "shell")
COMMANDS = ("mrd", "python", "python3", "pip", "dask")
ENV_ASSIGNMENT = re.compile(r"^[A-Z_][A-Z0-9_]*=\S*$")


@dataclass(frozen=True)
class Example:
    doc: Path
    line: int
    kind: str  # "python" | "shell"
    mark: str  # "" (run) | "synopsis" | "skip: why"
    body: str

    @property
    def name(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"


def _commands(body: str) -> list[list[str]]:
    """Each command of a shell block as words, comments and env assignments dropped; split at ``&&``."""
    out = []
    for raw in body.splitlines():
        line = raw.split(" #", 1)[0].strip() if not raw.lstrip().startswith("#") else ""
        for part in line.split("&&"):
            words = part.split()
            while words and ENV_ASSIGNMENT.match(words[0]):
                words = words[1:]
            if words:
                out.append(words)
    return out


def _is_shell(lang: str, body: str) -> bool:
    if lang in SHELL_LANGS:
        return True
    commands = _commands(body)
    return lang == "" and bool(commands) and all(c[0] in COMMANDS for c in commands)


def examples() -> list[Example]:
    found = []
    for doc in DOC_FILES:
        text = doc.read_text()
        for m in FENCE.finditer(text):
            lang, body, mark = m.group("lang"), m.group("body"), (m.group("mark") or "").strip()
            kind = "python" if lang == "python" else "shell" if _is_shell(lang, body) else ""
            if kind:
                found.append(Example(doc, text.count("\n", 0, m.start("body")) + 1, kind, mark, body))
    return found


EXAMPLES = examples()


def test_the_docs_have_examples_and_every_one_is_run_checked_or_skipped_for_a_reason() -> None:
    assert len(EXAMPLES) >= 10
    for ex in EXAMPLES:
        assert ex.mark in ("", "synopsis") or re.fullmatch(r"skip: \S.*", ex.mark), (ex.name, ex.mark)
    run = [ex for ex in EXAMPLES if not ex.mark]
    assert len(run) >= 8, [ex.name for ex in run]


# ---- the sandbox: what the examples name ---------------------------------------------------------------
SPEC = """\
scenarios = ["paper/cst3-n", "paper/demo"]
planners = ["mrdstar", "naive"]
"""


@cache
def _env() -> dict[str, str]:
    """This interpreter's ``mrd``, as the warm test server's shim (``tests/cli_server.py``: the same
    command without its imports on every call) when that can run it, else the real one."""
    folder = tempfile.mkdtemp(prefix="mrd-docs-bin-")
    atexit.register(shutil.rmtree, folder, True)
    shim, extra = cli_server.shim_dir(Path(folder))
    bin_dir = str(Path(sys.executable).parent)
    path = os.pathsep.join([*([str(shim)] if extra else []), bin_dir, os.environ.get("PATH", "")])
    return {**os.environ, **extra, "PATH": path,
            "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}  # fmt: skip


def _mrd(folder: Path, *args: str) -> None:
    r = cli_server.run(list(args), cwd=folder, env=_env(), timeout=900)
    assert r.returncode == 0, (args, r.stdout[-2000:], r.stderr[-2000:])


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with every file the examples read: recordings of two scenes by both planners, a small
    batch spec and its finished batch. Each example runs in a copy of it."""
    box = tmp_path_factory.mktemp("docs-sandbox")
    _mrd(box, "record")  # mrd-paper-demo.rrd
    _mrd(box, "record", "paper/demo", "paper/cst3-n", "-o", "runs/")
    _mrd(box, "record", "paper/demo", "paper/cst3-n", "-o", "runs-mrdstar/")
    _mrd(box, "record", "paper/demo", "paper/cst3-n", "--planner", "naive", "-o", "runs-naive/")
    (box / "sweep.toml").write_text(SPEC)
    (box / "spec.toml").write_text(SPEC)
    _mrd(box, "batch", "sweep.toml", "--out", "sweep", "--workers", "1")
    _mrd(box, "batch", "sweep.toml", "--out", "out", "--workers", "1")
    return box


def _copy(sandbox: Path, tmp_path: Path) -> Path:
    here = tmp_path / "box"
    shutil.copytree(sandbox, here, symlinks=True)
    return here


# ---- running them --------------------------------------------------------------------------------------
def _run_python(ex: Example, folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    if ">>>" in ex.body:
        monkeypatch.chdir(folder)
        test = doctest.DocTestParser().get_doctest(ex.body, {}, ex.name, str(ex.doc), ex.line)
        runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
        out: list[str] = []
        runner.run(test, out=out.append)
        assert runner.failures == 0 and runner.tries > 0, "".join(out)
        return
    script = folder / "example.py"
    script.write_text(ex.body)
    r = cli_server.run_python(script, cwd=folder, env=_env(), timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]


def _run_shell(ex: Example, folder: Path) -> None:
    lines = [ln for ln in ex.body.splitlines() if not ln.strip().startswith("pip install")]
    r = subprocess.run(["bash", "-euo", "pipefail", "-c", "\n".join(lines)], cwd=folder, env=_env(),
                       capture_output=True, text=True, timeout=1800)  # fmt: skip
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-3000:])


@cache
def _help(command: str) -> str:
    args = [command, "--help"] if command else ["--help"]
    r = cli_server.run(args, env=_env(), timeout=300)
    assert r.returncode == 0, (command, r.stderr)
    return r.stdout


OPTION = re.compile(r"(?<![\w-])(--[a-z][a-z0-9-]*|-[a-zA-Z])(?![\w-])")


def _check_synopsis(ex: Example) -> None:
    for words in _commands(ex.body):
        line = " ".join(words)
        if words[0] == "mrd":
            command = words[1] if len(words) > 1 and not words[1].startswith("-") else ""
            text = _help(command)
            for option in OPTION.findall(line):
                assert re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", text), (ex.name, line, option)
        elif words[0] in ("python", "python3") and len(words) > 1:
            if words[1] == "-m":
                assert (ROOT / words[2].replace(".", "/")).with_suffix(".py").exists() or (
                    ROOT / words[2].replace(".", "/") / "__main__.py"
                ).exists(), (ex.name, line)
            else:
                assert (ROOT / words[1]).is_file(), (ex.name, line)


CHECKED = [ex for ex in EXAMPLES if not ex.mark.startswith("skip")]


@pytest.mark.parametrize("ex", CHECKED, ids=[ex.name for ex in CHECKED])
def test_the_example_runs(ex: Example, request: pytest.FixtureRequest, tmp_path: Path,
                          monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    if ex.mark == "synopsis":
        _check_synopsis(ex)
        return
    folder = _copy(request.getfixturevalue("sandbox"), tmp_path)
    if ex.kind == "python":
        _run_python(ex, folder, monkeypatch)
    else:
        _run_shell(ex, folder)


def test_the_synopsis_check_fails_what_it_must() -> None:
    """The checker itself: an option a command does not have, or a script that is not there, fails."""
    for body in ("mrd analyze RUN.rrd --no-such-option\n", "python benchmarks/no_such_bench.py\n"):
        with pytest.raises(AssertionError):
            _check_synopsis(Example(ROOT / "README.md", 1, "shell", "synopsis", body))
    _check_synopsis(Example(ROOT / "README.md", 1, "shell", "synopsis", "mrd analyze X [--format csv]\n"))


def test_shlex_can_split_every_shell_example() -> None:
    """Quotes in the shell examples are balanced (a copy-paste would otherwise hang at a prompt)."""
    for ex in EXAMPLES:
        if ex.kind == "shell":
            for raw in ex.body.splitlines():
                shlex.split(raw, comments=True)


NOTEBOOKS = sorted((ROOT / "docs" / "examples").glob("*.py"))
"""Notebook-style examples: ``# %%`` cells, run whole as a script."""


def test_there_is_a_notebook_example() -> None:
    assert any("# %%" in p.read_text() for p in NOTEBOOKS), NOTEBOOKS


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.name)
def test_the_notebook_example_runs(notebook: Path, tmp_path: Path) -> None:
    r = cli_server.run_python(notebook, cwd=tmp_path, env=_env(), timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip(), "the notebook printed nothing"
