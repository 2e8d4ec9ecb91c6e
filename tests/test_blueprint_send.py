"""The default blueprint through Rerun's public calls (recorders/blueprint_send.py; issue 22: no private
third-party names). The memory bound is tests/test_recording_memory.py's, a failed disk write
tests/test_disk_full.py's (the layout never goes through a file), the layout on screen tests/test_viewer.py's
and tests/test_web_viewer.py's."""

from __future__ import annotations

import ast
import os
import sys
import threading
from pathlib import Path

import pytest
import rerun as rr
from mrd.recorders.blueprint import make_blueprint
from mrd.recorders.blueprint_send import FD_DIR, saved_blueprint

from mrd import schema

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("mrd", "recorders", "analysis")


def _own_underscore_names() -> set[str]:
    """Every ``_name`` mrd defines (functions, classes, attributes it assigns, parameters, imports)."""
    names: set[str] = set()
    for root in PACKAGES:
        for p in (REPO / root).rglob("*.py"):
            for n in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
                if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    names.add(n.name)
                elif isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store):
                    names.add(n.id)
                elif isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store):
                    names.add(n.attr)
                elif isinstance(n, ast.arg):
                    names.add(n.arg)
                elif isinstance(n, ast.alias):
                    names.add(n.asname or n.name.split(".")[0])
    return names


INTERNAL_MODULES = ("rerun_bindings",)
"""Packages' native cores, not their documented API (Rerun's is ``rerun``)."""


def private_third_party_uses(files: list[Path], own: set[str]) -> list[str]:
    """``x._name`` where mrd defines no ``_name`` (so it is someone else's private member), imports of
    ``_names`` or ``_modules`` from other packages, and imports of an internal module."""
    out = []
    for p in files:
        tree = ast.parse(p.read_text(encoding="utf-8"))
        for n in ast.walk(tree):
            mods = [a.name for a in n.names] if isinstance(n, ast.Import) else []
            mods += [n.module] if isinstance(n, ast.ImportFrom) and n.module else []
            out += [f"{p.name}:{n.lineno}: import {m}" for m in mods if m.split(".")[0] in INTERNAL_MODULES]
        stdlib = {a.asname or a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names
                  if a.name.split(".")[0] in sys.stdlib_module_names}  # fmt: skip
        for n in ast.walk(tree):
            if isinstance(n, ast.Attribute) and n.attr.startswith("_") and not n.attr.startswith("__"):
                documented = isinstance(n.value, ast.Name) and n.value.id in stdlib  # os._exit
                if n.attr not in own and not documented:
                    out.append(f"{p.name}:{n.lineno}: .{n.attr}")
            elif isinstance(n, ast.ImportFrom) and n.level == 0 and n.module:
                if n.module.split(".")[0] in ("mrd", *sys.stdlib_module_names):
                    continue
                private = [a.name for a in n.names if a.name.startswith("_")]
                if private or any(part.startswith("_") for part in n.module.split(".")):
                    out.append(f"{p.name}:{n.lineno}: from {n.module} import {', '.join(private) or '...'}")
    return out


def test_no_private_third_party_names_in_the_shipped_code() -> None:
    files = [p for root in PACKAGES for p in (REPO / root).rglob("*.py")]
    assert private_third_party_uses(files, _own_underscore_names()) == []


def test_the_private_name_check_sees_the_old_workaround(tmp_path: Path) -> None:
    """The check can fail: the workaround this module replaced used Rerun's private members."""
    old = tmp_path / "old.py"
    old.write_text(
        "import rerun as rr\nimport rerun_bindings\nfrom rerun._log import _x\n"
        "def send(rec, blueprint, new_blueprint):\n"
        "    stream = rr.RecordingStream._from_native(new_blueprint('mrd'))\n"
        "    blueprint._log_to_stream(stream)\n"
    )
    found = private_third_party_uses([old], _own_underscore_names())
    assert sorted(f.split(": ", 1)[1] for f in found) == [
        "._from_native", "._log_to_stream", "from rerun._log import _x", "import rerun_bindings"]  # fmt: skip


@pytest.mark.skipif(not FD_DIR.is_dir(), reason="needs /dev/fd")
def test_the_saved_layout_is_one_whole_blueprint_store_and_leaves_nothing_open(tmp_path: Path) -> None:
    bp = make_blueprint(12, 7, "standard", ["R1", "R2"], {"expansions": 30.0, "replan_us": 250.0})
    saved_blueprint(bp)  # the first call starts Rerun's own long-lived threads
    fds, threads = len(os.listdir(FD_DIR)), threading.active_count()
    for _ in range(5):
        data = saved_blueprint(bp)
    assert (len(os.listdir(FD_DIR)), threading.active_count()) == (fds, threads)
    assert data.startswith(schema.RRD_HEADER_MAGIC) and data[-12:-4] == schema.RRD_FOOTER_MAGIC
    path = tmp_path / "layout.rbl"
    path.write_bytes(data)
    reader = rr.chunk.RrdReader(path)
    (store,) = reader.blueprints()
    assert store.application_id == schema.APPLICATION_ID
    assert [s for s in reader.recordings() if s.kind == "recording"] == []
    ranges = []
    for chunk in reader.stream(store=store).to_chunks():
        d = chunk.to_record_batch().to_pydict()
        ranges += [v[0][0] for k, v in d.items() if k.startswith("ScalarAxis") and k.endswith("range")]
    assert sorted(ranges) == [[0.0, pytest.approx(33.0)], [0.0, pytest.approx(275.0)]]
