"""The schema as data (``mrd.schema``): docs/recording-schema.md's tables are rendered from it, and what the
recorder writes is exactly what the table lists, read back from files with ``rr.chunk.RrdReader`` (never
through mrd code): every (entity, static or not, component) of a recording at a detail level is in the
table at that level, with the table's Arrow type and Rerun component type, and every entry of the table
at that level is written by one of a few runs chosen to cover the conditional ones (up to and beyond 16
robots, escapes, discovered obstacles, g/rhs fields)."""

from __future__ import annotations

import itertools
import re
from dataclasses import replace
from pathlib import Path

import pytest
import rerun as rr
from mrd.analysis import names as n
from mrd.recorders import RerunRecorder, record_run

from mrd import schema
from mrd.scenario_files import load_scenario
from mrd.simulate import iter_run

DOC = Path(__file__).resolve().parents[1] / "docs" / "recording-schema.md"
SCENES = ("paper/demo", "deadlock/door-2", "deadlock/room-8x8-20", "paper/demo@5")
"""``@k``: stopped after k steps (robots not at their goals get a marker at every detail)."""


@pytest.mark.parametrize("table", schema.SCHEMA_TABLES)
def test_docs_embed_the_schema_tables_from_the_schema(table: str) -> None:
    text = DOC.read_text()
    begin, end = f"<!-- schema-table:{table}:begin -->", f"<!-- schema-table:{table}:end -->"
    block = text.split(begin)[1].split(end)[0]
    assert block.strip() == schema.schema_markdown(table).strip(), "run python tools/schema_docs.py"


def _pattern(path: str) -> re.Pattern[str]:
    return re.compile(re.escape(path).replace(re.escape("<id>"), "[^/]+") + "$")


_PATTERNS = [(_pattern(e.path), e) for e in schema.ENTITIES]


Written = dict[tuple[str, bool, str], tuple[str, str]]
"""(entity path in the table, static, component) -> (Arrow instance type, Rerun component type)."""


def _written(path: Path) -> Written:
    out: Written = {}
    for chunk in rr.chunk.RrdReader(path).store().stream().to_chunks():
        entity = str(chunk.entity_path)
        if entity.startswith("/__properties"):
            continue
        matches = [e.path for p, e in _PATTERNS if p.match(entity)]
        rb = chunk.to_record_batch()
        for f in rb.schema:
            md = f.metadata or {}
            if md.get(b"rerun:kind") != b"data":
                continue
            name = md[b"rerun:component"].decode()
            where = matches[0] if matches else entity
            arrow = str(f.type.value_type) if hasattr(f.type, "value_type") else str(f.type)
            out[(where, chunk.is_static, name)] = (arrow, md.get(b"rerun:component_type", b"").decode())
    return out


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Written]:
    d = tmp_path_factory.mktemp("schema")
    out: dict[str, Written] = {}
    for detail, scene in itertools.product(schema.DETAILS, SCENES):
        path = d / f"{detail}-{scene.replace('/', '-')}.rrd"
        name, _, limit = scene.partition("@")
        sc = load_scenario(name)
        sc = replace(sc, max_steps=int(limit)) if limit else sc
        events = iter_run(sc, "mrdstar", capture_fields=detail == "full", plans=detail != "summary")
        record_run(events, RerunRecorder(path, detail))
        out.setdefault(detail, {}).update(_written(path))
    return out


@pytest.mark.parametrize("detail", schema.DETAILS)
def test_recordings_write_exactly_the_table(written: dict[str, Written], detail: str) -> None:
    table = {
        (e.path, c.static, c.name): c
        for e in schema.ENTITIES
        for c in e.components
        if detail in e.levels_of(c)
    }
    got = written[detail]
    assert sorted(set(got) - set(table)) == [], "written but not in mrd.schema"
    assert sorted(set(table) - set(got)) == [], "in mrd.schema but never written"
    for key, c in table.items():
        arrow, rerun_type = got[key]
        assert rerun_type == (c.component_type or ""), key
        if c.arrow != schema.RERUN:
            assert arrow == c.arrow, key


def test_read_columns_name_analysis_columns() -> None:
    """Every ``column`` of the table names a table of the loader and, where given, one of its columns."""
    from mrd.analysis.load import TABLE_COLUMNS

    tables = {**TABLE_COLUMNS, "maps": [], "sensed": []}
    columns = [c.column for e in schema.ENTITIES for c in e.components if c.column]
    columns += [p.column for p in schema.PROPERTIES_TABLE if p.column]
    for spec in columns:
        for part in spec.split(", "):
            table, _, column = part.partition(".")
            assert table in tables, spec
            assert not column or column in tables[table], spec
    assert n.STEP in TABLE_COLUMNS["steps"]


def test_properties_are_one_list_written_whole(tmp_path: Path) -> None:
    path = tmp_path / "demo.rrd"
    record_run(iter_run(load_scenario("paper/demo"), "mrdstar"), RerunRecorder(path, "summary"))
    written: list[str] = []
    for chunk in rr.chunk.RrdReader(path).store().stream().filter(content=schema.PROPERTIES).to_chunks():
        rb = chunk.to_record_batch()
        written += [f.name for f in rb.schema if (f.metadata or {}).get(b"rerun:kind") == b"data"]
    assert sorted(written) == sorted(p.name for p in schema.PROPERTIES_TABLE)
    assert len({p.name for p in schema.PROPERTIES_TABLE}) == len(schema.PROPERTIES_TABLE)


def test_a_property_added_to_the_table_is_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The extension point for new run settings: one ``Property`` line, nothing else in the writer."""
    extra = schema.Property("robots_again", "str[]", "start", "test only", attr="robot_ids")
    monkeypatch.setattr(schema, "PROPERTIES_TABLE", (*schema.PROPERTIES_TABLE, extra))
    path = tmp_path / "demo.rrd"
    record_run(iter_run(load_scenario("paper/demo"), "mrdstar"), RerunRecorder(path, "summary"))
    values = {}
    for chunk in rr.chunk.RrdReader(path).store().stream().filter(content=schema.PROPERTIES).to_chunks():
        rb = chunk.to_record_batch()
        values.update({name: rb.column(name)[0].as_py() for name in rb.schema.names})
    assert values["robots_again"] == ["R1", "R2", "R3", "R4"]
