"""The MESH unit (docs/mesh.md, clauses 7.2 and 8.1): connectivity and the first frame.

``mesh_payload`` carries the geometry grid (origin, step, position_bits) in
fixed-length syntax — in the Asset profile also the flags of its structures,
the output vertex count and the texcoord / material headers — then one CABAC
block: ``mesh_faces( )`` (the T triangles over the output vertices, in order,
each with its own rotation; with polygons_flag, the fans of the polygons,
8.1.4), ``vertex_copies( )`` (8.1.5, :mod:`famc.bitstream.copies`),
``mesh_first_frame( )`` (the V coded vertices' first-frame grid coordinates
``q1``, predicted over the welded triangles), ``corner_texcoords( )`` and
``face_materials( )`` (8.1.6-8.1.7, :mod:`famc.bitstream.texcoords`,
:mod:`famc.bitstream.materials`).  With ``welded_faces_flag`` the block starts
instead with ``welded_vertex_copies( )``, ``mesh_faces( )`` over the welded
vertices and ``corner_copies( )`` (8.1.8, :mod:`famc.bitstream.corner_copies`), and with
``seam_edges_flag`` too with ``mesh_faces( )`` over the welded vertices and ``seam_edges( )``
(8.1.9, :mod:`famc.bitstream.seams`).  Sizes come from the active sequence header
(``num_vertices``, ``num_faces``), which the level has already bounded.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import sink
from famc.bitstream.copies import CopiesCodec, coded_index
from famc.bitstream.corner_copies import CORNER_COPIES_CODEC, WeldedCopiesCodec
from famc.bitstream.seams import SEAM_EDGES_CODEC
from famc.bitstream.diagonals import DIAGONALS_CODEC, polygons_of
from famc.bitstream.errors import BitstreamError
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.levels import Profile, get_level
from famc.bitstream.materials import MATERIALS_CODEC, MaterialHeader, from_wire, material_header
from famc.bitstream.texcoords import TEXCOORDS_CODEC, TexcoordHeader, dequantise_texcoords, texcoord_header
from famc.bitstream.stream import DecodingContext, register_payload
from famc.bitstream.surface import Polygons, Surface
from famc.bitstream.syntax import SyntaxEngine, TraceLine, syntax_structure
from famc.bitstream.units import UnitType
from famc.bitstream.vertex_order import ordered_index

#: Largest bit pattern of a positive finite binary32 (0x7F7FFFFF = FLT_MAX).
FLOAT32_MAX_BITS = 0x7F7FFFFF
MAX_POSITION_BITS = mk.MAX_POSITION_BITS

#: preCtxState of the mesh block's context variables (9.2.1), Table 7-3 of docs/mesh.md:
#: all equiprobable except the face-index TU bins, which start skewed towards
#: "first candidate / cache hit" as every measured mesh is (see docs/mesh.md).
MESH_PRE_CTX_STATE = np.full(mk.NUM_MESH_CTX, 64, dtype=np.uint8)


@dataclass
class MeshPayload:
    """7.2 mesh_payload(): the geometry grid, the faces and the first frame's grid coordinates."""
    ctx: DecodingContext | None = None
    origin: list = field(default_factory=lambda: [0, 0, 0])
    step: int = 0x3F800000          # 1.0f
    position_bits: int = 16
    faces: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    q1: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    #: 7.2.1 polygons_flag (Asset profile; written by mesh_payload( )): ``faces`` are the
    #: fans of polygons, ``fan_start`` (T,) bool marks each polygon's first triangle (8.1.4).
    polygons_flag: bool = False
    fan_start: np.ndarray | None = None
    #: 7.2.1 polygon_diagonals_flag (with polygons_flag): ``faces`` are any triangulation of the
    #: polygons, ``polygon_label`` (T,) each triangle's polygon (polygon_diagonals( ), 8.1.4.2).
    polygon_diagonals_flag: bool = False
    polygon_label: np.ndarray | None = None
    #: 7.2.1 vertex_copies_flag and num_output_vertices (Asset profile): ``faces`` index the
    #: output vertices; ``first`` (Vout,) is vertex_copies( )'s result (8.1.5).
    vertex_copies_flag: bool = False
    num_output_vertices: int | None = None    # None: num_vertices (no copies)
    first: np.ndarray | None = None
    #: 7.2.1 vertex_order_flag (with vertex_copies_flag): the coded vertices in the traversal
    #: order of the welded polygon edges instead of output order (8.1.5.1).
    vertex_order_flag: bool = False
    #: 7.2.1 welded_faces_flag (with vertex_copies_flag): the block codes vertex_copies( ) without
    #: the faces, mesh_faces( ) over the welded vertices (``welded_faces``, decoded) and
    #: corner_copies( ), which rebuilds ``faces`` (8.1.8); polygon_diagonals( ) follows over them.
    welded_faces_flag: bool = False
    welded_faces: np.ndarray | None = field(default=None, repr=False, compare=False)
    #: 7.2.1 seam_edges_flag (with welded_faces_flag): the block codes mesh_faces( ) over the
    #: welded vertices and then seam_edges( ), which gives the grouping (every group's members
    #: following its head) and the output triangles (8.1.9), instead of vertex_copies( ) first
    #: and corner_copies( ) after the faces.
    seam_edges_flag: bool = False
    #: 7.2.1 texcoords_flag / materials_flag (Asset profile) and what their structures decoded.
    texcoords_flag: bool = False
    materials_flag: bool = False
    texcoord_header: Any = None
    texcoords: Any = None
    material_header: Any = None
    face_materials: Any = None
    #: coded_index of ``first``, derived once (every segment's decoding and encoding reads it).
    _coded_memo: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def coded_index(self) -> np.ndarray | None:
        """(Vout,) the coded vertex of every output vertex (8.1.5), or None without copies."""
        if not self.vertex_copies_flag or self.first is None:
            return None
        key = (self.first, self.faces, self.polygon_label, self.fan_start, self.vertex_order_flag)
        memo = self._coded_memo
        if memo is None or any(a is not b for a, b in zip(memo[0], key)):
            index = (ordered_index(self.first, self.polygons) if self.vertex_order_flag
                     else coded_index(self.first))
            self._coded_memo = memo = (key, index)
        return memo[1]

    @property
    def output_vertices(self) -> int:
        """Vout (7.2.1): num_output_vertices with vertex copies, else num_vertices."""
        if self.vertex_copies_flag and self.num_output_vertices is not None:
            return int(self.num_output_vertices)
        return int(_sequence(self).num_vertices)

    @property
    def coded_of_output(self) -> np.ndarray:
        """(Vout,) the coded vertex of every output vertex (the identity without copies)."""
        index = self.coded_index
        return np.arange(self.output_vertices, dtype=np.int64) if index is None else index

    @property
    def polygons(self) -> Polygons:
        """The decoded polygons (8.1.4): with polygons_flag those polygon_diagonals( ) joins or the
        fans of ``faces``, else its triangles."""
        if self.polygons_flag and self.polygon_diagonals_flag and self.polygon_label is not None:
            return polygons_of(self.faces, self.polygon_label, self.output_vertices)[0]
        if self.polygons_flag and self.fan_start is not None:
            return Polygons.from_fans(self.faces, self.fan_start)
        return Polygons.from_triangles(self.faces)

    @property
    def coded_faces(self) -> np.ndarray:
        """The triangles over the coded vertices: what the first frame's recipe, the skinning
        model and the segments use (``faces`` themselves without copies)."""
        index = self.coded_index
        return self.faces if index is None else index[self.faces]

    def surface(self) -> Surface | None:
        """The decoded polygons and attributes (famc.bitstream.surface.Surface), None for Main."""
        return _surface(self)


def _sequence(s: MeshPayload) -> SequenceHeader:
    seq = getattr(s.ctx, "seq", None)
    if seq is None:
        raise BitstreamError("a mesh unit needs the sequence header before it",
                             element="mesh_payload", allowed="sequence_header unit first")
    return seq


def _check_finite(rw: SyntaxEngine, value: int, element: str) -> None:
    """``origin`` entries are finite binary32 bit patterns (exponent field not all ones)."""
    if (int(value) >> 23) & 0xFF == 0xFF:
        raise BitstreamError("origin is not a finite binary32 value", element=element,
                             bitpos=rw.pos, value=f"0x{int(value):08X}",
                             allowed="exponent field 0..254")


def _int_array(value: Any, shape: tuple[int, int], element: str) -> np.ndarray:
    """``value`` as a C-contiguous int64 array of ``shape``, else BitstreamError."""
    a = np.asarray(value)
    if a.shape != shape or (a.size and a.dtype.kind not in "iu"):
        raise BitstreamError("array has the wrong shape or type", element=element,
                             value=f"shape {a.shape} dtype {a.dtype}",
                             allowed=f"integer array of shape {shape}")
    return np.ascontiguousarray(a, dtype=np.int64)


_KERNEL_ERRORS = {mk.MERR_INDEX: "vertex index", mk.MERR_CACHE: "vertex cache index",
                  mk.MERR_POSITION: "first-frame grid coordinate"}


def _raise_kernel_error(info: np.ndarray, element: str, bitpos: int) -> None:
    """The walk's error report (mesh_kernels.MERR_*) as a BitstreamError with the decoded value."""
    if info[0] != mk.MERR_NONE:
        i = int(info[1])
        what = _KERNEL_ERRORS.get(int(info[0]), "value")
        raise BitstreamError(f"decoded {what} out of range at {element}[{i // 3}][{i % 3}]",
                             element=element, bitpos=bitpos, value=int(info[2]),
                             allowed=f"0..{int(info[3])}")


# ---- the walks of mesh_kernels run by the block coders and by the counting sink ------------

def _counting(kernel: Any, ctx: np.ndarray, *args: Any) -> float:
    """Bits of a counting ``kernel`` from the mesh block's states ``ctx`` (advanced in place)."""
    return sink.count_bits(kernel, ctx, *args, contexts=mk.NUM_MESH_CTX)


def _face_work(T: int, V: int) -> tuple[np.ndarray, ...]:
    """Work arrays of walk_faces: head, nxt, cache, cand, seen (reset by the walk)."""
    return (np.empty(V, np.int64), np.empty(3 * T, np.int64), np.zeros(mk.CACHE_SIZE, np.int64),
            np.zeros(mk.MAX_CANDIDATES, np.int64), np.empty(V, np.int64))


def fan_errors(faces: np.ndarray, fan_start: np.ndarray) -> str | None:
    """Why ``fan_start`` cannot be coded with ``faces`` (8.1.4), or None: the first triangle
    starts a polygon, and each other one that does not is (c0, ck, ck+1) after (c0, ., ck)."""
    if fan_start.shape != (faces.shape[0],):
        return f"fan_start has shape {fan_start.shape}, not ({faces.shape[0]},)"
    if faces.shape[0] and not fan_start[0]:
        return "the first triangle does not start a polygon"
    cont = ~fan_start[1:]
    ok = (faces[1:, 0] == faces[:-1, 0]) & (faces[1:, 1] == faces[:-1, 2])
    bad = np.flatnonzero(cont & ~ok)
    if bad.size:
        return f"triangle {int(bad[0]) + 1} continues a polygon but is not the next triangle of its fan"
    return None


def _fan_flags(faces: np.ndarray, fan_start: np.ndarray | None) -> np.ndarray | None:
    """The walk's face_fan_flag array for ``fan_start`` (None: polygons_flag 0, see walk_faces)."""
    if fan_start is None:
        return None
    fan_start = np.asarray(fan_start, dtype=bool)
    why = fan_errors(faces, fan_start)
    if why is not None:
        # The walk would infer corners 0 and 1 and code a different mesh.
        raise ValueError(why)
    return (~fan_start).astype(np.int64)


def encode_faces(enc: Any, faces: np.ndarray, num_vertices: int, trace: np.ndarray | None = None,
                 fan_start: np.ndarray | None = None) -> int:
    """Code ``faces`` (T, 3) int64 (indices checked by the caller) into the open block ``enc``
    with :func:`mk.walk_faces`; returns the trace rows written.  ``fan_start`` (T,) bool:
    code polygons_flag 1 syntax, the triangles being fans (8.1.4; ValueError if not)."""
    fan = _fan_flags(faces, fan_start)
    return sink.encode_walk(enc, mk.encode_faces, faces, fan, int(num_vertices),
                            *_face_work(faces.shape[0], num_vertices), np.zeros(4, np.int64),
                            trace=trace, element="mesh_faces")[1]


def decode_faces(dec: Any, num_faces: int, num_vertices: int, trace: np.ndarray | None = None,
                 fan_start: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Decode T faces from the open block ``dec``: ``(faces, trace rows written)``.

    With ``fan_start`` (a writable (T,) bool array) the polygons_flag 1 syntax is
    decoded and ``fan_start`` filled (True: the triangle starts a polygon, 8.1.4).
    """
    faces = np.zeros((num_faces, 3), dtype=np.int64)
    fan = None if fan_start is None else np.zeros(num_faces, dtype=np.int64)
    info = np.zeros(4, dtype=np.int64)
    start = dec.bitpos
    rows = sink.decode_walk(dec, mk.decode_faces, faces, fan, int(num_vertices),
                            *_face_work(num_faces, num_vertices), info, trace=trace, element="mesh_faces")[1]
    _raise_kernel_error(info, "mesh_faces", start)
    if fan is not None:
        fan_start[:] = fan == 0
    return faces, rows


def count_faces(ctx: np.ndarray, faces: np.ndarray, num_vertices: int,
                fan_start: np.ndarray | None = None) -> float:
    """Bits ``mesh_faces( )`` of ``faces`` costs from the context states ``ctx`` (advanced
    in place as the encoder would): the coder's own walk, through the counting sink.
    ``fan_start``: with polygons_flag 1 (see :func:`encode_faces`)."""
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    V = int(num_vertices)
    if faces.ndim != 2 or faces.shape[1] != 3 or (faces.size and not 0 <= faces.min() <= faces.max() < V):
        # The walk indexes its per-vertex arrays by these unchecked.
        raise ValueError(f"faces must be (T, 3) vertex indices in 0..{V - 1}")
    return _counting(mk.count_faces, ctx, faces, _fan_flags(faces, fan_start), V,
                     *_face_work(faces.shape[0], V), np.zeros(4, np.int64))


def encode_first_frame(enc: Any, q1: np.ndarray, recipe: mk.Recipe, position_bits: int,
                       trace: np.ndarray | None = None) -> int:
    """Code ``q1`` (V, 3) int64 (range checked by the caller) into the open block ``enc``
    with :func:`mk.walk_first_frame`; returns the trace rows written."""
    return sink.encode_walk(enc, mk.encode_first_frame, q1, recipe.kind, recipe.ptr, recipe.refs,
                            int(position_bits), np.zeros_like(q1), np.zeros(4, np.int64),
                            trace=trace, element="mesh_first_frame")[1]


def decode_first_frame(dec: Any, num_vertices: int, recipe: mk.Recipe, position_bits: int,
                       trace: np.ndarray | None = None) -> tuple[np.ndarray, int, np.ndarray]:
    """Decode (V, 3) grid coordinates from the open block ``dec``:
    ``(q1, trace rows written, |residual| of every coordinate)``."""
    q1 = np.zeros((num_vertices, 3), dtype=np.int64)
    res_abs = np.zeros_like(q1)
    info = np.zeros(4, dtype=np.int64)
    start = dec.bitpos
    rows = sink.decode_walk(dec, mk.decode_first_frame, q1, recipe.kind, recipe.ptr, recipe.refs,
                            int(position_bits), res_abs, info, trace=trace, element="mesh_first_frame")[1]
    _raise_kernel_error(info, "mesh_first_frame", start)
    return q1, rows, res_abs


def count_first_frame(ctx: np.ndarray, q1: np.ndarray, recipe: mk.Recipe, position_bits: int) -> float:
    """Bits ``mesh_first_frame( )`` of ``q1`` costs from the states ``ctx`` (see :func:`count_faces`)."""
    q1 = np.ascontiguousarray(q1, dtype=np.int64)
    top = (1 << position_bits) - 1 if 1 <= position_bits <= mk.MAX_POSITION_BITS else -1
    if q1.shape != (recipe.kind.shape[0], 3) or (q1.size and not 0 <= q1.min() <= q1.max() <= top):
        raise ValueError(f"q1 must be ({recipe.kind.shape[0]}, 3) grid coordinates in 0..2^position_bits - 1")
    return _counting(mk.count_first_frame, ctx, q1, recipe.kind, recipe.ptr, recipe.refs, int(position_bits),
                     np.zeros_like(q1), np.zeros(4, np.int64))


class FacesCodec:
    """7.2.2 mesh_faces( ): the (T, 3) vertex indices, coded per 8.1.1; with polygons_flag
    (``s.polygons_flag``) also ``s.fan_start``, the polygons' fans (8.1.4).

    ``welded``: the welded form (welded_faces_flag 1, 8.1.8): the triangles over the V coded
    vertices in the groups' output order, the output triangles ``s.faces`` welded when encoding.
    """

    def __init__(self, welded: bool = False) -> None:
        self.welded = welded

    def _vertices(self, s: MeshPayload) -> int:
        # Without the welded form the faces index the output vertices (7.2.1).
        return _sequence(s).num_vertices if self.welded else s.output_vertices

    def encode(self, enc: Any, s: MeshPayload, value: Any) -> None:
        seq = _sequence(s)
        V = self._vertices(s)
        if self.welded:
            value = welded_of(s)
        faces = _int_array(value, (seq.num_faces, 3), "mesh_faces")
        if faces.size and (faces.min() < 0 or faces.max() >= V):
            raise BitstreamError("face index out of range", element="mesh_faces",
                                 value=(int(faces.min()), int(faces.max())), allowed=f"0..{V - 1}")
        fan_start = None
        if s.polygons_flag and not s.polygon_diagonals_flag:
            fan_start = np.asarray(s.fan_start if s.fan_start is not None else np.ones(0), dtype=bool)
            why = fan_errors(faces, fan_start)
            if why is not None:
                raise BitstreamError(why, element="face_fan_flag",
                                     allowed="0 for triangle 0; 1 only for the next triangle of a fan")
        encode_faces(enc, faces, V, fan_start=fan_start)

    def _decode(self, dec: Any, s: MeshPayload, trace: np.ndarray | None) -> tuple[np.ndarray, int]:
        seq = _sequence(s)
        fans = s.polygons_flag and not s.polygon_diagonals_flag
        fan_start = np.ones(seq.num_faces, dtype=bool) if fans else None
        faces, rows = decode_faces(dec, seq.num_faces, self._vertices(s), trace, fan_start=fan_start)
        if fans:
            s.fan_start = fan_start
        return faces, rows

    def decode(self, dec: Any, s: MeshPayload) -> np.ndarray:
        return self._decode(dec, s, None)[0]

    def decode_elements(self, dec: Any, s: MeshPayload) -> tuple[np.ndarray, list[TraceLine]]:
        """The faces and one trace line per element (``famc-trace --elements``)."""
        fans = s.polygons_flag and not s.polygon_diagonals_flag
        per_face = mk.MAX_POLYGON_FACE_ELEMENTS if fans else mk.MAX_FACE_ELEMENTS
        trace = sink.new_trace(per_face * _sequence(s).num_faces)
        faces, rows = self._decode(dec, s, trace)
        return faces, sink.element_lines(trace, rows, mk.ELEMENT_NAMES)

    def summary(self, value: Any) -> str:
        return f"{np.shape(value)[0]} faces"


class FirstFrameCodec:
    """7.2.3 mesh_first_frame( ): the (V, 3) grid coordinates q1, coded per 8.1.2-8.1.3."""

    def encode(self, enc: Any, s: MeshPayload, value: Any) -> None:
        seq = _sequence(s)
        q1 = _int_array(value, (seq.num_vertices, 3), "mesh_first_frame")
        top = (1 << s.position_bits) - 1
        if q1.min() < 0 or q1.max() > top:
            raise BitstreamError("first-frame grid coordinate out of range",
                                 element="mesh_first_frame",
                                 value=(int(q1.min()), int(q1.max())), allowed=f"0..{top}")
        encode_first_frame(enc, q1, mk.prediction_recipe(s.coded_faces, seq.num_vertices), s.position_bits)

    def decode(self, dec: Any, s: MeshPayload) -> np.ndarray:
        V = _sequence(s).num_vertices
        return decode_first_frame(dec, V, mk.prediction_recipe(s.coded_faces, V), s.position_bits)[0]

    def decode_elements(self, dec: Any, s: MeshPayload) -> tuple[np.ndarray, list[TraceLine]]:
        """The grid coordinates and one trace line per element (``famc-trace --elements``).

        A first plain decode from the same state gives every |residual|, hence the
        number of elements (res_len + res_msb_bit + res_low_bit's + res_sign_flag =
        bitLength(|r|) + 1 a coordinate): the trace buffer is allocated exactly.
        """
        V = _sequence(s).num_vertices
        recipe = mk.prediction_recipe(s.coded_faces, V)
        res_abs = decode_first_frame(dec.fork(), V, recipe, s.position_bits)[2]
        n_bits = (res_abs[..., None] >> np.arange(mk.MAX_POSITION_BITS + 1)).astype(bool).sum()
        trace = sink.new_trace(int(res_abs.size + n_bits))
        q1, rows, _ = decode_first_frame(dec, V, recipe, s.position_bits, trace)
        return q1, sink.element_lines(trace, rows, mk.ELEMENT_NAMES)

    def summary(self, value: Any) -> str:
        return f"{np.shape(value)[0]} vertices"


FACES_CODEC = FacesCodec()
WELDED_FACES_CODEC = FacesCodec(welded=True)
#: 7.2.5.1 vertex_copies( ) of the welded form, its groups numbering num_vertices.
WELDED_COPIES_CODEC = WeldedCopiesCodec(num_coded=lambda s: _sequence(s).num_vertices)


def welded_of(s: MeshPayload) -> np.ndarray:
    """The welded triangles of the welded form (8.1.8): the output triangles ``s.faces`` over
    the groups numbered by their first member in output order (whatever vertex_order_flag)."""
    if s.first is None:
        raise BitstreamError("the welded form needs the vertex copies", element="welded_faces_flag")
    return coded_index(s.first)[np.asarray(s.faces, dtype=np.int64)]


FIRST_FRAME_CODEC = FirstFrameCodec()
#: 7.2.5 vertex_copies( ) over the decoded output triangles; the groups' first members must
#: number num_vertices (the coded vertices of the sequence header).
COPIES_CODEC = CopiesCodec(num_coded=lambda s: _sequence(s).num_vertices)


@syntax_structure("mesh_payload")
def mesh_payload(rw: SyntaxEngine, s: MeshPayload) -> None:
    seq = _sequence(s)
    for i in range(3):
        rw.u(s.origin, i, 32, name="origin")
        _check_finite(rw, s.origin[i], f"origin[{i}]")
    rw.u(s, "step", 32, 1, FLOAT32_MAX_BITS)
    rw.u(s, "position_bits", 5, 1, MAX_POSITION_BITS)
    # The Asset profile's structures (10.1); a Main-profile stream has none of them.
    if s.ctx.seq.profile_idc == Profile.ASSET:
        rw.flag(s, "polygons_flag")
        rw.flag(s, "vertex_copies_flag")
        rw.flag(s, "texcoords_flag")
        rw.flag(s, "materials_flag")
    else:
        rw.infer(s, "polygons_flag", False)
        rw.infer(s, "vertex_copies_flag", False)
        rw.infer(s, "texcoords_flag", False)
        rw.infer(s, "materials_flag", False)
    if s.polygons_flag:
        rw.flag(s, "polygon_diagonals_flag")
    else:
        rw.infer(s, "polygon_diagonals_flag", False)
    if s.vertex_copies_flag:
        # Copies add output vertices: at least one more than the coded ones, within the level.
        level = get_level(s.ctx.seq.level_idc)
        rw.ue(s, "num_output_vertices", s.ctx.seq.num_vertices + 1, level.max_vertices)
        rw.flag(s, "vertex_order_flag")
    else:
        rw.infer(s, "vertex_order_flag", False)
    if s.vertex_copies_flag:
        rw.flag(s, "welded_faces_flag")
    else:
        rw.infer(s, "welded_faces_flag", False)
    if s.welded_faces_flag:
        rw.flag(s, "seam_edges_flag")
    else:
        rw.infer(s, "seam_edges_flag", False)
    if s.texcoords_flag:
        rw.sub(s, "texcoord_header", texcoord_header, TexcoordHeader)
    if s.materials_flag:
        rw.sub(s, "material_header", material_header, MaterialHeader)
    rw.cabac_begin("mesh_cabac", MESH_PRE_CTX_STATE)
    if s.welded_faces_flag and s.seam_edges_flag:
        # The seams coded once (8.1.9): faces over the welded vertices, then the seams, which
        # give the groups and each corner's copy.
        rw.ae_block(s, "welded_faces", WELDED_FACES_CODEC, name="mesh_faces")
        rw.ae_block(s, "faces", SEAM_EDGES_CODEC, name="seam_edges")
    elif s.welded_faces_flag:
        # The welded form (8.1.8): groups first, faces over them, then each corner's copy.
        rw.ae_block(s, "first", WELDED_COPIES_CODEC, name="welded_vertex_copies")
        rw.ae_block(s, "welded_faces", WELDED_FACES_CODEC, name="mesh_faces")
        rw.ae_block(s, "faces", CORNER_COPIES_CODEC, name="corner_copies")
    else:
        rw.ae_block(s, "faces", FACES_CODEC, name="mesh_faces")
    if s.polygon_diagonals_flag:
        rw.ae_block(s, "polygon_label", DIAGONALS_CODEC, name="polygon_diagonals")
    if s.vertex_copies_flag and not s.welded_faces_flag:
        rw.ae_block(s, "first", COPIES_CODEC, name="vertex_copies")
    rw.ae_block(s, "q1", FIRST_FRAME_CODEC, name="mesh_first_frame")
    if s.texcoords_flag:
        rw.ae_block(s, "texcoords", TEXCOORDS_CODEC, name="corner_texcoords")
    if s.materials_flag:
        rw.ae_block(s, "face_materials", MATERIALS_CODEC, name="face_materials")
    rw.cabac_end("mesh_cabac")


register_payload(UnitType.MESH, mesh_payload, MeshPayload)

__all__ = ["MeshPayload", "mesh_payload", "FacesCodec", "FirstFrameCodec", "FACES_CODEC", "encode_faces",
           "decode_faces", "count_faces", "fan_errors", "encode_first_frame", "decode_first_frame",
           "count_first_frame",
           "FIRST_FRAME_CODEC", "MESH_PRE_CTX_STATE", "MAX_POSITION_BITS", "FLOAT32_MAX_BITS"]


# ---- the Asset profile's decoded surface (8.1.4, 8.1.6, 8.1.7) ----------------------------------

def _surface(s: MeshPayload) -> Surface | None:
    """The Surface of an Asset-profile payload (None if it has nothing beyond triangles)."""
    if not (s.polygons_flag or s.texcoords_flag or s.materials_flag):
        return None
    surface = Surface(s.polygons)
    if s.texcoords_flag:
        surface.texcoords = dequantise_texcoords(s.texcoord_header, s.texcoords.values)
        surface.corner_texcoords = np.asarray(s.texcoords.corner_tc, dtype=np.int64)
    if s.materials_flag:
        h = s.material_header
        surface.materials, surface.mtllib = h.names(), h.library()
        surface.face_materials = from_wire(s.face_materials, h.num_materials)
    return surface
