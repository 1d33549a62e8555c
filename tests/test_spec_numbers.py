"""Issue 17: the specification numbers each clause and table once and keeps the implementation out.

The specification is docs/bitstream.md and the files its document map names.
What the tests below hold it to:

* **Clauses.** A clause heading is a Markdown heading whose text starts with a
  clause number (``## 7.4.1 Segment syntax``, ``# 9 CABAC``) or an annex
  (``## Annex A ...``). Each number is the heading of one clause in one file;
  the sub-clauses of a clause are numbered 1, 2, ... without a gap; and the
  document map of bitstream.md places every clause: a listed clause is a
  heading of the file it names, and an unlisted one is in the file of the
  nearest listed clause before it in clause order.
* **Tables.** A table caption is ``**Table N-M — ...**`` or a heading
  ``Table N-M — ...``. Each number is captioned once, N is the clause the
  caption stands in, the tables of a clause are numbered 1, 2, ... without a
  gap, and every reference ``Table N-M`` in docs/ names a caption (references
  to ``H.264 Table ...`` are to that standard).
* **No implementation identifiers in normative text.** Normative text is every
  line of the specification except a section whose heading says
  *informative* (with its subsections), and the rest of a paragraph, list item
  or table row from the word ``Informative:`` on. In it there is no

  1. ``famc.`` module path, nor a dotted name ``a.b`` in code (backticks, a
     code block or a table);
  2. path of a Python file (``….py``);
  3. name defined at the top level of a module of the package (a function, a
     class, a constant of bitstream/, decoder/, encoder/, conformance/, or a
     public method or property of one of its classes) that is not also a name
     of the specification: a syntax structure or element (of the generated
     tables, an element written with its descriptor, or the element column of
     a hand-written table), a name that heads a clause (``9.5.3 TU``), a name
     the normative text defines (``NAME = value``), or a unit type of
     Table 6-1. Every identifier of two or more characters in a backtick span
     is checked; in code blocks, tables and prose, those that look like code
     (with an underscore or an inner capital letter);
  4. call of a Python builtin (``int(``, ``min(``, ``max(``, ``len(`` …) in code;
     the specification's functions are those of 5.1 (``Min``, ``Max`` …).
"""
from __future__ import annotations

import ast
import re
from collections import defaultdict
from pathlib import Path

import pytest

from famc.bitstream.syntax import STRUCTURES
from famc.conformance import spec

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
MAIN = DOCS / "bitstream.md"
PACKAGES = ("bitstream", "decoder", "encoder", "conformance")

_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*$")
_CLAUSE = re.compile(r"^(?:Clause\s+)?(\d+(?:\.\d+)*)(?=\s|$)|^(Annex [A-Z])\b")
_CAPTION = re.compile(r"^(?:\*\*|#{1,6}\s+)Table (\d+)-(\d+) — ")
_TABLE_REF = re.compile(r"(H\.264\s+|ISO/IEC[^|]{0,20}\s)?Table (\d+)-(\d+)")
_FENCE = re.compile(r"^\s*```")


def _lines(path: Path) -> list[tuple[int, str, bool]]:
    """``(line number, text, inside a code block)`` of a Markdown file."""
    out, fenced = [], False
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if _FENCE.match(line):
            fenced = not fenced
            out.append((i, line, True))
            continue
        out.append((i, line, fenced))
    return out


def _key(number: str) -> tuple:
    """Clause order: numbers by their parts, annexes after every number."""
    if number.startswith("Annex"):
        return (10 ** 6, ord(number[-1]))
    return tuple(int(p) for p in number.split("."))


# ----------------------------------------------------------------------------- the document map

def document_map() -> dict[str, str]:
    """``{clause: file name}`` from the table under 'Document map' in bitstream.md."""
    text = MAIN.read_text(encoding="utf-8")
    section = text.split("## Document map", 1)[1].split("\n## ", 1)[0]
    out: dict[str, str] = {}
    for row in section.splitlines():
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        if len(cells) != 3 or not _CLAUSE.match(cells[0]) or cells[0] == "clause":
            continue
        link = re.search(r"\(([\w.-]+\.md)\)", cells[2])
        out[cells[0]] = link.group(1) if link else MAIN.name
    return out


def spec_files() -> list[Path]:
    return sorted({DOCS / name for name in document_map().values()} | {MAIN})


def clause_headings() -> list[tuple[str, Path, int]]:
    """``(number, file, line)`` of every clause heading of the specification."""
    found = []
    for path in spec_files():
        for i, line, code in _lines(path):
            m = None if code else _HEADING.match(line)
            c = _CLAUSE.match(m.group(2)) if m else None
            if c:
                found.append((c.group(1) or c.group(2), path, i))
    return found


def test_document_map_names_the_specification_files():
    names = {p.name for p in spec_files()}
    assert {"bitstream.md", "mesh.md", "skinning-model.md", "transforms.md", "residuals.md",
            "process.md", "cabac.md"} <= names, names
    for path in spec_files():
        assert path.is_file(), path


def test_every_clause_number_is_unique():
    where = defaultdict(list)
    for number, path, line in clause_headings():
        where[number].append(f"{path.name}:{line}")
    twice = {n: w for n, w in where.items() if len(w) > 1}
    assert not twice, f"clauses headed more than once: {twice}"


def test_sub_clauses_are_numbered_without_gaps():
    numbers = {n for n, _, _ in clause_headings() if not n.startswith("Annex")}
    children = defaultdict(set)
    for n in numbers:
        parts = n.split(".")
        children[".".join(parts[:-1])].add(int(parts[-1]))
        if len(parts) > 1:
            assert ".".join(parts[:-1]) in numbers, f"clause {n} has no parent clause"
    for parent, kids in children.items():
        assert kids == set(range(1, max(kids) + 1)), f"sub-clauses of {parent or 'the document'}: {sorted(kids)}"


def test_document_map_places_every_clause():
    listed = document_map()
    headings = {n: p.name for n, p, _ in clause_headings()}
    for number, name in listed.items():
        assert headings.get(number) == name, f"the map puts {number} in {name}, found in {headings.get(number)}"
    order = sorted(listed, key=_key)
    for number, name in headings.items():
        before = [n for n in order if _key(n) <= _key(number)]
        assert before, f"clause {number} comes before the first listed clause"
        assert listed[before[-1]] == name, (f"clause {number} is in {name}, but the map's nearest clause "
                                            f"before it, {before[-1]}, is in {listed[before[-1]]}")


# ----------------------------------------------------------------------------- tables

def test_every_table_number_is_unique_and_every_reference_resolves():
    captions: dict[tuple[int, int], list[str]] = defaultdict(list)
    for path in spec_files():
        clause = None
        for i, line, code in _lines(path):
            m = None if code else _HEADING.match(line)
            c = _CLAUSE.match(m.group(2)) if m else None
            if c and c.group(1):
                clause = int(c.group(1).split(".")[0])
            cap = None if code else _CAPTION.match(line)
            if cap:
                number = (int(cap.group(1)), int(cap.group(2)))
                captions[number].append(f"{path.name}:{i}")
                assert number[0] == clause, f"{path.name}:{i}: Table {number[0]}-{number[1]} stands in clause {clause}"
    twice = {f"Table {a}-{b}": w for (a, b), w in captions.items() if len(w) > 1}
    assert not twice, f"tables captioned more than once: {twice}"
    per_clause = defaultdict(set)
    for a, b in captions:
        per_clause[a].add(b)
    for a, numbers in per_clause.items():
        assert numbers == set(range(1, max(numbers) + 1)), f"tables of clause {a}: {sorted(numbers)}"
    for path in sorted(DOCS.glob("*.md")):
        for i, line, _ in _lines(path):
            for ref in _TABLE_REF.finditer(line):
                if ref.group(1):
                    continue                      # a table of H.264
                number = (int(ref.group(2)), int(ref.group(3)))
                assert number in captions, f"{path.name}:{i}: Table {number[0]}-{number[1]} has no caption"


# ----------------------------------------------------------------------------- implementation identifiers

def normative_text(path: Path) -> list[tuple[int, str, str]]:
    """``(line, text, kind)`` of the normative text of a specification file.

    ``kind`` is ``"span"`` for a backtick span, ``"code"`` for a line of a code
    block or a table row (without its backtick spans), ``"prose"`` for the rest.
    """
    out: list[tuple[int, str, str]] = []
    informative_level = None      # heading level of the informative section we are in
    in_item_informative = False   # the current paragraph or list item went informative
    for i, line, code in _lines(path):
        m = None if code else _HEADING.match(line)
        if m:
            level = len(m.group(1))
            if informative_level is not None and level <= informative_level:
                informative_level = None
            if informative_level is None and re.search(r"informative|non-normative", m.group(2), re.I):
                informative_level = level
            in_item_informative = False
            if informative_level is None:
                out.append((i, m.group(2), "prose"))
            continue
        if informative_level is not None:
            continue
        stripped = line.strip()
        row = stripped.startswith("|")
        if not stripped or row or code or re.match(r"^([-*]|\d+\.)\s", stripped):
            in_item_informative = False
        if in_item_informative:
            continue
        if "Informative:" in line:
            line = line.split("Informative:", 1)[0]
            in_item_informative = not row
        if code:
            out.append((i, line, "code"))
            continue
        out.extend((i, s, "span") for s in re.findall(r"`([^`]+)`", line))
        out.append((i, re.sub(r"`[^`]+`", " ", line), "code" if row else "prose"))
    return out


def implementation_names() -> dict[str, str]:
    """``{name: file}`` of every top-level function, class and assigned name of the package,
    and of the public methods and properties of its classes."""
    names: dict[str, str] = {}
    for folder in PACKAGES:
        for path in sorted((ROOT / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in tree.body:
                targets: list[str] = []
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    targets = [node.name]
                elif isinstance(node, ast.Assign):
                    targets = [t.id for t in node.targets if isinstance(t, ast.Name)]
                elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                    targets = [node.target.id]
                if isinstance(node, ast.ClassDef):   # and the methods and properties of a class
                    targets += [n.name for n in node.body
                                if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
                                and not n.name.startswith("_")]
                for name in targets:
                    names.setdefault(name, str(path.relative_to(ROOT)))
    return names


_DESCRIPTOR = r"(?:f\(\d+\)|u\(\w+\)|ue\(v\)|se\(v\)|b\(8\)|ae\(v\))"


def specification_names(files: list[Path]) -> set[str]:
    """Names the specification itself defines (see the module docstring, rule 3)."""
    spec.load_all_structures()
    names = set(STRUCTURES)
    for fn in STRUCTURES.values():
        for row in spec.structure_rows(fn):
            names |= set(re.findall(r"(\w+)\( \)", row.syntax))
        names |= set(spec.elements(fn))
    for path in files:
        for i, line, code in _lines(path):
            m = None if code else _HEADING.match(line)
            if m:   # a clause headed by a name defines it: "9.5.3 TU — ...", "9.3.2 DecodeDecision"
                names |= set(re.findall(r"^\d+(?:\.\d+)*\s+([A-Za-z_]\w*)", m.group(2)))
        for i, text, kind in normative_text(path):
            names |= set(re.findall(r"\b([A-Za-z]\w*)\s*=(?!=)", text))
            if kind == "code" and text.strip().startswith("|"):
                first = text.strip().strip("|").split("|")[0]
                names |= set(re.findall(r"^\s*([a-z][a-z0-9_]*)\s*$", first))
        for i, line, code in _lines(path):
            if line.strip().startswith("|"):    # the element column of hand-written tables
                names |= set(re.findall(r"^\|\s*`([a-z][a-z0-9_]*)[`(]", line.strip()))
            # an element defined with its descriptor: "`unit_crc` u(32)", "face_adj_idx   ae(v)"
            names |= set(re.findall(r"\b([a-z]\w*)(?:\[[^\]]*\])*\s+" + _DESCRIPTOR, line.replace("`", "")))
    names |= {"SEQUENCE_HEADER", "MESH", "SKINNING_MODEL", "ANIMATION_SEGMENT", "DECODED_HASH",
              "END_OF_STREAM"}
    return names


_BUILTIN_CALL = re.compile(r"\b(int|min|max|len|range|abs|round|float|bool|list|dict|tuple|sum|isinstance)\(")
_DOTTED = re.compile(r"(?<![\w.])([A-Za-z_]\w*)\.([A-Za-z_]\w*)")
_CODE_LOOKING = re.compile(r"^(?:\w*_\w*|[a-z]+[A-Z]\w*|[A-Z][a-z0-9]*[A-Z]\w*)$")


def identifier_problems(files: list[Path]) -> list[str]:
    impl = implementation_names()
    allowed = specification_names(files)
    problems = []
    for path in files:
        for i, text, kind in normative_text(path):
            where = f"{path.name}:{i}"
            if "famc." in text:
                problems.append(f"{where}: module path in {text.strip()[:70]!r}")
            for m in re.finditer(r"[\w/]+\.py\b", text):
                problems.append(f"{where}: source file {m.group(0)}")
            if kind != "prose":
                for m in _DOTTED.finditer(text):
                    if m.group(2) != "md" and not m.group(0).startswith("famc."):
                        problems.append(f"{where}: dotted name {m.group(0)}")
                for m in _BUILTIN_CALL.finditer(text):
                    problems.append(f"{where}: Python builtin {m.group(0)}")
            for token in sorted(set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text))):
                if len(token) < 2 or token not in impl or token in allowed:
                    continue
                if kind == "span" or _CODE_LOOKING.match(token):
                    problems.append(f"{where}: {token} (defined in {impl[token]})")
    return problems


def test_no_implementation_identifiers_in_normative_text():
    problems = identifier_problems(spec_files())
    assert not problems, "\n".join(problems)


def test_the_identifier_check_finds_what_it_should(tmp_path):
    """The rules catch the identifiers the issue listed, and spare informative text."""
    doc = tmp_path / "x.md"
    doc.write_text(
        "## 1 Scope\n\n"
        "| `profile_idc` | int(Profile.MAIN) .. MAX_LINEAR_BITS |\n\n"
        "The range is checked by `famc.bitstream.segment` and SequenceHeader.segment_range.\n"
        "See bitstream/dct.py; `ctx.seq.num_segments` and `level.max_parts` and `MD5_BYTES`.\n\n"
        "- A list item. Informative: `famc.bitstream.process.predict` is the reference.\n\n"
        "## 2 Encoder (informative)\n\n`grid_to_positions` and `MAX_QSTEP` here are fine.\n\n"
        "## 3 Back to normative\n\nCACHE_SIZE = 256 defines a spec constant; `CACHE_SIZE` is then allowed.\n",
        encoding="utf-8")
    found = "\n".join(identifier_problems([doc]))
    for expected in ("Python builtin int(", "MAX_LINEAR_BITS", "Profile", "module path", "SequenceHeader",
                     "source file bitstream/dct.py", "dotted name ctx.seq", "dotted name level.max_parts",
                     "MD5_BYTES"):
        assert expected in found, (expected, found)
    for spared in ("process.predict", "grid_to_positions", "MAX_QSTEP", "CACHE_SIZE", "x.md:8:"):
        assert spared not in found, (spared, found)


@pytest.mark.parametrize("name", ["mesh.md", "residuals.md"])
def test_normative_text_drops_informative_sections(name):
    text = "\n".join(t for _, t, _ in normative_text(DOCS / name))
    assert "Measured" not in text and "benchmarks/" not in text
