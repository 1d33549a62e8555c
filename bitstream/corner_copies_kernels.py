"""The welded form of a seamed mesh (``welded_faces_flag`` 1, docs/copies.md 7.2.5.1, 7.2.8, 8.1.8):
two compiled walks over the CABAC bin sinks (decode, encode, count, trace).

With ``welded_faces_flag`` 1 the MESH block codes the groups of copies first,
*without* the faces (:func:`walk_welded_copies`: for each output vertex, in
order, whether it is a copy and of which group — cheap when it is the group
of the previous output vertex or of the latest head, as an exporter that
numbers its split vertices vertex by vertex leaves them), then
``mesh_faces( )`` over the V welded vertices, then :func:`walk_corner_copies`:
for each corner of the welded triangles whose group has k > 1 members, which
member the output triangle uses (a context-coded "the predicted member" flag,
else the member's rank among the other k − 1, TB bypass).

Conventions of the mesh walks (:mod:`famc.bitstream.mesh_kernels`): nothing is
allocated, nothing raises; the work arrays are reset here.  Every decoded
value is in range by construction of its binarisation (TU with cMax, TB(n)),
so the only decoding errors are the engine's.  The work per corner is bounded
(MAX_EDGE_WALK incident corners per lookup).
"""
from __future__ import annotations

from numba import njit

from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import cabac_jit, dec_status
from famc.bitstream.cabac.sink import (A_COST, A_ROWS, SINK_COUNT, SINK_DECODE, SINK_ENCODE, element_start,
                                       trace_element)
from famc.bitstream import copies_kernels, mesh_kernels
from famc.bitstream.copies_kernels import _flag, _tb, _tb_bins, _tu
from famc.bitstream.mesh_kernels import CTX_WELD
from famc.bitstream.mesh_kernels import _flag as _face_flag    # one context-coded bin as element[f][j]

_inline = njit(cache=True, _nrt=False, inline="always")

# ---- contexts: absolute ctxIdx in the mesh block, range CTX_WELD .. CTX_WELD + 15 ------------
#: copy_flag of the welded form, by wFlagCtx = 2·(v − 1 is a copy) + (the latest head has a copy).
CTX_WFLAG = CTX_WELD
#: copy_near_idx: bin 0 with nNear = 1; bins 0 and 1 with nNear = 2.
CTX_NEAR = CTX_WELD + 4
#: corner_copy_pred_flag, by 2·rule + (k > 2) (rule 0: last used, 1: beside a known corner's
#: member, 2: across an edge to an unknown corner).
CTX_PRED = CTX_WELD + 8
NUM_WELD_CTX = 16        #: the range reserved in the mesh block (7 and 14..15 unused)

MAX_EDGE_WALK = 16       #: earlier corners of a welded vertex searched for a shared edge

#: Element ids of the trace rows (distinct from the other mesh walks').
EL_WFLAG, EL_NEAR, EL_WHEAD, EL_PRED, EL_RANK = 31, 32, 33, 34, 35
ELEMENT_NAMES = {EL_WFLAG: "copy_flag", EL_NEAR: "copy_near_idx", EL_WHEAD: "copy_src_head_idx",
                 EL_PRED: "corner_copy_pred_flag", EL_RANK: "corner_copy_rank"}
MAX_VERTEX_ELEMENTS = 3  #: copy_flag, copy_near_idx, copy_src_head_idx
MAX_CORNER_ELEMENTS = 2  #: corner_copy_pred_flag, corner_copy_rank


@_inline
def _corner_tb(mode, st, data, out, acc, trace, value, n, element, f, j):
    """A TB(n) element ``element[f][j]`` (bypass only)."""
    if trace is None:
        return _tb_bins(mode, st, data, out, acc, value, n)
    cost, pos = element_start(mode, st, acc)
    got = _tb_bins(mode, st, data, out, acc, value, n)
    trace_element(trace, acc, cost, pos, element, f, j, -1, got, -1)
    return got


# ---- vertex_copies( ) of the welded form (7.2.5.1) -------------------------------------------

@cabac_jit
def walk_welded_copies(mode, st, data, out, ctx, acc, trace, first, work):
    """vertex_copies( ) with welded_faces_flag 1 (7.2.5.1) over the sink ``mode``.

    Decoding fills ``first`` (Vout,); encoding and counting read it (validated by
    the caller).  ``work`` (3, Vout): coded index of a head, heads in order, group sizes.
    """
    work[2, :] = 0
    n_heads = 0
    for v in range(first.shape[0]):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return
        h = first[v] if mode != SINK_DECODE else v
        if v > 0:
            near = first[v - 1]               # the group of the previous output vertex
            latest = work[1, n_heads - 1]     # the latest head
            fctx = (2 if near != v - 1 else 0) + (1 if work[2, latest] > 1 else 0)
            if _flag(mode, st, data, out, ctx, acc, trace, CTX_WFLAG + fctx, 1 if h != v else 0, EL_WFLAG, v):
                n = 1 if latest == near else 2
                p = n
                if mode != SINK_DECODE:
                    p = 0 if h == near else (1 if n == 2 and h == latest else n)
                if n == 1:
                    p = _tu(mode, st, data, out, ctx, acc, trace, p, CTX_NEAR, 1, 1, EL_NEAR, v)
                else:
                    p = _tu(mode, st, data, out, ctx, acc, trace, p, CTX_NEAR + 1, 2, 2, EL_NEAR, v)
                if p == 0:
                    h = near
                elif p < n:
                    h = latest
                else:
                    i = n_heads - 1 - work[0, h] if mode != SINK_DECODE else 0
                    h = work[1, n_heads - 1 - _tb(mode, st, data, out, acc, trace, i, n_heads, EL_WHEAD, v)]
            else:
                h = v
        if mode == SINK_DECODE:
            first[v] = h
        if h == v:
            work[0, v] = n_heads
            work[1, n_heads] = v
            n_heads += 1
        work[2, h] += 1


# ---- corner_copies( ) (7.2.8, 8.1.8) --------------------------------------------------------

@_inline
def _edge_member(g, gi, welded, faces, vhead, cnxt):
    """(member of g, member of gi) in the newest earlier triangle with corners on both welded
    vertices g and gi (at most MAX_EDGE_WALK earlier corners of g searched), else (-1, -1)."""
    c = vhead[g]
    for _ in range(MAX_EDGE_WALK):
        if c < 0:
            break
        t = c // 3
        for jj in range(3):
            if jj != c - 3 * t and welded[t, jj] == gi:
                return faces[t, c - 3 * t], faces[t, jj]
        c = cnxt[c]
    return -1, -1


@_inline
def _known(f, i, j, welded, fan, ptr):
    """Whether corner i of triangle f is known when corner j is coded: coded before it, a
    single-member group, or a fan's inferred corner (8.1.8)."""
    gi = welded[f, i]
    return i < j or ptr[gi + 1] - ptr[gi] == 1 or (fan[f] != 0 and i < 2)


@_inline
def predicted_member(f, j, welded, faces, fan, vhead, cnxt, last, mem, ptr):
    """8.1.8: (the predicted member of corner j of triangle f, rule)."""
    g = welded[f, j]
    for i in range(3):                    # a known corner: the same member of its group beside g
        gi = welded[f, i]
        if i != j and gi != g and _known(f, i, j, welded, fan, ptr):
            m, other = _edge_member(g, gi, welded, faces, vhead, cnxt)
            if m >= 0 and other == faces[f, i]:
                return m, 1
    for i in range(3):                    # an unknown corner: the edge's latest use
        gi = welded[f, i]
        if i != j and gi != g and not _known(f, i, j, welded, fan, ptr):
            m, _ = _edge_member(g, gi, welded, faces, vhead, cnxt)
            if m >= 0:
                return m, 2
    if last[g] >= 0:
        return last[g], 0
    return mem[ptr[g]], 0


@cabac_jit
def walk_corner_copies(mode, st, data, out, ctx, acc, trace, welded, faces, fan, mem, ptr, rank,
                       vhead, cnxt, last):
    """corner_copies( ) (7.2.8, 8.1.8) over the sink ``mode``.

    ``welded`` (T, 3) the decoded welded triangles, ``fan`` (T,) 1 where triangle f
    continues a fan (its corners 0 and 1 inferred); ``mem`` (Vout,) the output
    vertices grouped by welded vertex (``ptr`` (V + 1,) each group's start, members in
    output order), ``rank`` (Vout,) each output vertex's position in its group.
    Decoding fills ``faces`` (T, 3) with the output triangles; encoding and
    counting read them (validated by the caller).  Work: ``vhead`` (V,), ``cnxt`` (3T,), ``last`` (V,).
    """
    vhead[:] = -1
    last[:] = -1
    for f in range(welded.shape[0]):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return
        for j in range(3):                    # the corners known without bins first
            g = welded[f, j]
            if mode == SINK_DECODE:
                if fan[f] != 0 and j < 2:     # the fan's inferred corners (8.1.4.1)
                    faces[f, j] = faces[f - 1, 0] if j == 0 else faces[f - 1, 2]
                elif ptr[g + 1] - ptr[g] == 1:
                    faces[f, j] = mem[ptr[g]]
        for j in range(3):
            g = welded[f, j]
            k = ptr[g + 1] - ptr[g]
            if k == 1 or (fan[f] != 0 and j < 2):
                continue
            pred, rule = predicted_member(f, j, welded, faces, fan, vhead, cnxt, last, mem, ptr)
            c = CTX_PRED + 2 * rule + (1 if k > 2 else 0)
            m = faces[f, j] if mode != SINK_DECODE else pred
            if _face_flag(mode, st, data, out, ctx, acc, trace, c, 1 if m == pred else 0, EL_PRED, f, j):
                m = pred
            else:
                pr = rank[pred]
                x = 0
                if mode != SINK_DECODE:
                    x = rank[m] if rank[m] < pr else rank[m] - 1
                x = _corner_tb(mode, st, data, out, acc, trace, x, k - 1, EL_RANK, f, j)
                m = mem[ptr[g] + (x if x < pr else x + 1)]
            if mode == SINK_DECODE:
                faces[f, j] = m
        for j in range(3):                    # later triangles see this one
            g = welded[f, j]
            cnxt[3 * f + j] = vhead[g]
            vhead[g] = 3 * f + j
            last[g] = faces[f, j]


# ---- entry points (the CabacEncoder.run / CabacDecoder.run / counting signatures) -----------

@cabac_jit
def encode_welded_copies(es, out, ctx, acc, trace, no_data, first, work):
    acc[A_COST] = 0      # a rerun after a full buffer restarts the cost and the trace
    acc[A_ROWS] = 0
    walk_welded_copies(SINK_ENCODE, es, no_data, out, ctx, acc, trace, first, work)


@cabac_jit
def decode_welded_copies(ds, data, ctx, acc, trace, no_out, first, work):
    walk_welded_copies(SINK_DECODE, ds, data, no_out, ctx, acc, trace, first, work)


@cabac_jit
def count_welded_copies(st, data, out, ctx, acc, trace, first, work):
    walk_welded_copies(SINK_COUNT, st, data, out, ctx, acc, trace, first, work)


@cabac_jit
def encode_corner_copies(es, out, ctx, acc, trace, no_data, welded, faces, fan, mem, ptr, rank,
                         vhead, cnxt, last):
    acc[A_COST] = 0
    acc[A_ROWS] = 0
    walk_corner_copies(SINK_ENCODE, es, no_data, out, ctx, acc, trace, welded, faces, fan, mem, ptr, rank,
                       vhead, cnxt, last)


@cabac_jit
def decode_corner_copies(ds, data, ctx, acc, trace, no_out, welded, faces, fan, mem, ptr, rank,
                         vhead, cnxt, last):
    walk_corner_copies(SINK_DECODE, ds, data, no_out, ctx, acc, trace, welded, faces, fan, mem, ptr, rank,
                       vhead, cnxt, last)


@cabac_jit
def count_corner_copies(st, data, out, ctx, acc, trace, welded, faces, fan, mem, ptr, rank,
                        vhead, cnxt, last):
    walk_corner_copies(SINK_COUNT, st, data, out, ctx, acc, trace, welded, faces, fan, mem, ptr, rank,
                       vhead, cnxt, last)


# numba checks only this file's source; what it inlines lives in the modules below.
jitcache.refresh_kernels(__file__, walk_corner_copies,
                         depends=(mesh_kernels.__file__, copies_kernels.__file__))

__all__ = ["walk_welded_copies", "walk_corner_copies", "predicted_member", "encode_welded_copies",
           "decode_welded_copies", "count_welded_copies", "encode_corner_copies", "decode_corner_copies",
           "count_corner_copies", "CTX_WFLAG", "CTX_NEAR", "CTX_PRED", "NUM_WELD_CTX", "MAX_EDGE_WALK",
           "ELEMENT_NAMES", "MAX_VERTEX_ELEMENTS", "MAX_CORNER_ELEMENTS"]
