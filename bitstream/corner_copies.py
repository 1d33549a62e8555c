"""The welded form of a seamed mesh (``welded_faces_flag`` 1; docs/copies.md 7.2.5.1, 7.2.8, 8.1.8):
API and block codecs.

With the flag, the MESH block codes ``vertex_copies( )`` first and without the
faces (:class:`WeldedCopiesCodec`), ``mesh_faces( )`` over the V welded vertices
(``famc.bitstream.mesh``), then ``corner_copies( )`` (:class:`CornerCopiesCodec`):
which member of its group every corner of the output triangles uses.  The
output triangles are the welded ones, same order and rotation, every corner
replaced by that member; everything after them in the block works on them as
with the flag 0.  The walks are :mod:`famc.bitstream.corner_copies_kernels`.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream import corner_copies_kernels as wk
from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import sink
from famc.bitstream.copies import check_first, coded_index
from famc.bitstream.errors import BitstreamError
from famc.bitstream.syntax import TraceLine

__all__ = ["encode_welded_copies", "decode_welded_copies", "count_welded_copies", "groups_of",
           "corner_errors", "encode_corner_copies", "decode_corner_copies", "count_corner_copies",
           "WeldedCopiesCodec", "CornerCopiesCodec", "WELDED_COPIES_CODEC", "CORNER_COPIES_CODEC"]


# ---- vertex_copies( ) of the welded form (7.2.5.1) --------------------------------------------

def _copies_work(Vout: int) -> np.ndarray:
    return np.zeros((3, max(Vout, 1)), np.int64)


def encode_welded_copies(enc: Any, first: Any, trace: np.ndarray | None = None) -> int:
    """Code the grouping ``first`` (Vout,) in the welded form into the open block ``enc``;
    returns the trace rows written.  ValueError if ``first`` is not a valid grouping."""
    first = check_first(first)
    return sink.encode_walk(enc, wk.encode_welded_copies, first, _copies_work(first.size),
                            trace=trace, element="welded_vertex_copies")[1]


def decode_welded_copies(dec: Any, num_output_vertices: int, num_coded: int | None = None,
                         trace: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """``(first, trace rows)`` of the welded form's vertex_copies( ) for Vout output vertices;
    ``num_coded`` (num_vertices), when given, must equal the number of groups decoded."""
    Vout = max(int(num_output_vertices), 0)
    first = np.zeros(Vout, dtype=np.int64)
    start = dec.bitpos
    rows = sink.decode_walk(dec, wk.decode_welded_copies, first, _copies_work(Vout),
                            trace=trace, element="welded_vertex_copies")[1]
    if num_coded is not None:
        V = int(np.count_nonzero(first == np.arange(Vout)))
        if V != num_coded:
            raise BitstreamError("welded_vertex_copies( ) leaves a number of coded vertices other than num_vertices",
                                 element="welded_vertex_copies", bitpos=start, value=V, allowed=str(int(num_coded)))
    return first, rows


def count_welded_copies(ctx: np.ndarray, first: Any) -> float:
    """Bits of the welded form's vertex_copies( ) from the mesh block's states ``ctx`` (advanced)."""
    first = check_first(first)
    return sink.count_bits(wk.count_welded_copies, ctx, first, _copies_work(first.size),
                           contexts=mk.NUM_MESH_CTX)


# ---- corner_copies( ) (7.2.8, 8.1.8) -------------------------------------------------------

def groups_of(first: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """8.1.8: ``(welded, mem, ptr, rank)`` of a grouping: the welded vertex (the groups numbered
    by their first member, in output order) of every output vertex, the output vertices
    grouped by welded vertex in output order, each group's start (V + 1,), and every output
    vertex's position in its group."""
    welded = coded_index(first)
    V = int(welded.max()) + 1 if welded.size else 0
    mem = np.argsort(welded, kind="stable").astype(np.int64)
    ptr = np.zeros(V + 1, dtype=np.int64)
    np.cumsum(np.bincount(welded, minlength=V), out=ptr[1:])
    rank = np.empty_like(mem)
    rank[mem] = np.arange(mem.size) - ptr[welded[mem]]
    return welded, mem, ptr, rank


def _fan_flags(fan_start: np.ndarray | None, T: int) -> np.ndarray:
    """The walk's per-triangle "continues a fan" flags (zeros without fans)."""
    if fan_start is None:
        return np.zeros(T, dtype=np.int64)
    return (~np.asarray(fan_start, dtype=bool)).astype(np.int64)


def corner_errors(welded: np.ndarray, faces: np.ndarray, first: np.ndarray,
                  fan_start: np.ndarray | None = None) -> str | None:
    """Why the output triangles ``faces`` cannot be coded over the welded triangles ``welded``
    (a corner on another group, a fan's inferred corner differing), or None."""
    w, _, _, _ = groups_of(first)
    if faces.shape != welded.shape:
        return f"output triangles of shape {faces.shape} for welded triangles of shape {welded.shape}"
    if faces.size and (faces.min() < 0 or faces.max() >= w.size):
        return f"output triangle corners must be in 0..{w.size - 1}"
    bad = np.argwhere(w[faces] != welded) if faces.size else np.zeros((0, 2), int)
    if bad.size:
        f, j = (int(x) for x in bad[0])
        return f"corner {j} of output triangle {f} is not a copy of welded vertex {int(welded[f, j])}"
    cont = np.flatnonzero(_fan_flags(fan_start, faces.shape[0]))
    if cont.size and (cont[0] == 0 or np.any(faces[cont, 0] != faces[cont - 1, 0])
                      or np.any(faces[cont, 1] != faces[cont - 1, 2])):
        return "an output triangle continuing a fan does not repeat its predecessor's corners"
    return None


def _corner_args(welded: np.ndarray, faces: np.ndarray, first: np.ndarray,
                 fan_start: np.ndarray | None) -> tuple[np.ndarray, ...]:
    _, mem, ptr, rank = groups_of(first)
    T, V = welded.shape[0], ptr.size - 1
    return (welded, faces, _fan_flags(fan_start, T), mem, ptr, rank, np.zeros(max(V, 1), np.int64),
            np.zeros(max(3 * T, 1), np.int64), np.zeros(max(V, 1), np.int64))


def _checked(welded: Any, faces: Any, first: Any, fan_start: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    first = check_first(first)
    welded = np.ascontiguousarray(welded, dtype=np.int64).reshape(-1, 3)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    why = corner_errors(welded, faces, first, fan_start)
    if why is not None:
        raise ValueError(why)
    return welded, faces, first


def encode_corner_copies(enc: Any, welded: Any, faces: Any, first: Any, fan_start: Any = None,
                         trace: np.ndarray | None = None) -> int:
    """Code which member every corner of ``faces`` (the output triangles) uses over ``welded``
    (their welded triangles, group numbering of :func:`groups_of`); ValueError if they disagree."""
    welded, faces, first = _checked(welded, faces, first, fan_start)
    return sink.encode_walk(enc, wk.encode_corner_copies, *_corner_args(welded, faces, first, fan_start),
                            trace=trace, element="corner_copies")[1]


def decode_corner_copies(dec: Any, welded: np.ndarray, first: np.ndarray, fan_start: Any = None,
                         trace: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """``(output triangles (T, 3), trace rows)`` of corner_copies( ) over the decoded ``welded``."""
    welded = np.ascontiguousarray(welded, dtype=np.int64).reshape(-1, 3)
    faces = np.zeros_like(welded)
    rows = sink.decode_walk(dec, wk.decode_corner_copies, *_corner_args(welded, faces, first, fan_start),
                            trace=trace, element="corner_copies")[1]
    return faces, rows


def count_corner_copies(ctx: np.ndarray, welded: Any, faces: Any, first: Any, fan_start: Any = None) -> float:
    """Bits of corner_copies( ) from the mesh block's states ``ctx`` (advanced in place)."""
    welded, faces, first = _checked(welded, faces, first, fan_start)
    return sink.count_bits(wk.count_corner_copies, ctx, *_corner_args(welded, faces, first, fan_start),
                           contexts=mk.NUM_MESH_CTX)


# ---- block codecs ----------------------------------------------------------------------------

class WeldedCopiesCodec:
    """7.2.5.1 vertex_copies( ) with welded_faces_flag 1: ``first`` (Vout,), coded without faces."""

    def __init__(self, num_coded: Any = None) -> None:
        self.num_coded = num_coded

    def _expected(self, s: Any) -> int | None:
        return None if self.num_coded is None else int(self.num_coded(s))

    def encode(self, enc: Any, s: Any, value: Any) -> None:
        try:
            encode_welded_copies(enc, value)
        except ValueError as e:
            raise BitstreamError(str(e), element="welded_vertex_copies") from None

    def decode(self, dec: Any, s: Any) -> np.ndarray:
        return decode_welded_copies(dec, s.num_output_vertices, self._expected(s))[0]

    def decode_elements(self, dec: Any, s: Any) -> tuple[np.ndarray, list[TraceLine]]:
        Vout = int(s.num_output_vertices)
        trace = sink.new_trace(wk.MAX_VERTEX_ELEMENTS * max(Vout, 0))
        first, rows = decode_welded_copies(dec, Vout, self._expected(s), trace)
        return first, sink.element_lines(trace, rows, wk.ELEMENT_NAMES)

    def summary(self, value: Any) -> str:
        f = np.asarray(value)
        return f"{f.size} output vertices, {int(np.count_nonzero(f != np.arange(f.size)))} copies"


class CornerCopiesCodec:
    """7.2.8 corner_copies( ): the output triangles ``faces`` rebuilt from ``s.welded_faces``
    (decoded by mesh_faces( ) before it), ``s.first`` and, with fans, ``s.fan_start``."""

    @staticmethod
    def _fans(s: Any) -> np.ndarray | None:
        return s.fan_start if s.polygons_flag and not s.polygon_diagonals_flag else None

    def encode(self, enc: Any, s: Any, value: Any) -> None:
        try:
            # The encoder's welded triangles are those of its output triangles (mesh_faces( )
            # of the welded form coded the same).
            welded = coded_index(check_first(s.first))[np.asarray(value, dtype=np.int64)]
            encode_corner_copies(enc, welded, value, s.first, self._fans(s))
        except ValueError as e:
            raise BitstreamError(str(e), element="corner_copies") from None

    def decode(self, dec: Any, s: Any) -> np.ndarray:
        return decode_corner_copies(dec, s.welded_faces, s.first, self._fans(s))[0]

    def decode_elements(self, dec: Any, s: Any) -> tuple[np.ndarray, list[TraceLine]]:
        trace = sink.new_trace(wk.MAX_CORNER_ELEMENTS * 3 * int(np.shape(s.welded_faces)[0]))
        faces, rows = decode_corner_copies(dec, s.welded_faces, s.first, self._fans(s), trace)
        return faces, sink.element_lines(trace, rows, wk.ELEMENT_NAMES)

    def summary(self, value: Any) -> str:
        return f"{np.shape(value)[0]} output triangles"


WELDED_COPIES_CODEC = WeldedCopiesCodec()
CORNER_COPIES_CODEC = CornerCopiesCodec()
