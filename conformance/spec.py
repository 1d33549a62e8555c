"""Syntax tables of the specification, generated from the syntax structures' code.

Each structure registered with :func:`~famc.bitstream.syntax.syntax_structure`
is rendered as an MPEG-style table (``syntax | descriptor``) and a table of
legal ranges, by reading the function's source: calls ``rw.u(...)``,
``rw.ue(...)`` ... become element rows, ``if``/``for``/``while`` become the
table's control flow.  ``docs/*.md`` hold these tables between markers::

    <!-- syntax: sequence_header -->
    ...generated...
    <!-- /syntax -->

``python -m famc.conformance.spec --update docs/bitstream.md`` rewrites them and
``--check`` (run by the tests) fails when code and document disagree.
"""
from __future__ import annotations

import argparse
import ast
import inspect
import re
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

from famc.bitstream.syntax import STRUCTURES, StructureFn

_ELEMENT_CALLS = {"u", "flag", "ue", "se", "f", "bytes", "ae"}
_BLOCK = re.compile(r"<!-- syntax: (\w+) -->\n.*?<!-- /syntax -->", re.S)
_LEVELS = re.compile(r"<!-- levels -->\n.*?<!-- /levels -->", re.S)
_INDENT = "&nbsp;" * 4


@dataclass(frozen=True)
class Row:
    """One row of a syntax table: indentation depth, syntax text, descriptor, range."""
    depth: int
    syntax: str
    descriptor: str = ""
    legal: str = ""
    element: str | None = None


def _src(node: ast.AST) -> str:
    text = ast.unparse(node)
    text = re.sub(r"\bs\.|\bself\.|\bh\.", "", text)
    return (text.replace(" and ", " && ").replace(" or ", " || ").replace("not ", "!")
            .replace("True", "1").replace("False", "0"))


def _element_name(call: ast.Call) -> tuple[str, bool]:
    """The element's name and whether it is a list entry (``name[i]``)."""
    kw = {k.arg: k.value for k in call.keywords}
    if call.func.attr == "f":
        return ast.literal_eval(call.args[0]), False
    key = call.args[1]
    if "name" in kw:
        return ast.literal_eval(kw["name"]), not (isinstance(key, ast.Constant) and isinstance(key.value, str))
    return ast.literal_eval(key), False


def _arg(call: ast.Call, index: int, keyword: str) -> ast.AST | None:
    for k in call.keywords:
        if k.arg == keyword:
            return k.value
    return call.args[index] if len(call.args) > index else None


def _describe(call: ast.Call) -> tuple[str, str]:
    """Descriptor and legal range of an element call, from its arguments."""
    kind = call.func.attr
    lo, hi = _arg(call, 3, "lo"), _arg(call, 4, "hi")
    if kind == "u":
        n = _src(call.args[2])
        top = f"2^{n} - 1" if not n.isdigit() else str((1 << int(n)) - 1)
        return f"u({n})", f"{_src(lo) if lo else 0} .. {_src(hi) if hi else top}"
    if kind == "flag":
        return "u(1)", "0 .. 1"
    if kind == "f":
        return f"f({_src(call.args[1])})", f"= {_src(call.args[2])}"
    if kind in ("ue", "se"):
        lo, hi = _arg(call, 2, "lo"), _arg(call, 3, "hi")
        return f"{kind}(v)", f"{_src(lo) if lo else 0} .. {_src(hi) if hi else '2^32 - 2'}"
    if kind == "bytes":
        return "b(8)", "0 .. 255"
    if kind == "ae":
        lo, hi = _arg(call, 3, "lo"), _arg(call, 4, "hi")
        return "ae(v)", f"{_src(lo)} .. {_src(hi)}"
    raise ValueError(kind)


def _rows(body: list[ast.stmt], depth: int) -> list[Row]:
    rows: list[Row] = []
    for stmt in body:
        if isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Call):
            rows.extend(_call_rows(stmt.value, depth))
        elif isinstance(stmt, ast.If):
            rows.append(Row(depth, f"if ({_src(stmt.test)}) {{"))
            rows.extend(_rows(stmt.body, depth + 1))
            orelse = [s for s in stmt.orelse if not _only_infer(s)]
            if orelse:
                rows.append(Row(depth, "} else {"))
                rows.extend(_rows(orelse, depth + 1))
            rows.append(Row(depth, "}"))
        elif isinstance(stmt, ast.For):
            var = _src(stmt.target)
            count = _loop_count(stmt.iter)
            rows.append(Row(depth, f"for ({var} = 0; {var} < {count}; {var}++) {{"))
            rows.extend(_rows(stmt.body, depth + 1))
            rows.append(Row(depth, "}"))
        elif isinstance(stmt, ast.While):
            rows.append(Row(depth, f"while ({_src(stmt.test)}) {{"))
            rows.extend(_rows(stmt.body, depth + 1))
            rows.append(Row(depth, "}"))
    return rows


def _only_infer(stmt: ast.stmt) -> bool:
    return (isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Call)
            and isinstance(stmt.value.func, ast.Attribute) and stmt.value.func.attr == "infer")


def _loop_count(it: ast.AST) -> str:
    if isinstance(it, ast.Call) and isinstance(it.func, ast.Attribute) and it.func.attr == "array":
        return _src(it.args[2])
    if isinstance(it, ast.Call) and isinstance(it.func, ast.Name) and it.func.id == "range":
        return _src(it.args[-1])
    return _src(it)


def _call_rows(call: ast.Call, depth: int) -> list[Row]:
    func = call.func
    if not (isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name) and func.value.id == "rw"):
        return []
    if func.attr in _ELEMENT_CALLS:
        name, indexed = _element_name(call)
        descriptor, legal = _describe(call)
        if func.attr == "bytes":
            n = _src(call.args[2])
            return [Row(depth, f"for (i = 0; i < {n}; i++) {{"),
                    Row(depth + 1, f"{name}[i]", descriptor, legal, name),
                    Row(depth, "}")]
        shown = f"{name}[{_src(call.args[1])}]" if indexed else name
        return [Row(depth, shown, descriptor, legal, name)]
    if func.attr == "byte_alignment":
        return [Row(depth, "byte_alignment( )")]
    if func.attr == "cabac_begin":
        return [Row(depth, "byte_alignment( )"), Row(depth, "/* CABAC block to the end of the payload (9.1) */")]
    if func.attr == "cabac_end":
        return [Row(depth, "end_of_cabac_block_bin /* terminate bin, equal to 1 (9.3.6) */", "ae(v)")]
    if func.attr == "ae_block":
        kw = {k.arg: k.value for k in call.keywords}
        shown = ast.literal_eval(kw["name"]) if "name" in kw else ast.literal_eval(call.args[1])
        return [Row(depth, f"{shown}( ) /* bulk CABAC data, see its clause */", "ae(v)")]
    if func.attr == "sub":
        target = call.args[2]
        fn_name = target.id if isinstance(target, ast.Name) else _src(target)
        return [Row(depth, f"{fn_name}( )")]
    return []


def structure_rows(fn: StructureFn) -> list[Row]:
    """The rows of ``fn``'s syntax table, enclosed in ``name( ) { ... }``."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]
    name = fn.syntax_name  # type: ignore[attr-defined]
    return [Row(0, f"{name}( ) {{")] + _rows(body, 1) + [Row(0, "}")]


def elements(fn: StructureFn) -> dict[str, str]:
    """Element name -> descriptor, as the code declares them."""
    return {r.element: r.descriptor for r in structure_rows(fn) if r.element}


def render(name: str) -> str:
    """The Markdown block (syntax table, then ranges) of structure ``name``."""
    rows = structure_rows(STRUCTURES[name])
    out = [f"<!-- syntax: {name} -->", "", "| Syntax | Descriptor |", "|---|---|"]
    out += [f"| {_INDENT * r.depth}{r.syntax} | {r.descriptor} |" for r in rows]
    ranged = [r for r in rows if r.element]
    if ranged:
        out += ["", "| Element | Legal range |", "|---|---|"]
        seen: set[str] = set()
        for r in ranged:
            if r.element not in seen:
                seen.add(r.element)
                out.append(f"| `{r.element}` | {r.legal} |")
    out += ["", "<!-- /syntax -->"]
    return "\n".join(out)


def render_levels() -> str:
    """Table 10-1 from :data:`famc.bitstream.levels.LEVELS`."""
    from famc.bitstream.levels import LEVELS
    out = ["<!-- levels -->", "",
           "| level_idc | vertices | faces | frames | parts | influences per vertex "
           "| segment_frames | stream bytes | vertices × segment_frames |",
           "|---|---|---|---|---|---|---|---|---|"]
    for lv in LEVELS.values():
        out.append(f"| {lv.level_idc} | {lv.max_vertices} | {lv.max_faces} | {lv.max_frames} "
                   f"| {lv.max_parts} | {lv.max_influences} | {lv.max_segment_frames} "
                   f"| {lv.max_stream_bytes} | {lv.max_segment_samples} |")
    return "\n".join(out + ["", "<!-- /levels -->"])


def update(text: str) -> str:
    """``text`` with every generated block rewritten from the code."""
    text = _BLOCK.sub(lambda m: render(m.group(1)), text)
    return _LEVELS.sub(lambda m: render_levels(), text)


def documented(text: str) -> list[str]:
    return _BLOCK.findall(text)


def check(paths: list[Path]) -> list[str]:
    """Problems: stale blocks, unknown structures, structures documented nowhere."""
    problems: list[str] = []
    names: list[str] = []
    for path in paths:
        text = path.read_text(encoding="utf-8")
        for name in documented(text):
            if name not in STRUCTURES:
                problems.append(f"{path}: documents unknown syntax structure {name!r}")
        if not problems and update(text) != text:
            problems.append(f"{path}: syntax tables differ from the code; run "
                            f"python -m famc.conformance.spec --update {path}")
        names += documented(text)
    for name in STRUCTURES:
        if name not in names:
            problems.append(f"syntax structure {name!r} has no table in {', '.join(map(str, paths))}")
    return problems


def load_all_structures() -> None:
    """Import every module that registers syntax structures."""
    import famc.bitstream.payloads  # noqa: F401  (registers every unit payload)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Generate or check the syntax tables in docs/.")
    parser.add_argument("docs", nargs="+", type=Path)
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--update", action="store_true", help="rewrite the generated blocks")
    mode.add_argument("--check", action="store_true", help="fail if a block is stale")
    args = parser.parse_args(argv)
    load_all_structures()
    if args.update:
        for path in args.docs:
            path.write_text(update(path.read_text(encoding="utf-8")), encoding="utf-8")
        return 0
    problems = check(args.docs)
    for p in problems:
        print(p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
