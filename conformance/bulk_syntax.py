"""The syntax tables of the bulk CABAC structures: one description, rendered into docs/ and checked
against the walks' element traces.

The header structures are Python functions whose source :mod:`famc.conformance.spec` reads.
The bulk structures are compiled walks (``famc.bitstream.*_kernels``), whose source does not
read as a table, so each gets a small declarative description here: its elements (name,
indices, whether their bins are context-coded or bypass) and the loops and conditions around
them, written in the specification's language.  It serves twice:

* :func:`render` prints the table between ``<!-- walk: NAME -->`` and ``<!-- /walk -->`` in
  docs/ (``python -m famc.conformance.spec --update``, checked by tests/test_spec_sync.py);
* :func:`match` checks that a walk's element trace (``famc-trace --elements``) follows the
  description: the same elements in the same order, each inside its loops and conditions, with
  as many indices as it declares, iterations of a loop in increasing order of its index, and
  context-coded elements traced with a context, bypass ones without.  The tests run it on the
  conformance streams, so the table and the walk cannot disagree silently.

Conditions are text (the decoder evaluates them from values the trace does not show); the
matcher treats a condition as "may hold": the element sequence must be one the table allows.
Sibling items of a sequence must name disjoint elements, which keeps the match deterministic.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence, Union

__all__ = ["El", "Stmt", "If", "For", "Walk", "WALKS", "render", "match", "SyntaxMismatch"]


@dataclass(frozen=True)
class El:
    """A syntax element ``name[idx0][idx1]...``, ae(v); ``bypass`` when no bin has a context (the
    trace then shows none; a context-coded element shows the context of its first bin, or none
    when its bins use several)."""
    name: str
    idx: tuple[str, ...] = ()
    bypass: bool = False


@dataclass(frozen=True)
class Stmt:
    """A statement of the table that codes nothing (an assignment, ``break``)."""
    text: str


@dataclass(frozen=True)
class If:
    cond: str
    then: tuple["Item", ...]
    orelse: tuple["Item", ...] = ()


@dataclass(frozen=True)
class For:
    """``for( head )``; ``key`` is the index of the body's elements that tells iterations apart
    (None: the body's elements carry none, so iterations are only told apart by the grammar)."""
    head: str
    body: tuple["Item", ...]
    key: str | None = None


Item = Union[El, Stmt, If, For]


@dataclass(frozen=True)
class Walk:
    name: str
    body: tuple[Item, ...]


def _els(*items: Item) -> tuple[Item, ...]:
    return tuple(items)


def _if(cond: str, *then: Item, orelse: tuple[Item, ...] = ()) -> If:
    return If(cond, tuple(then), tuple(orelse))


def _for(head: str, key: str | None, *body: Item) -> For:
    return For(head, tuple(body), key)


MESH_FACES = Walk("mesh_faces", _els(_for(
    "f = 0; f < T; f++", "f",
    _if("polygons_flag && !polygon_diagonals_flag && f > 0", El("face_fan_flag", ("f",))),
    _for("j = ( face_fan_flag[ f ] ? 2 : 0 ); j < 3; j++", "j",
         _if("j > 0 && nCand > 0", El("face_adj_idx", ("f", "j"))),
         _if("j == 0 \\|\\| nCand == 0 \\|\\| face_adj_idx[ f ][ j ] == nCand",
             _if("cacheFill > 0", El("face_cache_hit_flag", ("f", "j"))),
             _if("face_cache_hit_flag[ f ][ j ]", El("face_cache_idx", ("f", "j")),
                 orelse=_els(El("face_new_delta", ("f", "j")))))))))

POLYGON_DIAGONALS = Walk("polygon_diagonals", _els(_for(
    "t = 0; t < T; t++", "t",
    _for("j = 0; j < 3; j++", "j",
         _for("each twin h′ = 3u + k of ( t, j ) in another polygon than t's, in the order of 8.1.4.2", None,
              El("diagonal_flag", ("t", "j", "u")),
              _if("diagonal_flag[ t ][ j ][ u ]", Stmt("join the polygons at h and h′ (8.1.4.2); break")))))))

VERTEX_COPIES = Walk("vertex_copies", _els(_for(
    "v = 0; v < Vout; v++", "v",
    _if("v > 0", El("copy_flag", ("v",))),
    _if("copy_flag[ v ]",
        _if("nCand > 0", El("copy_cand_idx", ("v",))),
        _if("nCand == 0 \\|\\| copy_cand_idx[ v ] == nCand",
            _if("nOpen > 0", El("copy_src_open_flag", ("v",))),
            _if("copy_src_open_flag[ v ]", El("copy_src_open_idx", ("v",), bypass=True),
                orelse=_els(El("copy_src_head_idx", ("v",), bypass=True))))))))

WELDED_VERTEX_COPIES = Walk("welded_vertex_copies", _els(_for(
    "v = 0; v < Vout; v++", "v",
    _if("v > 0", El("copy_flag", ("v",))),
    _if("copy_flag[ v ]",
        El("copy_near_idx", ("v",)),
        _if("copy_near_idx[ v ] == nNear", El("copy_src_head_idx", ("v",), bypass=True))))))

CORNER_COPIES = Walk("corner_copies", _els(_for(
    "f = 0; f < T; f++", "f",
    _for("j = 0; j < 3; j++", "j",
         _if("k( f, j ) > 1 && !( face_fan_flag[ f ] && j < 2 )",
             El("corner_copy_pred_flag", ("f", "j")),
             _if("!corner_copy_pred_flag[ f ][ j ]", El("corner_copy_rank", ("f", "j"), bypass=True)))))))

SEAM_EDGES = Walk("seam_edges", _els(
    _for("f = 0; f < T; f++", "f",
         _for("j = 0; j < 3; j++", "j",
              _if("twin( f, j ) lies in a triangle u > f", El("seam_flag", ("f", "j"))))),
    _for("g = 0; g < V; g++", "g",
         _if("nWedges( g ) >= 2",
             _if("nWedges( g ) <= 64", El("wedge_members_flag", ("g",))),
             _if("wedge_members_flag[ g ]",
                 _if("nWedges( g ) == 2", El("wedge_swap_flag", ("g",)),
                     orelse=_els(_for("i = 0; i < nWedges( g ) − 1; i++", "i",
                                      El("wedge_member_idx", ("g", "i"), bypass=True)))),
                 orelse=_els(El("wedge_num_members_minus1", ("g",), bypass=True),
                             _for("i = 0; i < nWedges( g ); i++", "i",
                                  El("wedge_member", ("g", "i"), bypass=True))))))))

MESH_FIRST_FRAME = Walk("mesh_first_frame", _els(_for(
    "v = 0; v < V; v++", "v",
    _for("c = 0; c < 3; c++", "c",
         El("res_len", ("v", "c")),
         _if("res_len[ v ][ c ] >= 2", El("res_msb_bit", ("v", "c"))),
         _for("i = 0; i < res_len[ v ][ c ] − 2; i++", "i", El("res_low_bit", ("v", "c", "i"), bypass=True)),
         _if("res_len[ v ][ c ] > 0", El("res_sign_flag", ("v", "c"), bypass=True))))))

_RESIDUAL_COEFF = _for(
    "c = 0; c < 3; c++", "c",
    _if("c < 2 \\|\\| numSigCoords > 0", El("coeff_sig_flag", ("k", "v", "c"))),
    _if("coeff_sig_flag[ k ][ v ][ c ]",
        Stmt("numSigCoords++"),
        El("coeff_gt1_flag", ("k", "v", "c")),
        _if("coeff_gt1_flag[ k ][ v ][ c ]", El("coeff_abs_level_minus2", ("k", "v", "c"))),
        El("coeff_sign_flag", ("k", "v", "c"))))

SEGMENT_RESIDUALS = Walk("segment_residuals", _els(_for(
    "k = 0; k < N; k++", "k",
    El("band_sig_flag", ("k",)),
    _if("band_sig_flag[ k ]",
        Stmt("numSigVertices = 0"),
        _for("v = 0; v < V; v++", "v",
             _if("v < V − 1 \\|\\| numSigVertices > 0", El("vertex_sig_flag", ("k", "v"))),
             _if("vertex_sig_flag[ k ][ v ]",
                 Stmt("numSigVertices++; numSigCoords = 0"),
                 _RESIDUAL_COEFF))))))

SEGMENT_TRANSFORMS = Walk("segment_transforms", _els(
    _for("c = 0; c < 3; c++", "c", El("transform_pred_mode", ("c",))),
    _for("c = 0; c < 3; c++", "c", El("parent_innovation_weight", ("c",))),
    _for("n = 0; n < N; n++", "n", _for("k = 0; k < K; k++", "k", _for(
        "e = 0; e < 12; e++", "e",
        El("transform_residual_abs_quotient", ("n", "k", "e")),
        _if("kR > 0", El("transform_residual_abs_lsb", ("n", "k", "e"), bypass=True)),
        _if("absR != 0", El("transform_residual_sign", ("n", "k", "e"))))))))

PART_LABELS = Walk("part_labels", _els(_if("num_parts > 1", _for(
    "v = 0; v < num_vertices; v++", "v",
    _if("n > 0", El("part_label_rank", ("v",))),
    _if("n > 0 && part_label_rank[ v ] < n",
        Stmt("label[ v ] = R( v )[ part_label_rank[ v ] ]"),
        orelse=_els(
            _if("v > 0 && label[ v − 1 ] is not in R( v )[ 0 .. n − 1 ]", El("part_label_prev_flag", ("v",))),
            _if("part_label_prev_flag[ v ]",
                Stmt("label[ v ] = label[ v − 1 ]"),
                orelse=_els(El("part_label_value", ("v",), bypass=True),
                            Stmt("label[ v ] = part_label_value[ v ]")))))))))

VERTEX_INFLUENCES = Walk("vertex_influences", _els(_for(
    "v = 0; v < num_vertices; v++", "v",
    Stmt("nused = 0"),
    _for("each part k of θ( v ), in increasing index", "k",
         _if("nused == max_influences − 1", Stmt("break")),
         El("influence_used_flag", ("v", "k")),
         _if("influence_used_flag[ v ][ k ]",
             El("weight_delta", ("v", "k")),
             Stmt("influences[ v ][ 1 + nused ] = k"),
             Stmt("weights[ v ][ 1 + nused ] = pred( v, k ) + weight_delta[ v ][ k ]"),
             Stmt("nused++"))))))

_TC_VALUE = _for(
    "i = 0; i < 2; i++", "i",
    El("tc_res_len", ("t", "i")),
    _if("tc_res_len[ t ][ i ] >= 2", El("tc_res_msb_bit", ("t", "i"))),
    _for("j = 0; j < tc_res_len[ t ][ i ] − 2; j++", "j", El("tc_res_low_bit", ("t", "i", "j"), bypass=True)),
    _if("tc_res_len[ t ][ i ] > 0", El("tc_res_sign_flag", ("t", "i"), bypass=True)))

CORNER_TEXCOORDS = Walk("corner_texcoords", _els(_for(
    "p = 0; p < P; p++", None,
    _for("k = 0; k < d( p ); k++", "c",
         Stmt("c = offsets[ p ] + k"),
         _if("nList > 0", El("tc_vertex_idx", ("c",))),
         _if("nList == 0 \\|\\| tc_vertex_idx[ c ] == nList",
             _if("nAlloc > 0 && nAlloc < N", El("tc_new_flag", ("c",))),
             _if("tc_new_flag[ c ]", El("tc_new_delta", ("c",)), orelse=_els(El("tc_old_delta", ("c",)))))),
    _for("k = 0; k < d( p ); k++", "t",
         _if("newCorner[ offsets[ p ] + k ]",
             Stmt("t = the entry of corner offsets[ p ] + k"),
             _TC_VALUE)))))

FACE_MATERIALS = Walk("face_materials", _els(_if("M > 0", _for(
    "p = 0; p < P; p++", "p",
    El("face_material_same_flag", ("p",)),
    _if("!face_material_same_flag[ p ] && M > 1", El("face_material_idx", ("p",)))))))

#: Every described walk by its structure's name (the block name its trace summary line carries).
WALKS = {w.name: w for w in (MESH_FACES, POLYGON_DIAGONALS, VERTEX_COPIES, WELDED_VERTEX_COPIES,
                             CORNER_COPIES, SEAM_EDGES, MESH_FIRST_FRAME,
                             SEGMENT_TRANSFORMS, SEGMENT_RESIDUALS, PART_LABELS, VERTEX_INFLUENCES,
                             CORNER_TEXCOORDS, FACE_MATERIALS)}


def elements(items: Iterable[Item]) -> dict[str, El]:
    """The elements named in ``items`` (nested), by name."""
    out: dict[str, El] = {}
    for it in items:
        if isinstance(it, El):
            out[it.name] = it
        elif isinstance(it, If):
            out.update(elements(it.then))
            out.update(elements(it.orelse))
        elif isinstance(it, For):
            out.update(elements(it.body))
    return out


def validate(items: Sequence[Item], keys: tuple[str, ...] = ()) -> None:
    """The description is matchable: siblings name disjoint elements, and every element of a keyed
    loop carries the loop's key (raises ValueError)."""
    seen: set[str] = set()
    for it in items:
        names = set(elements([it]))
        if names & seen:
            raise ValueError(f"siblings share elements {sorted(names & seen)}")
        seen |= names
        if isinstance(it, El) and not set(keys) <= set(it.idx):
            raise ValueError(f"{it.name} lacks the loop index {sorted(set(keys) - set(it.idx))}")
        if isinstance(it, If):
            if set(elements(it.then)) & set(elements(it.orelse)):
                raise ValueError(f"the branches of if( {it.cond} ) share elements")
            validate(it.then, keys)
            validate(it.orelse, keys)
        if isinstance(it, For):
            validate(it.body, keys + ((it.key,) if it.key else ()))


for _walk in WALKS.values():
    validate(_walk.body)


# ---- rendering ----------------------------------------------------------------------------------

_INDENT = "&nbsp;&nbsp;"


def _lines(items: Sequence[Item], depth: int) -> list[tuple[int, str, str]]:
    out: list[tuple[int, str, str]] = []
    for it in items:
        if isinstance(it, El):
            idx = "".join(f"[ {i} ]" for i in it.idx)
            out.append((depth, f"**{it.name}**{idx}", "ae(v)"))
        elif isinstance(it, Stmt):
            out.append((depth, it.text, ""))
        elif isinstance(it, For):
            out += [(depth, f"for( {it.head} ) {{", "")] + _lines(it.body, depth + 1) + [(depth, "}", "")]
        elif len(it.then) == 1 and not isinstance(it.then[0], (If, For)) and not it.orelse:
            out += [(depth, f"if( {it.cond} )", "")] + _lines(it.then, depth + 1)   # one statement
        else:
            out += [(depth, f"if( {it.cond} ) {{", "")] + _lines(it.then, depth + 1)
            if it.orelse:
                out += [(depth, "} else {", "")] + _lines(it.orelse, depth + 1)
            out.append((depth, "}", ""))
    return out


def render(name: str) -> str:
    """The MPEG-style table (``syntax | descriptor``) of walk ``name`` between its markers."""
    walk = WALKS[name]
    rows = [(0, f"{walk.name}( ) {{", "")] + _lines(walk.body, 1) + [(0, "}", "")]
    out = [f"<!-- walk: {name} -->", "", "| syntax | descriptor |", "|---|---|"]
    out += [f"| {_INDENT * d}{text} | {desc} |" for d, text, desc in rows]
    return "\n".join(out + ["", "<!-- /walk -->"])


# ---- matching a trace ---------------------------------------------------------------------------

class SyntaxMismatch(AssertionError):
    """The trace does not follow the description (names the element and its position)."""


Token = tuple[str, tuple[int, ...], int]     # (name, indices, ctxIdx or -1)


def _check_token(tok: Token, el: El, pos: int) -> None:
    name, idx, ctx = tok
    if len(idx) != len(el.idx):
        raise SyntaxMismatch(f"element {pos} {name}{list(idx)}: {len(idx)} indices, the table has "
                             f"{len(el.idx)} ({', '.join(el.idx)})")
    if el.bypass and ctx >= 0:
        raise SyntaxMismatch(f"element {pos} {name}{list(idx)}: context {ctx} in the trace, the table "
                             f"says bypass")


def _seq(items: Sequence[Item], toks: Sequence[Token], i: int, end: int) -> int:
    """Match ``items`` against ``toks[i:end]`` from ``i``; returns where the match ends."""
    for it in items:
        if isinstance(it, El):
            if i >= end or toks[i][0] != it.name:
                got = toks[i][0] if i < end else "the end of its scope"
                raise SyntaxMismatch(f"element {i}: expected {it.name}, found {got}")
            _check_token(toks[i], it, i)
            i += 1
        elif isinstance(it, If):
            i = _branch(it, toks, i, end)
        elif isinstance(it, For):
            i = _loop(it, toks, i, end)
    return i


def _branch(it: If, toks: Sequence[Token], i: int, end: int) -> int:
    """The branch the next element belongs to (the branches name disjoint elements); with
    neither, the condition selected a branch that codes nothing here."""
    nxt = toks[i][0] if i < end else None
    for body in (it.then, it.orelse):
        if nxt in elements(body):
            return _seq(body, toks, i, end)
    failures = []
    for body in (it.then, it.orelse):
        try:
            return _seq(body, toks, i, end)
        except SyntaxMismatch as exc:
            failures.append(str(exc))
    raise SyntaxMismatch(f"if( {it.cond} ): neither branch matches ({'; '.join(failures)})")


def _loop(it: For, toks: Sequence[Token], i: int, end: int) -> int:
    names = elements(it.body)
    last = None
    while i < end and toks[i][0] in names:
        if it.key is None:
            j = _seq(it.body, toks, i, end)
            if j == i:
                break
            i = j
            continue
        pos = names[toks[i][0]].idx.index(it.key)
        value = toks[i][1][pos] if pos < len(toks[i][1]) else None
        if last is not None and (value is None or value <= last):
            raise SyntaxMismatch(f"element {i} {toks[i][0]}: loop index {it.key} = {value} after {last}")
        j = i
        while j < end and toks[j][0] in names and len(toks[j][1]) > names[toks[j][0]].idx.index(it.key) \
                and toks[j][1][names[toks[j][0]].idx.index(it.key)] == value:
            j += 1
        if _seq(it.body, toks, i, j) != j:
            raise SyntaxMismatch(f"element {i}: iteration {it.key} = {value} of for( {it.head} ) "
                                 f"does not follow the table")
        i, last = j, value
    return i


def match(name: str, tokens: Sequence[Token]) -> None:
    """Raise SyntaxMismatch unless ``tokens`` (the traced elements of one block of walk ``name``,
    in trace order) follow its description."""
    toks = list(tokens)
    end = _seq(WALKS[name].body, toks, 0, len(toks))
    if end != len(toks):
        raise SyntaxMismatch(f"element {end} {toks[end][0]}{list(toks[end][1])}: the table ends before it")
