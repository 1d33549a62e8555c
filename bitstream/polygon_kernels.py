"""``polygon_diagonals( )`` of the Asset profile's MESH unit (docs/mesh.md 7.2.2, 8.1.4.2), one walk.

With polygon_diagonals_flag, ``mesh_faces( )`` codes the polygons' triangles
like any triangles — in the order and rotation the encoder likes, each
polygon's triangulation the encoder's choice — and this structure says which
triangle edges are polygon diagonals, so that the decoder rebuilds every
polygon from its triangles:

* every triangle t is a polygon of its own at first, the cycle of its three
  half-edges ``3t + j`` (corner j to corner j + 1 mod 3), starting at ``3t``;
* for each half-edge a → b of t in order j = 0, 1, 2, its *twins* are the
  half-edges b → a of earlier triangles still on a polygon's boundary, most
  recent first (among the MAX_WALK most recent corners at vertex a);
* for each twin in another polygon than t's, ``diagonal_flag`` says whether
  the edge is a diagonal: 1 joins the two polygons by splicing their cycles at
  the two half-edges, which leave the boundary, and ends the edge's twins;
* the decoded polygons are then listed in the order of their first triangles,
  each from its start half-edge around its cycle, corner = the half-edge's
  first vertex (:func:`polygon_lists`).

Encoding and counting take ``label`` (T,), the polygon each triangle belongs
to: a flag is 1 exactly when the twin's triangle has t's label.  Every sink
fills the same cycle arrays, so the encoder reads off what the decoder will
output (and checks it) with the same code.  Conventions as in
:mod:`famc.bitstream.mesh_kernels`: work arrays passed in, nothing raised.
"""
from __future__ import annotations


import numpy as np

from famc.bitstream import mesh_kernels
from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import cabac_jit, dec_status
from famc.bitstream.cabac.sink import SINK_COUNT, SINK_DECODE, SINK_ENCODE, mark, record, restart, s_decision
from famc.bitstream.mesh_kernels import CTX_DIAG, EL_DIAG, MAX_WALK

#: Rows of the work array ``half`` (NUM_HALF, 3T): the cycle links and the boundary state.
H_NEXT, H_PREV, H_LIVE = 0, 1, 2
NUM_HALF = 3
#: Rows of the work array ``poly`` (NUM_POLY, T): per triangle its polygon link (union-find,
#: the representative is the polygon's first triangle), and per representative its start
#: half-edge and its number of triangles.
P_REP, P_START, P_SIZE = 0, 1, 2
NUM_POLY = 3
#: Elements a triangle can have (a diagonal_flag per twin of each half-edge), for trace buffers.
MAX_TRIANGLE_ELEMENTS = 3 * MAX_WALK


@cabac_jit
def find(poly, t):
    """The representative (first triangle) of triangle t's polygon, halving the path."""
    while poly[P_REP, t] != t:
        poly[P_REP, t] = poly[P_REP, poly[P_REP, t]]
        t = poly[P_REP, t]
    return t


@cabac_jit
def twin(faces, half, x, b):
    """8.1.4.2: the boundary half-edge b → a of the corner x = 3u + k at vertex a (the half-edge
    of u ending at corner k), or -1 if that half-edge is not one."""
    u, k = x // 3, x % 3
    h = 3 * u + (k + 2) % 3
    if faces[u, (k + 2) % 3] == b and half[H_LIVE, h] == 1:
        return h
    return -1


@cabac_jit
def diagonal_context(poly, t, merged, u, pu):
    """8.1.4.2: ctxIdx of diagonal_flag of triangle t across the twin in triangle u (polygon pu).

    A triangle already joined to a polygon, and a twin whose polygon already has
    two or more triangles, are each mostly done (quads: always); the previous
    triangle is the likeliest partner of an encoder that codes a polygon's
    triangles together.
    """
    return CTX_DIAG + 4 * merged + 2 * (1 if poly[P_SIZE, pu] > 1 else 0) + (1 if u == t - 1 else 0)


@cabac_jit
def splice(half, poly, e, e2, pt, pu):
    """Join the polygons pt (cycle of e) and pu (cycle of e2, e2 the twin of e): e and e2 leave
    the boundary; the representative is the earlier first triangle, its start moved off them."""
    ne, ne2 = half[H_NEXT, e], half[H_NEXT, e2]
    pe, pe2 = half[H_PREV, e], half[H_PREV, e2]
    half[H_NEXT, pe2] = ne
    half[H_PREV, ne] = pe2
    half[H_NEXT, pe] = ne2
    half[H_PREV, ne2] = pe
    half[H_LIVE, e] = 0
    half[H_LIVE, e2] = 0
    r, o = (pu, pt) if pu < pt else (pt, pu)
    poly[P_REP, o] = r
    poly[P_SIZE, r] += poly[P_SIZE, o]
    s = poly[P_START, r]
    if s == e:           # e left a; so does the half-edge after its twin
        poly[P_START, r] = ne2
    elif s == e2:        # e2 left b; so does the half-edge after e
        poly[P_START, r] = ne


@cabac_jit
def walk_diagonals(mode, st, data, out, ctx, acc, trace, faces, label, head, nxt, half, poly):
    """polygon_diagonals( ) (7.2.2, 8.1.4.2) over the sink ``mode``, after mesh_faces( ).

    ``faces`` (T, 3) the decoded triangles; ``label`` (T,) each triangle's polygon:
    read when encoding and counting, written when decoding (the polygon's first
    triangle, the canonical labels: they re-encode to the same flags).  Work
    arrays ``head`` (V,), ``nxt`` (3T,), ``half`` (NUM_HALF, 3T), ``poly``
    (NUM_POLY, T), reset here; afterwards ``half`` and ``poly`` hold the polygons
    as coded (:func:`polygon_lists`).
    """
    T = faces.shape[0]
    head[:] = -1
    for t in range(T):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return
        poly[P_REP, t] = t
        poly[P_START, t] = 3 * t
        poly[P_SIZE, t] = 1
        for j in range(3):
            half[H_NEXT, 3 * t + j] = 3 * t + (j + 1) % 3
            half[H_PREV, 3 * t + j] = 3 * t + (j + 2) % 3
            half[H_LIVE, 3 * t + j] = 1
        merged = 0
        for j in range(3):
            # The twins of a -> b, most recent first: a flag for each in another polygon
            # than t's, until one joins (a duplicate triangle can hide the partner).
            x = head[faces[t, j]]
            for _ in range(MAX_WALK):
                if x < 0:
                    break
                e2 = twin(faces, half, x, faces[t, (j + 1) % 3])
                x = nxt[x]
                if e2 < 0:
                    continue
                u = e2 // 3
                pu, pt = find(poly, u), find(poly, t)
                if pu == pt:
                    continue
                c = diagonal_context(poly, t, merged, u, pu)
                value = 1 if mode != SINK_DECODE and label[u] == label[t] else 0
                cost, pos = mark(mode, st, acc, trace)
                b = s_decision(mode, st, data, out, ctx, acc, c, value)
                record(trace, acc, cost, pos, EL_DIAG, t, j, u, b, c)
                if b == 1:
                    splice(half, poly, 3 * t + j, e2, pt, pu)
                    merged = 1
                    break
        for j in range(3):     # register t's corners (most recent first), as 8.1.1's after_face
            v = faces[t, j]
            nxt[3 * t + j] = head[v]
            head[v] = 3 * t + j
    if mode == SINK_DECODE:
        for t in range(T):
            label[t] = find(poly, t)


@cabac_jit
def polygon_lists(faces, half, poly, offsets, corners):
    """8.1.4.2: the decoded polygons into ``offsets`` (T + 1,) and ``corners`` (3T,), in the
    order of their first triangles, each from its start half-edge; returns their number P
    (offsets[:P + 1] and corners[:offsets[P]] are used), -1 if a cycle does not close."""
    T = faces.shape[0]
    n = 0
    offsets[0] = 0
    for t in range(T):
        if find(poly, t) != t:
            continue
        h = poly[P_START, t]
        c = offsets[n]
        for _ in range(3 * T):
            if c >= corners.shape[0]:      # cycles that share half-edges: not made by splice
                return -1
            corners[c] = faces[h // 3, h % 3]
            c += 1
            h = half[H_NEXT, h]
            if h == poly[P_START, t]:
                break
        if h != poly[P_START, t]:
            return -1
        n += 1
        offsets[n] = c
    return n


# ---- entry points: the walk over each sink (a global-constant mode, see mesh_kernels) --------

@cabac_jit
def encode_diagonals(es, out, ctx, acc, trace, no_data, faces, label, head, nxt, half, poly):
    """:func:`walk_diagonals` encoding (the ``CabacEncoder.run`` signature)."""
    restart(acc)
    walk_diagonals(SINK_ENCODE, es, no_data, out, ctx, acc, trace, faces, label, head, nxt, half, poly)


@cabac_jit
def decode_diagonals(ds, data, ctx, acc, trace, no_out, faces, label, head, nxt, half, poly):
    """:func:`walk_diagonals` decoding (the ``CabacDecoder.run`` signature)."""
    walk_diagonals(SINK_DECODE, ds, data, no_out, ctx, acc, trace, faces, label, head, nxt, half, poly)


@cabac_jit
def count_diagonals(st, data, out, ctx, acc, trace, faces, label, head, nxt, half, poly):
    """:func:`walk_diagonals` counting: the cost from the states ``ctx``, added to acc[A_COST]."""
    walk_diagonals(SINK_COUNT, st, data, out, ctx, acc, trace, faces, label, head, nxt, half, poly)


def work_arrays(T: int, V: int) -> tuple[np.ndarray, ...]:
    """``head``, ``nxt``, ``half``, ``poly`` of :func:`walk_diagonals` (reset by it)."""
    return (np.empty(V, np.int64), np.empty(3 * T, np.int64),
            np.zeros((NUM_HALF, 3 * T), np.int64), np.zeros((NUM_POLY, T), np.int64))


# numba checks only this file's source; the engine and sinks it inlines live elsewhere, and
# CTX_DIAG / MAX_WALK are frozen into the compiled code from mesh_kernels.
jitcache.refresh_kernels(__file__, walk_diagonals, depends=(mesh_kernels.__file__,))

__all__ = ["walk_diagonals", "encode_diagonals", "decode_diagonals", "count_diagonals", "polygon_lists",
           "twin", "find", "splice", "diagonal_context", "work_arrays", "MAX_TRIANGLE_ELEMENTS",
           "H_NEXT", "H_PREV", "H_LIVE", "P_REP", "P_START", "P_SIZE"]
