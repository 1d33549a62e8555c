"""The MESH unit (docs/mesh.md, clauses 7.2 and 8.1): connectivity and the first frame.

``mesh_payload`` carries the geometry grid (origin, step, position_bits) in
fixed-length syntax, then one CABAC block with two bulk structures coded by the
kernels of :mod:`famc.bitstream.mesh_kernels`: ``mesh_faces( )`` (the T
triangles, in order, each with its own rotation) and ``mesh_first_frame( )``
(the V first-frame grid coordinates ``q1``, in vertex order).  Sizes come from
the active sequence header (``num_vertices``, ``num_faces``), which the level
has already bounded.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from famc.bitstream import mesh_kernels as mk
from famc.bitstream.errors import BitstreamError
from famc.bitstream.headers import SequenceHeader
from famc.bitstream.stream import DecodingContext, register_payload
from famc.bitstream.syntax import SyntaxEngine, syntax_structure
from famc.bitstream.units import UnitType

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
    """The kernel's error report (mesh_kernels.MERR_*) as a BitstreamError with the decoded value."""
    if info[0] != mk.MERR_NONE:
        i = int(info[1])
        what = _KERNEL_ERRORS.get(int(info[0]), "value")
        raise BitstreamError(f"decoded {what} out of range at {element}[{i // 3}][{i % 3}]",
                             element=element, bitpos=bitpos, value=int(info[2]),
                             allowed=f"0..{int(info[3])}")


class FacesCodec:
    """7.2.2 mesh_faces( ): the (T, 3) vertex indices, coded per 8.1.1."""

    def encode(self, enc: Any, s: MeshPayload, value: Any) -> None:
        seq = _sequence(s)
        faces = _int_array(value, (seq.num_faces, 3), "mesh_faces")
        if faces.size and (faces.min() < 0 or faces.max() >= seq.num_vertices):
            raise BitstreamError("face index out of range", element="mesh_faces",
                                 value=(int(faces.min()), int(faces.max())),
                                 allowed=f"0..{seq.num_vertices - 1}")
        T, V = faces.shape[0], seq.num_vertices
        enc.run(mk.enc_faces, faces, np.full(V, -1, np.int64), np.empty(3 * T, np.int64),
                np.zeros(mk.CACHE_SIZE, np.int64), np.zeros(mk.MAX_CANDIDATES, np.int64),
                np.zeros(V, np.int64), element="mesh_faces")

    def decode(self, dec: Any, s: MeshPayload) -> np.ndarray:
        seq = _sequence(s)
        T, V = seq.num_faces, seq.num_vertices
        faces = np.zeros((T, 3), dtype=np.int64)
        info = np.zeros(4, dtype=np.int64)
        start = dec.bitpos
        dec.run(mk.dec_faces, faces, V, np.full(V, -1, np.int64), np.empty(3 * T, np.int64),
                np.zeros(mk.CACHE_SIZE, np.int64), np.zeros(mk.MAX_CANDIDATES, np.int64), np.zeros(V, np.int64), info,
                element="mesh_faces")
        _raise_kernel_error(info, "mesh_faces", start)
        return faces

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
        r = mk.prediction_recipe(s.faces, seq.num_vertices)
        enc.run(mk.enc_first_frame, q1, r.kind, r.ptr, r.refs, int(s.position_bits),
                np.zeros_like(q1), element="mesh_first_frame")

    def decode(self, dec: Any, s: MeshPayload) -> np.ndarray:
        V = _sequence(s).num_vertices
        q1 = np.zeros((V, 3), dtype=np.int64)
        info = np.zeros(4, dtype=np.int64)
        start = dec.bitpos
        r = mk.prediction_recipe(s.faces, V)
        dec.run(mk.dec_first_frame, q1, r.kind, r.ptr, r.refs, int(s.position_bits),
                np.zeros_like(q1), info, element="mesh_first_frame")
        _raise_kernel_error(info, "mesh_first_frame", start)
        return q1

    def summary(self, value: Any) -> str:
        return f"{np.shape(value)[0]} vertices"


FACES_CODEC = FacesCodec()
FIRST_FRAME_CODEC = FirstFrameCodec()


@syntax_structure("mesh_payload")
def mesh_payload(rw: SyntaxEngine, s: MeshPayload) -> None:
    _sequence(s)
    for i in range(3):
        rw.u(s.origin, i, 32, name="origin")
        _check_finite(rw, s.origin[i], f"origin[{i}]")
    rw.u(s, "step", 32, 1, FLOAT32_MAX_BITS)
    rw.u(s, "position_bits", 5, 1, MAX_POSITION_BITS)
    rw.cabac_begin("mesh_cabac", MESH_PRE_CTX_STATE)
    rw.ae_block(s, "faces", FACES_CODEC, name="mesh_faces")
    rw.ae_block(s, "q1", FIRST_FRAME_CODEC, name="mesh_first_frame")
    rw.cabac_end("mesh_cabac")


register_payload(UnitType.MESH, mesh_payload, MeshPayload)

__all__ = ["MeshPayload", "mesh_payload", "FacesCodec", "FirstFrameCodec", "FACES_CODEC",
           "FIRST_FRAME_CODEC", "MESH_PRE_CTX_STATE", "MAX_POSITION_BITS", "FLOAT32_MAX_BITS"]
