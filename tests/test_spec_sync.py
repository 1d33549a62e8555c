"""The syntax tables of docs/ and the syntax code are the same thing."""
from __future__ import annotations

from pathlib import Path

from famc.conformance import spec
from famc.bitstream.syntax import STRUCTURES

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_docs_tables_match_code():
    spec.load_all_structures()
    problems = spec.check(sorted(DOCS.glob("*.md")))
    assert problems == []


def test_every_element_has_a_descriptor_and_a_range():
    spec.load_all_structures()
    for name, fn in STRUCTURES.items():
        for row in spec.structure_rows(fn):
            if row.element:
                assert row.descriptor, (name, row.element)
                assert row.legal, (name, row.element)


def test_check_detects_a_stale_table(tmp_path):
    spec.load_all_structures()
    text = (DOCS / "bitstream.md").read_text(encoding="utf-8")
    stale = text.replace("| &nbsp;&nbsp;&nbsp;&nbsp;num_faces | ue(v) |", "| &nbsp;&nbsp;&nbsp;&nbsp;num_faces | u(16) |")
    assert stale != text
    path = tmp_path / "bitstream.md"
    path.write_text(stale, encoding="utf-8")
    assert any("differ" in p for p in spec.check([path]))
