"""The memory estimate (docs/scenario-format.md: 128 bytes per robot and cell + 64 per cell) is checked
before a search allocates, by every command that builds one."""

from __future__ import annotations

from pathlib import Path

import pytest

from mrd.cli import main

MAP = "type octile\nheight 3\nwidth 4\nmap\n....\n....\n....\n"  # 12 cells: 12*128 + 12*64 = 2,304 bytes


def _mrd(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        main(args)
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_mrd_path_refuses_a_search_over_the_limit(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                  monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    m = tmp_path / "m.map"
    m.write_text(MAP)
    monkeypatch.setenv("MRD_MAX_MEMORY", "2303")
    code, out, err = _mrd(["path", str(m), "--start", "0,0", "--goal", "3,2"], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("error: the path search needs about 2.25 KiB") and "MRD_MAX_MEMORY" in err
    monkeypatch.setenv("MRD_MAX_MEMORY", "2304")  # exactly the estimate: allowed
    code, out, err = _mrd(["path", str(m), "--start", "0,0", "--goal", "3,2"], capsys)
    assert code == 0 and out.startswith("length: 3"), err


def test_the_distance_field_cache_stays_within_its_bytes(monkeypatch: pytest.MonkeyPatch) -> None:
    import numpy as np
    from mrd.analysis import metrics
    from mrd.analysis.field_cache import FieldCache

    truth = np.zeros((20, 30), dtype=np.uint8)
    truth[5:15, 10] = 1
    one = 20 * 30 * 8 + 20 * 30  # a float64 field and its mask bytes: 5,400 bytes
    monkeypatch.setattr(metrics, "_fields", FieldCache(3 * one))
    goals = [(x, 0) for x in range(8)]
    first = [metrics.distance_field(truth, g).copy() for g in goals]
    assert len(metrics._fields) == 3 and metrics._fields.bytes == 3 * one  # the three most recent
    again = [metrics.distance_field(truth, g) for g in goals]  # evicted ones are computed anew, alike
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert metrics._fields.bytes <= 3 * one
    monkeypatch.setattr(metrics, "_fields", FieldCache(one - 1))  # a field larger than the bound: not kept
    metrics.distance_field(truth, (0, 0))
    assert len(metrics._fields) == 0
