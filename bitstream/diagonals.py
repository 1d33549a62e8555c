"""``polygon_diagonals( )`` (docs/mesh.md 7.2.2, 8.1.4.2): API and block codec.

The structure's value is ``label`` (T,): the polygon of every triangle of
``mesh_faces( )``, canonically the polygon's first triangle (what decoding
gives; any labels with the same partition encode the same).  The walk is
:func:`famc.bitstream.polygon_kernels.walk_diagonals`; :func:`polygons_of`
lists the polygons it rebuilds, which is what the decoder outputs, and
:func:`label_errors` says why labels cannot be coded (the rule of 8.1.4.2
rebuilds other polygons from them).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream import mesh_kernels as mk
from famc.bitstream import polygon_kernels as pk
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.engine import init_contexts
from famc.bitstream.errors import BitstreamError
from famc.bitstream.surface import Polygons
from famc.bitstream.syntax import TraceLine

__all__ = ["encode_diagonals", "decode_diagonals", "count_diagonals", "polygons_of", "canonical_labels",
           "label_errors", "initial_states", "DiagonalsCodec", "DIAGONALS_CODEC"]


def _checked(faces: Any, label: Any, num_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """C-contiguous int64 ``faces`` (T, 3) in 0..V-1 and ``label`` (T,), else ValueError."""
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and not 0 <= f.min() <= f.max() < num_vertices):
        # The walk indexes its per-vertex arrays by these unchecked.
        raise ValueError(f"faces must be (T, 3) vertex indices in 0..{num_vertices - 1}")
    lab = np.ascontiguousarray(label, dtype=np.int64)
    if lab.shape != (f.shape[0],):
        raise ValueError(f"label must have shape ({f.shape[0]},), not {lab.shape}")
    return f, lab


def _counted(faces: np.ndarray, label: np.ndarray, num_vertices: int,
             ctx: np.ndarray | None = None) -> tuple[float, tuple[np.ndarray, ...]]:
    """The counting walk: (bits from ``ctx`` (the block's initial states if None), its work
    arrays after it)."""
    if ctx is None:
        ctx = initial_states()
    work = pk.work_arrays(faces.shape[0], num_vertices)
    bits = sink.count_bits(pk.count_diagonals, ctx, faces, label, *work, contexts=mk.NUM_MESH_CTX)
    return bits, work


def initial_states() -> np.ndarray:
    """The mesh block's context states at its start (9.2.1 from Table 7-2's preCtxState)."""
    return init_contexts(np.full(mk.NUM_MESH_CTX, 64, dtype=np.uint8))


def _lists(values: np.ndarray, work: tuple[np.ndarray, ...]) -> Polygons:
    """The polygons (8.1.4.2) the walk's cycle arrays hold, each corner's ``values[t, j]``
    (the faces: its vertex)."""
    T = values.shape[0]
    offsets, corners = np.zeros(T + 1, np.int64), np.zeros(3 * T, np.int64)
    P = pk.polygon_lists(np.ascontiguousarray(values, dtype=np.int64), work[2], work[3], offsets, corners)
    if P < 0:      # cannot happen: every splice joins two cycles into one
        raise BitstreamError("a polygon's cycle does not close", element="polygon_diagonals")
    return Polygons(offsets[:P + 1].copy(), corners[:offsets[P]].copy())


def canonical_labels(label: np.ndarray) -> np.ndarray:
    """Every triangle's label replaced by the first triangle with that label."""
    label = np.asarray(label, dtype=np.int64)
    _, first, inverse = np.unique(label, return_index=True, return_inverse=True)
    return first[inverse.reshape(-1)].astype(np.int64)


def polygons_of(faces: np.ndarray, label: np.ndarray, num_vertices: int,
                values: np.ndarray | None = None) -> tuple[Polygons, np.ndarray]:
    """``(polygons, labels)`` that decoding rebuilds (8.1.4.2) from ``faces`` coded with ``label``:
    the polygons in the order of their first triangles, and the canonical labels of that
    partition (equal to :func:`canonical_labels` of ``label`` unless the rule cannot code it).
    With ``values`` (T, 3), the polygons list ``values[t, j]`` in place of each corner's vertex
    (the encoder's input corner of each, to carry per-corner attributes)."""
    faces, label = _checked(faces, label, int(num_vertices))
    work = _counted(faces, label, int(num_vertices))[1]
    return _lists(faces if values is None else values, work), _reps(work[3])


def _reps(poly: np.ndarray) -> np.ndarray:
    """Representative of every triangle from the union-find links (vectorised pointer jumping)."""
    rep = poly[pk.P_REP].copy()
    while True:
        nxt = rep[rep]
        if np.array_equal(nxt, rep):
            return rep
        rep = nxt


def label_errors(faces: np.ndarray, label: np.ndarray, num_vertices: int) -> str | None:
    """Why ``label`` cannot be coded with ``faces`` (the polygons rebuilt would differ), or None."""
    rep = polygons_of(faces, label, num_vertices)[1]
    bad = np.flatnonzero(rep != canonical_labels(label))
    if bad.size:
        return (f"triangle {int(bad[0])}'s polygon is not rebuilt by the diagonals' rule (8.1.4.2): "
                "its triangles are not joined by twin edges")
    return None


def encode_diagonals(enc: Any, faces: np.ndarray, label: np.ndarray, num_vertices: int,
                     trace: np.ndarray | None = None) -> int:
    """Code ``label`` of ``faces`` into the open block ``enc``; returns the trace rows written.
    ValueError if the rule would rebuild other polygons."""
    faces, label = _checked(faces, label, int(num_vertices))
    why = label_errors(faces, label, num_vertices)
    if why is not None:
        raise ValueError(why)
    return sink.encode_walk(enc, pk.encode_diagonals, faces, label, *pk.work_arrays(faces.shape[0], num_vertices),
                            trace=trace, element="polygon_diagonals")[1]


def decode_diagonals(dec: Any, faces: np.ndarray, num_vertices: int,
                     trace: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Decode ``polygon_diagonals( )`` of ``faces`` from the open block ``dec``:
    ``(canonical labels, trace rows written)``."""
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    label = np.zeros(faces.shape[0], dtype=np.int64)
    rows = sink.decode_walk(dec, pk.decode_diagonals, faces, label,
                            *pk.work_arrays(faces.shape[0], int(num_vertices)),
                            trace=trace, element="polygon_diagonals")[1]
    return label, rows


def count_diagonals(ctx: np.ndarray, faces: np.ndarray, label: np.ndarray, num_vertices: int) -> float:
    """Bits ``polygon_diagonals( )`` of ``label`` costs from the mesh block's states ``ctx``
    (advanced in place as the encoder would)."""
    faces, label = _checked(faces, label, int(num_vertices))
    return _counted(faces, label, int(num_vertices), ctx)[0]


class DiagonalsCodec:
    """7.2.2 polygon_diagonals( ): ``label`` (T,) of the payload's decoded ``faces``, per 8.1.4.2."""

    def encode(self, enc: Any, s: Any, value: Any) -> None:
        try:
            encode_diagonals(enc, s.faces, value, s.output_vertices)
        except ValueError as e:
            raise BitstreamError(str(e), element="polygon_diagonals") from None

    def decode(self, dec: Any, s: Any) -> np.ndarray:
        return decode_diagonals(dec, s.faces, s.output_vertices)[0]

    def decode_elements(self, dec: Any, s: Any) -> tuple[np.ndarray, list[TraceLine]]:
        """The labels and one trace line per element (``famc-trace --elements``)."""
        trace = sink.new_trace(pk.MAX_TRIANGLE_ELEMENTS * int(np.shape(s.faces)[0]))
        label, rows = decode_diagonals(dec, s.faces, s.output_vertices, trace)
        return label, sink.element_lines(trace, rows, mk.ELEMENT_NAMES)

    def summary(self, value: Any) -> str:
        lab = np.asarray(value)
        return f"{lab.size} triangles in {int(np.unique(lab).size)} polygons"


DIAGONALS_CODEC = DiagonalsCodec()
