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

The tables speak the specification's language, not Python's: a name the
expression takes from the module (``MAX_LINEAR_BITS``, ``int(Profile.MAIN)``,
``HashScope.SEGMENT``, ``MD5_BYTES``) is printed as its value; an attribute of
the payload being parsed (``s.ctx.seq.num_segments``) as the syntax element or
inferred value it names (``num_segments``); a level limit (``level.max_parts``)
as the variable of Table 10-1 (``MaxParts``); ``min``/``max``/``//`` as the
functions of clause 5.1 (``Min``, ``Max``, ``Floor(a ÷ b)``).  A unit payload
whose syntax does not end with a CABAC block gets the ``byte_alignment( )`` the
decoder reads after every payload (clause 6.3).

The bulk CABAC structures (compiled walks) are rendered from their descriptions in
:mod:`famc.conformance.bulk_syntax` between ``<!-- walk: NAME -->`` and ``<!-- /walk -->``;
tests/test_bulk_syntax.py checks the walks' element traces against the same descriptions.

Three more generated blocks: Table 10-1 (``<!-- levels -->``) from the level
table, the table of conformance bitstreams of docs/conformance.md
(``<!-- streams -->``) from the streams and their descriptions, and the list of
alternative readings of the mutation test (``<!-- mutations -->``) from
:data:`famc.conformance.mutations.MUTATIONS`.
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
from famc.conformance import bulk_syntax

_ELEMENT_CALLS = {"u", "flag", "ue", "se", "f", "bytes", "ae"}
_BLOCK = re.compile(r"<!-- syntax: (\w+) -->\n.*?<!-- /syntax -->", re.S)
_WALK = re.compile(r"<!-- walk: (\w+) -->\n.*?<!-- /walk -->", re.S)
_LEVELS = re.compile(r"<!-- levels -->\n.*?<!-- /levels -->", re.S)
_STREAMS = re.compile(r"<!-- streams -->\n.*?<!-- /streams -->", re.S)
_MUTATIONS = re.compile(r"<!-- mutations -->\n.*?<!-- /mutations -->", re.S)
_INDENT = "&nbsp;" * 4


@dataclass(frozen=True)
class Row:
    """One row of a syntax table: indentation depth, syntax text, descriptor, range."""
    depth: int
    syntax: str
    descriptor: str = ""
    legal: str = ""
    element: str | None = None


#: Names of the payload being parsed (``s.x``, ``h.x``): printed as their last attribute.
_PAYLOAD_NAMES = {"s", "h", "self"}
#: The functions of clause 5.1 that Python's builtins stand for.
_SPEC_FUNCTIONS = {"min": "Min", "max": "Max", "abs": "Abs"}


def level_variable(field_name: str) -> str:
    """The specification's name of a level limit: ``max_segment_frames`` -> ``MaxSegmentFrames``."""
    return "".join(part.capitalize() for part in field_name.split("_"))


def _format_value(value: object, pattern: bool = False) -> str:
    """A constant as the tables print it: decimal, or hexadecimal for bit patterns
    (``f(n)`` values, and large values that are neither 2^n nor 2^n - 1)."""
    value = int(value)  # type: ignore[call-overload]
    if value < 0:
        return str(value)
    if pattern or (value > 0xFFFF and value & (value + 1) and value & (value - 1)):
        return f"0x{value:X}"
    return str(value)


class _Spec(ast.NodeTransformer):
    """Rewrites an expression of a syntax function into the specification's terms."""

    def __init__(self, fn: StructureFn | None) -> None:
        self.globals = getattr(fn, "__globals__", {})
        self.locals = _local_names(fn) if fn is not None else set()

    def _constant(self, node: ast.AST) -> object | None:
        """The value of ``node`` when it depends on module-level names only."""
        names = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
        if not names or names & (self.locals | _PAYLOAD_NAMES):
            return None
        try:
            value = eval(compile(ast.Expression(node), "<spec>", "eval"), dict(self.globals))
        except Exception:
            return None
        return value if isinstance(value, int) else None

    def visit(self, node: ast.AST) -> ast.AST:
        if isinstance(node, ast.expr) and not isinstance(node, ast.Constant):
            value = self._constant(node)
            if value is not None:
                return ast.Name(id=_format_value(value))
        return super().visit(node)

    def visit_Attribute(self, node: ast.Attribute) -> ast.AST:
        root = node
        while isinstance(root, ast.Attribute):
            root = root.value
        if isinstance(root, ast.Name) and root.id == "level" and isinstance(node.value, ast.Name):
            return ast.Name(id=level_variable(node.attr))
        if isinstance(root, ast.Name) and (root.id in _PAYLOAD_NAMES or root.id in self.locals):
            return ast.Name(id=node.attr)
        raise ValueError(f"no specification name for {ast.unparse(node)!r}")

    def visit_Call(self, node: ast.Call) -> ast.AST:
        self.generic_visit(node)
        if isinstance(node.func, ast.Name) and node.func.id in _SPEC_FUNCTIONS:
            node.func = ast.Name(id=_SPEC_FUNCTIONS[node.func.id])
        return node

    def visit_BinOp(self, node: ast.BinOp) -> ast.AST:
        self.generic_visit(node)
        if isinstance(node.op, ast.FloorDiv):
            return ast.Call(ast.Name(id="Floor"), [ast.BinOp(node.left, ast.Div(), node.right)], [])
        return node


def _local_names(fn: StructureFn) -> set[str]:
    """Arguments and assigned names of ``fn`` (the rest of its names are module-level)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.arg):
            out.add(node.arg)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            out.add(node.id)
    return out


#: The structure whose expressions are being rendered (set by :func:`structure_rows`).
_CURRENT: list[StructureFn | None] = [None]


def _src(node: ast.AST) -> str:
    node = _Spec(_CURRENT[0]).visit(ast.parse(ast.unparse(node), mode="eval").body)
    text = ast.unparse(node).replace(" / ", " ÷ ")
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


def _span(lo: str, hi: str) -> str:
    """A legal range ``lo .. hi``; ``= v`` when it holds one value."""
    return f"= {lo}" if lo == hi else f"{lo} .. {hi}"


def _describe(call: ast.Call) -> tuple[str, str]:
    """Descriptor and legal range of an element call, from its arguments."""
    kind = call.func.attr
    lo, hi = _arg(call, 3, "lo"), _arg(call, 4, "hi")
    if kind == "u":
        n = _src(call.args[2])
        top = f"2^{n} - 1" if not n.isdigit() else str((1 << int(n)) - 1)
        return f"u({n})", _span(_src(lo) if lo else "0", _src(hi) if hi else top)
    if kind == "flag":
        return "u(1)", "0 .. 1"
    if kind == "f":
        pattern = _Spec(_CURRENT[0])._constant(call.args[2])
        shown = _src(call.args[2]) if pattern is None else _format_value(pattern, pattern=pattern > 1)
        return f"f({_src(call.args[1])})", f"= {shown}"
    if kind in ("ue", "se"):
        lo, hi = _arg(call, 2, "lo"), _arg(call, 3, "hi")
        return f"{kind}(v)", _span(_src(lo) if lo else "0", _src(hi) if hi else "2^32 - 2")
    if kind == "bytes":
        return "b(8)", "0 .. 255"
    if kind == "ae":
        lo, hi = _arg(call, 3, "lo"), _arg(call, 4, "hi")
        return "ae(v)", _span(_src(lo), _src(hi))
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
        return [Row(depth, _CABAC_END, "ae(v)")]
    if func.attr == "ae_block":
        kw = {k.arg: k.value for k in call.keywords}
        shown = ast.literal_eval(kw["name"]) if "name" in kw else ast.literal_eval(call.args[1])
        return [Row(depth, f"{shown}( ) /* bulk CABAC data, see its clause */", "ae(v)")]
    if func.attr == "sub":
        target = call.args[2]
        fn_name = target.id if isinstance(target, ast.Name) else _src(target)
        return [Row(depth, f"{fn_name}( )")]
    return []


_CABAC_END = "end_of_cabac_block_bin /* terminate bin, equal to 1 (9.3.6) */"


def _is_unit_payload(fn: StructureFn) -> bool:
    from famc.bitstream.stream import PAYLOAD_SYNTAX
    return any(syntax is fn for syntax, _ in PAYLOAD_SYNTAX.values())


def structure_rows(fn: StructureFn) -> list[Row]:
    """The rows of ``fn``'s syntax table, enclosed in ``name( ) { ... }``.

    A unit payload is followed by ``byte_alignment( )`` when it is parsed
    (``famc.bitstream.stream``): the table shows it unless the payload ends
    with a CABAC block, which runs to the end of the payload (9.1).
    """
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]
    name = fn.syntax_name  # type: ignore[attr-defined]
    _CURRENT[0] = fn
    try:
        rows = _rows(body, 1)
    finally:
        _CURRENT[0] = None
    if _is_unit_payload(fn) and not (rows and rows[-1].syntax == _CABAC_END):
        rows.append(Row(1, "byte_alignment( ) /* end of the payload (6.3) */"))
    return [Row(0, f"{name}( ) {{")] + rows + [Row(0, "}")]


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
    """Table 10-1 from :data:`famc.bitstream.levels.LEVELS`, one column per limit variable."""
    from dataclasses import fields

    from famc.bitstream.levels import LEVELS, Level
    limits = [f.name for f in fields(Level) if f.name != "level_idc"]
    out = ["<!-- levels -->", "",
           "| level_idc | " + " | ".join(level_variable(n) for n in limits) + " |",
           "|---" * (len(limits) + 1) + "|"]
    for lv in LEVELS.values():
        out.append(f"| {lv.level_idc} | " + " | ".join(str(getattr(lv, n)) for n in limits) + " |")
    return "\n".join(out + ["", "<!-- /levels -->"])


def _description(text: str) -> tuple[str, list[str]]:
    """Purpose and features of a stream's description file (conformance/generate.py's layout)."""
    purpose, features, in_features = "", [], False
    for line in text.splitlines():
        if line.startswith("Purpose:"):
            purpose = line.partition(":")[2].strip()
        elif line.startswith("Features exercised:"):
            in_features = True
        elif in_features and line.startswith("  - "):
            features.append(line[4:].strip())
        else:
            in_features = False
    return purpose, features


def render_streams(folder: Path | None = None) -> str:
    """The table of conformance bitstreams (docs/conformance.md) from the streams themselves:
    sizes and counts parsed from each ``NAME.famc``, purpose and features from ``NAME.txt``."""
    from famc.bitstream.stream import parse_stream
    from famc.bitstream.units import UnitType
    if folder is None:
        from famc.conformance.runner import package_streams
        folder = package_streams()
    out = ["<!-- streams -->", "",
           "| stream | bytes | units | F / V / T | parts | segment_frames (segments) | W / L "
           "| purpose; features exercised |",
           "|---|---:|---:|---|---:|---|---|---|"]
    for path in sorted(Path(folder).glob("*.famc")):
        data = path.read_bytes()
        parsed = parse_stream(data)
        seq = parsed.sequence_header
        skin = parsed.of_type(UnitType.SKINNING_MODEL)[0]
        described = path.with_suffix(".txt")
        purpose, features = _description(described.read_text(encoding="utf-8")) if described.is_file() \
            else ("(no description file)", [])
        text = "; ".join([purpose] + features).replace("|", "\\|")
        out.append(f"| `{path.stem}` | {len(data)} | {len(parsed.units)} "
                   f"| {seq.num_frames} / {seq.num_vertices} / {seq.num_faces} | {skin.num_parts} "
                   f"| {seq.segment_frames} ({seq.num_segments}) | {skin.weight_bits} / {skin.max_influences} "
                   f"| {text} |")
    return "\n".join(out + ["", "<!-- /streams -->"])


def render_mutations() -> str:
    """The alternative readings of the mutation test (docs/conformance.md), in list order."""
    from famc.conformance.mutations import MUTATIONS
    out = ["<!-- mutations -->", "", "| mutation | clause | the decoder instead … |", "|---|---|---|"]
    out += [f"| `{m.name}` | {m.clause} | {m.reading.replace('|', chr(92) + '|')} |" for m in MUTATIONS]
    return "\n".join(out + ["", "<!-- /mutations -->"])


def update(text: str) -> str:
    """``text`` with every generated block rewritten from the code (and the streams)."""
    text = _BLOCK.sub(lambda m: render(m.group(1)), text)
    text = _WALK.sub(lambda m: bulk_syntax.render(m.group(1)), text)
    text = _LEVELS.sub(lambda m: render_levels(), text)
    text = _MUTATIONS.sub(lambda m: render_mutations(), text)
    return _STREAMS.sub(lambda m: render_streams(), text)


def documented(text: str) -> list[str]:
    return _BLOCK.findall(text)


def check(paths: list[Path]) -> list[str]:
    """Problems: stale blocks, unknown structures, structures documented nowhere."""
    problems: list[str] = []
    names: list[str] = []
    walks: list[str] = []
    for path in paths:
        text = path.read_text(encoding="utf-8")
        for name in documented(text):
            if name not in STRUCTURES:
                problems.append(f"{path}: documents unknown syntax structure {name!r}")
        for name in _WALK.findall(text):
            if name not in bulk_syntax.WALKS:
                problems.append(f"{path}: documents undescribed bulk structure {name!r}")
        walks += _WALK.findall(text)
        if not problems and update(text) != text:
            problems.append(f"{path}: generated tables differ from the code (or the conformance streams); run "
                            f"python -m famc.conformance.spec --update {path}")
        names += documented(text)
    for name in STRUCTURES:
        if name not in names:
            problems.append(f"syntax structure {name!r} has no table in {', '.join(map(str, paths))}")
    for name in bulk_syntax.WALKS:
        if name not in walks:
            problems.append(f"bulk structure {name!r} has no table in {', '.join(map(str, paths))}")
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
