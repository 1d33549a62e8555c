"""``seam_edges( )`` of the welded form (``seam_edges_flag`` 1; docs/copies.md 7.2.9, 8.1.9): API and
block codec.

With the flag, the MESH block codes ``mesh_faces( )`` over the V welded vertices and
then this structure, which gives both the grouping ``first`` (a group's members
follow their head in output order, the heads in welded order) and the output
triangles (the welded ones, same order and rotation, every corner replaced by the
member of its wedge).  The walk is :func:`famc.bitstream.seam_kernels.walk_seams`;
:func:`edge_tables` derives what it needs of the welded triangles.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream import mesh_kernels as mk
from famc.bitstream import seam_kernels as sk
from famc.bitstream.cabac import sink
from famc.bitstream.copies import check_first, coded_index
from famc.bitstream.errors import BitstreamError
from famc.bitstream.syntax import TraceLine

__all__ = ["edge_tables", "groups_follow_heads", "encode_seams", "decode_seams", "count_seams",
           "SeamEdgesCodec", "SEAM_EDGES_CODEC"]


def edge_tables(welded: np.ndarray, V: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """8.1.9: ``(twin (3T,), degree (V,), border (V,))`` of the welded triangles.

    Half-edge 3f + j runs from corner j of triangle f to corner j + 1 mod 3.  Its twin
    is the half-edge running the other way when each direction occurs exactly once
    (an interior edge of an oriented surface) and the ends differ, else -1.  degree:
    the interior edges at each vertex; border: 1 for a vertex on a half-edge without
    twin (or a triangle with two equal corners).
    """
    welded = np.ascontiguousarray(welded, dtype=np.int64).reshape(-1, 3)
    a, b = welded.reshape(-1), np.roll(welded, -1, axis=1).reshape(-1)
    key, rev = a * V + b, b * V + a
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    same = np.searchsorted(sorted_key, key, "right") - np.searchsorted(sorted_key, key, "left")
    at = np.searchsorted(sorted_key, rev, "left")
    other = np.searchsorted(sorted_key, rev, "right") - at
    twin = np.full(key.size, -1, dtype=np.int64)
    ok = (same == 1) & (other == 1) & (a != b)
    twin[ok] = order[at[ok]]
    twin[twin // 3 == np.arange(key.size) // 3] = -1          # both ways in one triangle
    degree = np.bincount(a[twin >= 0], minlength=V).astype(np.int64)
    border = np.zeros(V, dtype=np.int64)
    border[a[twin < 0]] = 1
    border[b[twin < 0]] = 1
    return twin, degree, border


def groups_follow_heads(first: np.ndarray) -> bool:
    """Whether every group's members follow its head in output order (what the form implies)."""
    first = np.asarray(first, dtype=np.int64)
    v = np.arange(first.size)
    prev = np.r_[-1, first[:-1]]
    return bool(np.all((first == v) | (first == prev)))


def _work(welded: np.ndarray, V: int) -> tuple[np.ndarray, ...]:
    """The walk's last five arguments: ``count`` (V,) and ``rebuilt`` (T, 3), written by every
    mode, then ``vwork``, ``cwork`` and ``info``."""
    T = welded.shape[0]
    return (np.zeros(V, np.int64), np.zeros((T, 3), np.int64), np.zeros((sk.NUM_VWORK, V + 1), np.int64),
            np.zeros((sk.NUM_CWORK, max(3 * T, 1)), np.int64), np.zeros(2, np.int64))


def _encoder_args(welded: Any, faces: Any, first: Any) -> tuple[np.ndarray, ...]:
    """The walk's arguments for encoding or counting ``faces`` over ``welded`` with ``first``;
    ValueError when the members do not follow their heads or are not copies of ``welded``
    (what else the form cannot code, the walk reports: :func:`_checked_run`)."""
    first = check_first(first)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    welded = np.ascontiguousarray(welded, dtype=np.int64).reshape(-1, 3)
    if not groups_follow_heads(first):
        raise ValueError("a group's members do not follow its head in output order")
    w = coded_index(first)
    V = int(w.max()) + 1 if w.size else 0
    if faces.shape != welded.shape or (faces.size and not np.array_equal(w[faces], welded)):
        raise ValueError("the output triangles are not copies of the welded triangles")
    member = np.arange(first.size, dtype=np.int64) - first
    kin = np.bincount(w, minlength=V).astype(np.int64)
    return (welded, *edge_tables(welded, V), faces, member, kin, *_work(welded, V))


def _checked_run(args: tuple[np.ndarray, ...]) -> None:
    """After an encoding or counting walk: ValueError unless it rebuilt the input."""
    _, _, _, _, faces, _, _, _, rebuilt, _, _, info = args
    if info[0] != sk.SERR_NONE:
        raise ValueError(f"welded vertex {int(info[1])}: its copies are not one per wedge of its corners "
                         "(seam_edges( ) cannot code them)")
    if not np.array_equal(rebuilt, faces):
        raise ValueError("seam_edges( ) rebuilds other output triangles")


def encode_seams(enc: Any, welded: Any, faces: Any, first: Any, trace: np.ndarray | None = None) -> int:
    """Code the grouping ``first`` and the output triangles ``faces`` over ``welded`` into the
    open block ``enc``; returns the trace rows written.  ValueError if the form cannot."""
    args = _encoder_args(welded, faces, first)
    rows = sink.encode_walk(enc, sk.encode_seams, *args, trace=trace, element="seam_edges")[1]
    _checked_run(args)
    return rows


def decode_seams(dec: Any, welded: np.ndarray, num_vertices: int, num_output_vertices: int,
                 trace: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """``(first (Vout,), output triangles (T, 3), trace rows)`` of seam_edges( ) over the decoded
    welded triangles of ``num_vertices`` vertices; BitstreamError when the members do not
    number ``num_output_vertices``."""
    welded = np.ascontiguousarray(welded, dtype=np.int64).reshape(-1, 3)
    return _decoded(dec, welded, int(num_vertices), int(num_output_vertices), trace)


def _decoded(dec: Any, welded: np.ndarray, V: int, Vout: int,
             trace: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, int]:
    T = welded.shape[0]
    start = dec.bitpos
    args = (welded, *edge_tables(welded, V), np.zeros((T, 3), np.int64), np.zeros(1, np.int64),
            np.zeros(max(V, 1), np.int64), *_work(welded, V))
    rows = sink.decode_walk(dec, sk.decode_seams, *args, trace=trace, element="seam_edges")[1]
    _, _, _, _, _, _, _, count, rebuilt, _, _, _ = args
    total = int(count.sum())
    if total != Vout:
        raise BitstreamError("seam_edges( ) numbers other than num_output_vertices output vertices",
                             element="seam_edges", bitpos=start, value=total, allowed=str(Vout))
    offsets = np.zeros(V + 1, np.int64)
    np.cumsum(count, out=offsets[1:])
    return np.repeat(offsets[:-1], count), rebuilt, rows


def count_seams(ctx: np.ndarray, welded: Any, faces: Any, first: Any) -> float:
    """Bits of seam_edges( ) from the mesh block's states ``ctx`` (advanced in place);
    ValueError if the form cannot code them."""
    args = _encoder_args(welded, faces, first)
    bits = sink.count_bits(sk.count_seams, ctx, *args, contexts=mk.NUM_MESH_CTX)
    _checked_run(args)
    return bits


class SeamEdgesCodec:
    """7.2.9 seam_edges( ): the output triangles ``faces`` (the value) and the grouping ``s.first``
    from ``s.welded_faces`` (decoded by mesh_faces( ) before it); decoding sets ``s.first`` too,
    the grouping being implied by the structure."""

    def encode(self, enc: Any, s: Any, value: Any) -> None:
        try:
            welded = coded_index(check_first(s.first))[np.asarray(value, dtype=np.int64)]
            encode_seams(enc, welded, value, s.first)
        except ValueError as e:
            raise BitstreamError(str(e), element="seam_edges") from None

    def _decode(self, dec: Any, s: Any, trace: np.ndarray | None) -> tuple[np.ndarray, int]:
        V = int(s.ctx.seq.num_vertices)
        first, faces, rows = _decoded(dec, np.ascontiguousarray(s.welded_faces, dtype=np.int64).reshape(-1, 3),
                                      V, int(s.num_output_vertices), trace)
        s.first = first
        return faces, rows

    def decode(self, dec: Any, s: Any) -> np.ndarray:
        return self._decode(dec, s, None)[0]

    def decode_elements(self, dec: Any, s: Any) -> tuple[np.ndarray, list[TraceLine]]:
        T = int(np.shape(s.welded_faces)[0])
        trace = sink.new_trace(6 * T + 2 * int(s.ctx.seq.num_vertices) + 1)
        faces, rows = self._decode(dec, s, trace)
        return faces, sink.element_lines(trace, rows, sk.ELEMENT_NAMES)

    def summary(self, value: Any) -> str:
        return f"{np.shape(value)[0]} output triangles"


SEAM_EDGES_CODEC = SeamEdgesCodec()
