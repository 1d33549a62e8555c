"""``vertex_copies( )`` of the Asset profile's MESH unit (docs/copies.md 7.2.5, 8.1.5): API and block codec.

A UV seam is split by an exporter into copies that coincide in every frame.
``vertex_copies( )`` says, for every output vertex in order, whether it is a copy
of an earlier one and of which group; the result is ``first`` (Vout,), the
smallest output index of each vertex's group.  From it, vectorised here:

* :func:`coded_index` — the coded vertex (0 .. V − 1) of every output vertex:
  the non-copies numbered in output order, a copy taking its group's number (the welded
  triangles are ``coded_index(first)[faces]``, ``MeshPayload.coded_faces``).

The structure itself is the compiled walk :func:`famc.bitstream.copies_kernels.walk_copies`;
its inputs that depend on the faces only (the boundary loops of the split mesh
and the vertex classes) are derived by :func:`loop_neighbours`.  The functions
``encode_copies`` / ``decode_copies`` / ``count_copies`` run the walk in an
open CABAC block (or through the counting sink), and :class:`CopiesCodec` is the
block codec for ``SyntaxEngine.ae_block``.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream import copies_kernels as ck
from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import sink
from famc.bitstream.errors import BitstreamError
from famc.bitstream.syntax import TraceLine

__all__ = ["loop_neighbours", "check_first", "coded_index", "encode_copies",
           "decode_copies", "count_copies", "CopiesCodec", "COPIES_CODEC"]


# ---- what the walk derives from the faces (8.1.5), vectorised ------------------------------

def _check_faces(faces: Any, num_output_vertices: int) -> np.ndarray:
    """``faces`` as a C-contiguous (T, 3) int64 array of indices in 0 .. Vout − 1, else ValueError."""
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and f.dtype.kind not in "iu"):
        raise ValueError(f"faces must be a (T, 3) integer array, got shape {f.shape} dtype {f.dtype}")
    f = np.ascontiguousarray(f, dtype=np.int64)
    if f.size and not 0 <= f.min() <= f.max() < num_output_vertices:
        raise ValueError(f"face indices must be in 0..{num_output_vertices - 1}, "
                         f"got {int(f.min())}..{int(f.max())}")
    return f


def loop_neighbours(faces: np.ndarray, num_output_vertices: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """8.1.5 (boundary loops): ``(prev, next, vclass)``, each (Vout,) int64.

    Face-edge c = 3f + j runs from corner j of face f to corner (j + 1) mod 3;
    one whose ends are equal is ignored.  An undirected edge carried by exactly
    one face-edge is a boundary edge; next[a] = b and prev[b] = a for the
    boundary face-edge a → b of smallest c (-1 when a vertex has none).
    vclass: CLASS_BOUNDARY with a prev or a next, else CLASS_INTERIOR when a face
    uses the vertex, else CLASS_ISOLATED.
    """
    Vout = int(num_output_vertices)
    faces = _check_faces(faces, Vout)
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    c = np.flatnonzero(a != b)
    key = np.minimum(a[c], b[c]) * Vout + np.maximum(a[c], b[c])
    _, inv, count = np.unique(key, return_inverse=True, return_counts=True)
    bnd = c[count[inv.reshape(-1)] == 1]
    none = a.size
    nxt_c = np.full(Vout, none, dtype=np.int64)
    prv_c = np.full(Vout, none, dtype=np.int64)
    np.minimum.at(nxt_c, a[bnd], bnd)
    np.minimum.at(prv_c, b[bnd], bnd)
    b_ext, a_ext = np.append(b, -1), np.append(a, -1)      # index `none` gives -1
    nxt, prv = b_ext[nxt_c], a_ext[prv_c]
    used = np.bincount(a, minlength=Vout) > 0
    vclass = np.where((nxt >= 0) | (prv >= 0), ck.CLASS_BOUNDARY,
                      np.where(used, ck.CLASS_INTERIOR, ck.CLASS_ISOLATED)).astype(np.int64)
    return prv, nxt, vclass


def check_first(first: Any) -> np.ndarray:
    """``first`` as a (Vout,) int64 array, else ValueError naming what is wrong.

    A valid grouping has 0 <= first[v] <= v and first[first[v]] == first[v]
    (every group named by its smallest member, which names itself).
    """
    f = np.asarray(first)
    if f.ndim != 1 or (f.size and f.dtype.kind not in "iu"):
        raise ValueError(f"first must be a 1-D integer array, got shape {f.shape} dtype {f.dtype}")
    f = np.ascontiguousarray(f, dtype=np.int64)
    idx = np.arange(f.size)
    bad = np.flatnonzero((f < 0) | (f > idx))
    if bad.size:
        v = int(bad[0])
        raise ValueError(f"first[{v}] = {int(f[v])} is not in 0..{v} (a copy's group starts earlier)")
    bad = np.flatnonzero(f[f] != f)
    if bad.size:
        v = int(bad[0])
        raise ValueError(f"first[{v}] = {int(f[v])} but first[{int(f[v])}] = {int(f[f[v]])}: "
                         "a group must be named by its first member")
    return f


def coded_index(first: np.ndarray) -> np.ndarray:
    """8.1.5: (Vout,) the coded vertex 0 .. V − 1 of every output vertex.

    The non-copies (first[v] == v) are numbered in output order; a copy takes
    its group's number.  V = number of non-copies = max + 1 (0 when Vout = 0).
    """
    f = check_first(first)
    head = f == np.arange(f.size)
    return (np.cumsum(head) - 1)[f]


# ---- the walk in a CABAC block / through the counting sink ---------------------------------

_NO_DATA = np.zeros(1, dtype=np.uint8)
_NO_DATA.setflags(write=False)
_NO_OUT = np.zeros(1, dtype=np.uint8)


def _walk_args(faces: np.ndarray, first: np.ndarray) -> tuple[np.ndarray, ...]:
    """(first, prev, next, vclass, work, ent, cand): the walk's arguments after ``trace``."""
    prv, nxt, vclass = loop_neighbours(faces, first.size)
    return (first, prv, nxt, vclass, np.zeros((ck.NUM_WORK, first.size), np.int64),
            np.zeros(ck.MAX_ENTRIES, np.int64), np.zeros(ck.MAX_COPY_CAND, np.int64))


def _trace_or_none(trace: np.ndarray | None) -> tuple[np.ndarray | None, np.ndarray]:
    tr = None if trace is None or trace.shape[0] == 0 else trace
    return tr, sink.new_accumulator(meter=tr is not None)


def encode_copies(enc: Any, faces: np.ndarray, first: np.ndarray, trace: np.ndarray | None = None) -> int:
    """Code the grouping ``first`` (Vout,) of the output vertices of ``faces`` (T, 3) into the
    open block ``enc`` (7.2.5); returns the trace rows written.  ValueError if invalid."""
    first = check_first(first)
    tr, acc = _trace_or_none(trace)
    enc.run(ck.encode_copies, acc, tr, _NO_DATA, *_walk_args(faces, first), element="vertex_copies")
    return int(acc[sink.A_ROWS])


def decode_copies(dec: Any, faces: np.ndarray, num_output_vertices: int, num_coded: int | None = None,
                  trace: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Decode ``vertex_copies( )`` for Vout output vertices from the open block ``dec``:
    ``(first, trace rows written)``.

    ``num_coded`` (num_vertices of the sequence header), when given, is checked
    against V, the number of groups decoded (BitstreamError when they differ).
    """
    Vout = int(num_output_vertices)
    first = np.zeros(max(Vout, 0), dtype=np.int64)
    tr, acc = _trace_or_none(trace)
    start = dec.bitpos
    dec.run(ck.decode_copies, acc, tr, _NO_OUT, *_walk_args(faces, first), element="vertex_copies")
    if num_coded is not None:
        V = int(np.count_nonzero(first == np.arange(Vout)))
        if V != num_coded:
            raise BitstreamError("vertex_copies( ) leaves a number of coded vertices other than num_vertices",
                                 element="vertex_copies", bitpos=start, value=V, allowed=str(int(num_coded)))
    return first, int(acc[sink.A_ROWS])


def count_copies(ctx: np.ndarray, faces: np.ndarray, first: np.ndarray,
                 trace: np.ndarray | None = None) -> float:
    """Bits ``vertex_copies( )`` of ``first`` costs from the context states ``ctx`` (the mesh
    block's, advanced in place as the encoder would): the coder's walk through the counting sink.
    With ``trace``, its rows (zeroed first) record every element as it would be coded."""
    if not (isinstance(ctx, np.ndarray) and ctx.dtype == np.uint8 and ctx.shape == (mk.NUM_MESH_CTX,)
            and ctx.flags.c_contiguous and ctx.flags.writeable):
        raise ValueError(f"ctx must be the mesh block's {mk.NUM_MESH_CTX} writable uint8 context states")
    first = check_first(first)
    tr = None if trace is None or trace.shape[0] == 0 else trace
    acc = sink.new_accumulator(meter=True)
    st, data, out = sink.count_state()
    data.setflags(write=False)
    ck.count_copies(st, data, out, ctx, acc, tr, *_walk_args(faces, first))
    return acc[sink.A_COST] / sink.ONE_BIT


class CopiesCodec:
    """7.2.5 vertex_copies( ): ``first`` (Vout,) of the payload, coded per 8.1.5.

    The payload supplies the decoded output triangles (attribute ``faces_attr``)
    and Vout (``vout_attr``); ``num_coded_attr``, when set, names an attribute
    (or a callable of the payload) holding num_vertices, checked on decoding.
    """

    def __init__(self, faces_attr: str = "faces", vout_attr: str = "num_output_vertices",
                 num_coded: Any = None) -> None:
        self.faces_attr, self.vout_attr, self.num_coded = faces_attr, vout_attr, num_coded

    def _expected(self, s: Any) -> int | None:
        if self.num_coded is None:
            return None
        return int(self.num_coded(s) if callable(self.num_coded) else getattr(s, self.num_coded))

    def encode(self, enc: Any, s: Any, value: Any) -> None:
        try:
            encode_copies(enc, getattr(s, self.faces_attr), value)
        except ValueError as e:
            raise BitstreamError(str(e), element="vertex_copies") from None

    def decode(self, dec: Any, s: Any) -> np.ndarray:
        return decode_copies(dec, getattr(s, self.faces_attr), getattr(s, self.vout_attr), self._expected(s))[0]

    def decode_elements(self, dec: Any, s: Any) -> tuple[np.ndarray, list[TraceLine]]:
        """``first`` and one trace line per element (``famc-trace --elements``)."""
        Vout = int(getattr(s, self.vout_attr))
        trace = sink.new_trace(ck.MAX_VERTEX_ELEMENTS * max(Vout, 0))
        first, rows = decode_copies(dec, getattr(s, self.faces_attr), Vout, self._expected(s), trace)
        return first, sink.element_lines(trace, rows, ck.ELEMENT_NAMES)

    def summary(self, value: Any) -> str:
        f = np.asarray(value)
        return f"{f.size} output vertices, {int(np.count_nonzero(f != np.arange(f.size)))} copies"


COPIES_CODEC = CopiesCodec()
