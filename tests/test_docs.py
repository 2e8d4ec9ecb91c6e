"""Docs that show data must show the data the code uses."""

from __future__ import annotations

from pathlib import Path

from mrd.auv import PAPER_READING, ascii_drawing

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_auv_drawings_in_docs_match_the_template_data() -> None:
    text = (DOCS / "auv-templates.md").read_text()
    for template in (PAPER_READING.auvt1, PAPER_READING.auvt2, PAPER_READING.auvt3):
        section = text.split(f"### {template.name} ")[1].split("```")[1]
        rows = section.strip("\n").splitlines()[1:]  # skip "text" / header line
        rows = [r for r in rows if not r.startswith("N ")]
        for h in range(8):
            drawn = "\n".join(r.split("   ")[h] for r in rows)
            assert drawn == ascii_drawing(template, h), (template.name, h)
