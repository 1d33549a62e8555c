"""Material groups of the Asset profile's mesh unit (docs/texcoords.md 7.2.7, 8.1.7).

``material_header( )`` (fixed-length syntax in the mesh payload's header) names
the OBJ material library and the M materials as length-prefixed UTF-8 byte
strings; ``face_materials( )`` (bulk CABAC data in the mesh block, the walk of
:mod:`famc.bitstream.material_kernels`) gives every polygon an index in 0 .. M,
M meaning "no material" (:class:`~famc.bitstream.surface.Surface` writes it −1).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from famc.bitstream import material_kernels as matk
from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import sink
from famc.bitstream.errors import BitstreamError
from famc.bitstream.syntax import SyntaxEngine, TraceLine, syntax_structure

MAX_NAME_BYTES = 1024          #: longest mtllib / material name, in bytes of UTF-8
MAX_MATERIALS = 65535


@dataclass
class MaterialHeader:
    """7.2.7 material_header( ): byte strings as coded (see :meth:`from_names`, :meth:`names`)."""
    mtllib_length: int = 0
    num_materials: int = 0
    material_name_length: list = field(default_factory=list)
    mtllib: bytes = b""
    material_name: list = field(default_factory=list)

    @classmethod
    def from_names(cls, names: list[str], mtllib: str | None = None) -> "MaterialHeader":
        lib = (mtllib or "").encode("utf-8")
        raw = [n.encode("utf-8") for n in names]
        return cls(len(lib), len(raw), [len(r) for r in raw], lib, raw)

    def names(self) -> list[str]:
        return [bytes(n).decode("utf-8") for n in self.material_name]

    def library(self) -> str | None:
        """The mtllib name, None when mtllib_length is 0."""
        return bytes(self.mtllib).decode("utf-8") if self.mtllib_length else None


def _check_utf8(rw: SyntaxEngine, data: Any, element: str) -> None:
    try:
        bytes(data).decode("utf-8", errors="strict")
    except (UnicodeDecodeError, TypeError) as e:
        raise BitstreamError("byte string is not valid UTF-8", element=element, bitpos=rw.pos,
                             value=str(e)[:80], allowed="UTF-8") from None


def _check_distinct(rw: SyntaxEngine, s: MaterialHeader) -> None:
    names = [bytes(n) for n in s.material_name]
    if len(set(names)) != len(names):
        dup = next(n for i, n in enumerate(names) if n in names[:i])
        raise BitstreamError("material names are not distinct", element="material_name", bitpos=rw.pos,
                             value=dup.decode("utf-8", errors="replace")[:80], allowed="distinct names")


@syntax_structure("material_header")
def material_header(rw: SyntaxEngine, s: MaterialHeader) -> None:
    rw.ue(s, "mtllib_length", 0, MAX_NAME_BYTES)
    rw.ue(s, "num_materials", 0, MAX_MATERIALS)
    for m in rw.array(s, "material_name_length", s.num_materials):
        rw.ue(s.material_name_length, m, 0, MAX_NAME_BYTES, name="material_name_length")
    rw.byte_alignment()
    rw.bytes(s, "mtllib", s.mtllib_length)
    _check_utf8(rw, s.mtllib, "mtllib")
    for m in rw.array(s, "material_name", s.num_materials, 0):
        rw.bytes(s.material_name, m, s.material_name_length[m], name="material_name")
        _check_utf8(rw, s.material_name[m], f"material_name[{m}]")
    _check_distinct(rw, s)


# ---- face_materials( ) ------------------------------------------------------------------------

_NO_DATA = np.zeros(1, dtype=np.uint8)
_NO_DATA.setflags(write=False)
_NO_OUT = np.zeros(1, dtype=np.uint8)


def from_wire(materials: np.ndarray, num_materials: int) -> np.ndarray:
    """The coded indices as Surface's (−1: none)."""
    m = np.asarray(materials, dtype=np.int64)
    return np.where(m == int(num_materials), -1, m)


def _checked(materials: np.ndarray, num_materials: int) -> np.ndarray:
    m = np.ascontiguousarray(materials, dtype=np.int64)
    if m.ndim != 1 or (m.size and (m.min() < 0 or m.max() > num_materials)):
        raise ValueError(f"face materials must be a (P,) array of indices in 0..{num_materials}")
    return m


def encode_face_materials(enc: Any, materials: np.ndarray, num_materials: int,
                          trace: np.ndarray | None = None) -> int:
    """Code the (P,) indices (0 .. M) into the open mesh block (7.2.7); returns trace rows."""
    m = _checked(materials, int(num_materials))
    tr = None if trace is None or trace.shape[0] == 0 else trace
    acc = sink.new_accumulator(meter=tr is not None)
    enc.run(matk.encode_face_materials, acc, tr, _NO_DATA, m, int(num_materials), np.zeros(4, np.int64),
            element="face_materials")
    return int(acc[sink.A_ROWS])


def decode_face_materials(dec: Any, num_polygons: int, num_materials: int,
                          trace: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Decode P indices from the open mesh block: (materials (P,), trace rows)."""
    tr = None if trace is None or trace.shape[0] == 0 else trace
    acc = sink.new_accumulator(meter=tr is not None)
    m = np.zeros(int(num_polygons), np.int64)
    info = np.zeros(4, np.int64)
    start = dec.bitpos
    dec.run(matk.decode_face_materials, acc, tr, _NO_OUT, m, int(num_materials), info, element="face_materials")
    if info[0] != matk.MATERR_NONE:
        raise BitstreamError(f"decoded material index out of range at polygon {int(info[1])}",
                             element="face_material_idx", bitpos=start, value=int(info[2]),
                             allowed=f"0..{int(info[3])}")
    return m, int(acc[sink.A_ROWS])


def count_face_materials(ctx: np.ndarray, materials: np.ndarray, num_materials: int) -> float:
    """Bits face_materials( ) costs from the states ``ctx`` (advanced in place)."""
    if not (isinstance(ctx, np.ndarray) and ctx.dtype == np.uint8 and ctx.shape == (mk.NUM_MESH_CTX,)
            and ctx.flags.c_contiguous and ctx.flags.writeable):
        raise ValueError(f"ctx must be the mesh block's {mk.NUM_MESH_CTX} writable uint8 context states")
    m = _checked(materials, int(num_materials))
    acc = sink.new_accumulator(meter=True)
    st, data, out = sink.count_state()
    data.setflags(write=False)
    matk.count_face_materials(st, data, out, ctx, acc, None, m, int(num_materials), np.zeros(4, np.int64))
    return acc[sink.A_COST] / sink.ONE_BIT


#: What the codec reads from the payload: (number of polygons, material header).
Inputs = Callable[[Any], tuple[int, MaterialHeader]]


def payload_inputs(s: Any) -> tuple[int, MaterialHeader]:
    """The default :data:`Inputs`: ``s.polygons.count`` and ``s.material_header``."""
    return s.polygons.count, s.material_header


class MaterialsCodec:
    """7.2.7 face_materials( ) as a BlockCodec for ``rw.ae_block`` (value: (P,) indices 0 .. M)."""

    def __init__(self, inputs: Inputs = payload_inputs) -> None:
        self.inputs = inputs

    def encode(self, enc: Any, s: Any, value: np.ndarray) -> None:
        P, h = self.inputs(s)
        if np.shape(value) != (P,):
            raise BitstreamError("face materials do not match the polygon count", element="face_materials",
                                 value=np.shape(value), allowed=f"({P},)")
        try:
            encode_face_materials(enc, value, h.num_materials)
        except ValueError as e:
            raise BitstreamError(str(e), element="face_materials") from None

    def decode(self, dec: Any, s: Any) -> np.ndarray:
        P, h = self.inputs(s)
        return decode_face_materials(dec, P, h.num_materials)[0]

    def decode_elements(self, dec: Any, s: Any) -> tuple[np.ndarray, list[TraceLine]]:
        P, h = self.inputs(s)
        trace = sink.new_trace(2 * P)
        value, rows = decode_face_materials(dec, P, h.num_materials, trace)
        return value, sink.element_lines(trace, rows, matk.ELEMENT_NAMES)

    def summary(self, value: np.ndarray) -> str:
        return f"{np.shape(value)[0]} polygon materials"


MATERIALS_CODEC = MaterialsCodec()

__all__ = ["MaterialHeader", "material_header", "from_wire", "encode_face_materials",
           "decode_face_materials", "count_face_materials", "MaterialsCodec", "MATERIALS_CODEC",
           "payload_inputs", "MAX_NAME_BYTES", "MAX_MATERIALS"]
