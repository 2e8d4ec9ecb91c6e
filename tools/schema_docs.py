"""Rewrite the tables of docs/recording-schema.md from ``mrd.schema`` (between its ``schema-table``
markers), after a change of the schema table: ``python tools/schema_docs.py``. tests/test_schema.py fails
while the doc and the table disagree."""

from __future__ import annotations

from pathlib import Path

from mrd import schema

DOC = Path(__file__).resolve().parents[1] / "docs" / "recording-schema.md"


def main() -> None:
    text = DOC.read_text()
    for table in schema.SCHEMA_TABLES:
        begin, end = f"<!-- schema-table:{table}:begin -->", f"<!-- schema-table:{table}:end -->"
        head, rest = text.split(begin)
        _, tail = rest.split(end)
        text = f"{head}{begin}\n{schema.schema_markdown(table)}\n{end}{tail}"
    DOC.write_text(text)


if __name__ == "__main__":
    main()
