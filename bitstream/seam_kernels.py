"""``seam_edges( )`` of the welded form (``seam_edges_flag`` 1, docs/copies.md 7.2.9, 8.1.9): one
compiled walk over the CABAC bin sinks (decode, encode, count, trace).

With ``seam_edges_flag`` the MESH block codes the seams once, after ``mesh_faces( )``
over the V welded vertices: a ``seam_flag`` for every interior edge of the welded
triangles (its two triangles lie on different copies of one of its ends: a chart
border), in triangle order.  The corners of a welded vertex joined across its
non-seam edges are its *wedges*; a vertex of two or more wedges then says which
member of its group each wedge is (``wedge_members_flag``: one member per wedge;
``wedge_swap_flag`` / ``wedge_member_idx``: which; else the members counted and
listed).  A group's members follow their head in output order, heads in welded
order, so the grouping and the output triangles are implied.

Conventions of the mesh walks (:mod:`famc.bitstream.mesh_kernels`): nothing is
allocated, nothing raises; the work arrays are reset here.  Every decoded value is
in range by construction of its binarisation (one bin, TB(n)), so the only decoding
errors are the engine's.  The twins, the interior degrees and the border vertices
depend on the welded triangles only (:func:`famc.bitstream.seams.edge_tables`).
"""
from __future__ import annotations

from numba import njit

from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import cabac_jit, dec_status
from famc.bitstream.cabac.sink import A_COST, A_ROWS, SINK_COUNT, SINK_DECODE, SINK_ENCODE
from famc.bitstream import copies_kernels, corner_copies_kernels, mesh_kernels
from famc.bitstream.copies_kernels import _flag as _vertex_flag, _tb as _vertex_tb
from famc.bitstream.corner_copies_kernels import _corner_tb
from famc.bitstream.mesh_kernels import CTX_SEAM
from famc.bitstream.mesh_kernels import _flag as _edge_flag

_inline = njit(cache=True, _nrt=False, inline="always")

# ---- contexts: absolute ctxIdx in the mesh block, range CTX_SEAM .. CTX_SEAM + 39 -----------
#: seam_flag, by the pair of its ends' states lo <= hi (8.1.9): hi·(hi + 1)/2 + lo, 36 contexts.
CTX_SEAM_FLAG = CTX_SEAM
NUM_END_STATES = 8
#: wedge_members_flag, coded for 2 .. MAX_ONE_EACH wedges (inferred 0 above: the choice among
#: the members left, wedge_member_idx, is quadratic in the wedges).
CTX_MEMBERS = CTX_SEAM + 36
MAX_ONE_EACH = 64
#: wedge_swap_flag, by swapCtx 0..2 (8.1.9).
CTX_SWAP = CTX_SEAM + 37
NUM_SEAM_CTX = 40

#: Element ids of the trace rows (distinct from the other mesh walks').
EL_SEAM, EL_MEMBERS, EL_SWAP, EL_MEMBER_IDX, EL_NUM_MEMBERS, EL_MEMBER = 61, 62, 63, 64, 65, 66
ELEMENT_NAMES = {EL_SEAM: "seam_flag", EL_MEMBERS: "wedge_members_flag", EL_SWAP: "wedge_swap_flag",
                 EL_MEMBER_IDX: "wedge_member_idx", EL_NUM_MEMBERS: "wedge_num_members_minus1",
                 EL_MEMBER: "wedge_member"}

#: info[0] after an encoding or counting walk: a welded vertex whose members the form cannot
#: code (its number in info[1]): one wedge and several members, or at least as many members
#: as wedges without one member per wedge.
SERR_NONE, SERR_MEMBERS = 0, 1

# Rows of the vertex work array ``vwork`` (NUM_VWORK, V + 1) and the corner work array
# ``cwork`` (NUM_CWORK, 3T).
VW_SEAMS, VW_KNOWN, VW_WPTR, VW_OFF = 0, 1, 2, 3
NUM_VWORK = 4
CW_PARENT, CW_LIST, CW_MEMBER, CW_REM = 0, 1, 2, 3
NUM_CWORK = 4


@_inline
def _find(cwork, c):
    """The wedge (its first corner) of corner c, halving the path."""
    while cwork[CW_PARENT, c] != c:
        cwork[CW_PARENT, c] = cwork[CW_PARENT, cwork[CW_PARENT, c]]
        c = cwork[CW_PARENT, c]
    return c


@_inline
def _join(cwork, c1, c2):
    """One wedge of corners c1 and c2, represented by its earliest corner."""
    r1, r2 = _find(cwork, c1), _find(cwork, c2)
    if r1 < r2:
        cwork[CW_PARENT, r2] = r1
    elif r2 < r1:
        cwork[CW_PARENT, r1] = r2


@_inline
def end_state(x, vwork, degree, border):
    """8.1.9: the state of an edge's end x: 0 / 1 no seam at x yet and this edge not / x's last
    interior edge, 2 / 3 one seam and idem, 4 two or more; a border vertex 5 + min(seams, 2)."""
    s = min(vwork[VW_SEAMS, x], 2)
    if border[x] != 0:
        return 5 + s
    if s == 2:
        return 4
    return 2 * s + (1 if vwork[VW_KNOWN, x] + 1 == degree[x] else 0)


@_inline
def _swap_context(welded, cwork, vwork, g, c0):
    """8.1.9: swapCtx of vertex g whose first wedge starts at corner c0: 1 + whether the first
    corner of c0's triangle on an earlier vertex of two or more wedges takes a copy, else 0."""
    f = c0 // 3
    for i in range(3):
        x = welded[f, i]
        if x < g and vwork[VW_WPTR, x + 1] - vwork[VW_WPTR, x] >= 2:
            return 1 + (1 if cwork[CW_MEMBER, _find(cwork, 3 * f + i)] != 0 else 0)
    return 0


@_inline
def _seam_flags(mode, st, data, out, ctx, acc, trace, welded, twin, degree, border, faces, vwork, cwork):
    """The seam_flag of every interior edge, at its first half-edge; non-seam edges join wedges."""
    T = welded.shape[0]
    for f in range(T):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return
        for j in range(3):
            t = twin[3 * f + j]
            if t < 0 or t // 3 <= f:
                continue
            u, k = t // 3, t % 3
            a, b = welded[f, j], welded[f, (j + 1) % 3]
            value = 0
            if mode != SINK_DECODE and (faces[f, j] != faces[u, (k + 1) % 3]
                                        or faces[f, (j + 1) % 3] != faces[u, k]):
                value = 1
            ea, eb = end_state(a, vwork, degree, border), end_state(b, vwork, degree, border)
            lo, hi = min(ea, eb), max(ea, eb)
            s = _edge_flag(mode, st, data, out, ctx, acc, trace, CTX_SEAM_FLAG + hi * (hi + 1) // 2 + lo,
                           value, EL_SEAM, f, j)
            vwork[VW_SEAMS, a] += s
            vwork[VW_SEAMS, b] += s
            vwork[VW_KNOWN, a] += 1
            vwork[VW_KNOWN, b] += 1
            if s == 0:       # the half-edge t runs b -> a: its corner at a is (u, k + 1)
                _join(cwork, 3 * f + j, 3 * u + (k + 1) % 3)
                _join(cwork, 3 * f + (j + 1) % 3, 3 * u + k)


@_inline
def _list_wedges(welded, vwork, cwork, V):
    """Each vertex's wedges in order of their first corner: cwork[CW_LIST, wptr[g] ..]."""
    T = welded.shape[0]
    for g in range(V + 1):
        vwork[VW_WPTR, g] = 0
    for c in range(3 * T):
        if _find(cwork, c) == c:
            vwork[VW_WPTR, welded[c // 3, c % 3] + 1] += 1
    for g in range(V):
        vwork[VW_WPTR, g + 1] += vwork[VW_WPTR, g]
        vwork[VW_KNOWN, g] = vwork[VW_WPTR, g]          # the fill cursor from here on
    for c in range(3 * T):
        if cwork[CW_PARENT, c] == c:
            g = welded[c // 3, c % 3]
            cwork[CW_LIST, vwork[VW_KNOWN, g]] = c
            vwork[VW_KNOWN, g] += 1


@_inline
def _members(mode, st, data, out, ctx, acc, trace, welded, faces, member, kin, count, vwork, cwork, info, V):
    """Per welded vertex, its member count ``count[g]`` and every wedge's member (8.1.9)."""
    for g in range(V):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return
        p, w = vwork[VW_WPTR, g], vwork[VW_WPTR, g + 1] - vwork[VW_WPTR, g]
        if w <= 1:
            count[g] = 1
            if w == 1:
                cwork[CW_MEMBER, cwork[CW_LIST, p]] = 0
            if mode != SINK_DECODE and kin[g] != 1 and info[0] == SERR_NONE:
                info[0], info[1] = SERR_MEMBERS, g
            continue
        one_each = 1 if w <= MAX_ONE_EACH else 0
        if mode != SINK_DECODE and one_each == 1:
            # One member per wedge: as many members as wedges, none taken twice.
            for i in range(w):
                cwork[CW_REM, i] = 0
            if kin[g] != w:
                one_each = 0
            for i in range(w):
                c = cwork[CW_LIST, p + i]
                m = member[faces[c // 3, c % 3]]
                if m >= w or cwork[CW_REM, m] != 0:
                    one_each = 0
                else:
                    cwork[CW_REM, m] = 1
        if mode != SINK_DECODE and one_each == 0 and kin[g] >= w and info[0] == SERR_NONE:
            info[0], info[1] = SERR_MEMBERS, g
        if w <= MAX_ONE_EACH:
            one_each = _vertex_flag(mode, st, data, out, ctx, acc, trace, CTX_MEMBERS, one_each, EL_MEMBERS, g)
        if one_each == 1:
            count[g] = w
            c0, c1 = cwork[CW_LIST, p], cwork[CW_LIST, p + 1]
            if w == 2:
                m0 = member[faces[c0 // 3, c0 % 3]] if mode != SINK_DECODE else 0
                sw = _vertex_flag(mode, st, data, out, ctx, acc, trace,
                                  CTX_SWAP + _swap_context(welded, cwork, vwork, g, c0), 1 if m0 != 0 else 0,
                                  EL_SWAP, g)
                cwork[CW_MEMBER, c0] = sw
                cwork[CW_MEMBER, c1] = 1 - sw
                continue
            for i in range(w):               # the members not taken yet, increasing
                cwork[CW_REM, i] = i
            n = w
            for i in range(w - 1):
                c = cwork[CW_LIST, p + i]
                idx = 0
                if mode != SINK_DECODE:
                    m = member[faces[c // 3, c % 3]]
                    while cwork[CW_REM, idx] != m:
                        idx += 1
                idx = _corner_tb(mode, st, data, out, acc, trace, idx, n, EL_MEMBER_IDX, g, i)
                cwork[CW_MEMBER, c] = cwork[CW_REM, idx]
                for x in range(idx, n - 1):
                    cwork[CW_REM, x] = cwork[CW_REM, x + 1]
                n -= 1
            cwork[CW_MEMBER, cwork[CW_LIST, p + w - 1]] = cwork[CW_REM, 0]
        else:
            k = min(max(kin[g], 1), w - 1) if mode != SINK_DECODE else 1
            count[g] = 1 + _vertex_tb(mode, st, data, out, acc, trace, k - 1, w - 1, EL_NUM_MEMBERS, g)
            for i in range(w):
                c = cwork[CW_LIST, p + i]
                m = min(member[faces[c // 3, c % 3]], count[g] - 1) if mode != SINK_DECODE else 0
                cwork[CW_MEMBER, c] = _corner_tb(mode, st, data, out, acc, trace, m, count[g], EL_MEMBER, g, i)


@cabac_jit
def walk_seams(mode, st, data, out, ctx, acc, trace, welded, twin, degree, border, faces, member, kin,
               count, rebuilt, vwork, cwork, info):
    """seam_edges( ) (7.2.9, 8.1.9) over the sink ``mode`` (famc.bitstream.cabac.sink).

    ``welded`` (T, 3) the welded triangles, ``twin`` (3T,), ``degree`` and ``border`` (V,) their
    edge tables.  Encoding and counting read ``faces`` (T, 3), the output triangles, ``member``
    (Vout,) each output vertex's position in its group and ``kin`` (V,) each group's size.
    Every mode writes ``count`` (V,) the members decoded per welded vertex and ``rebuilt``
    (T, 3) the output triangles they give (8.1.9); work arrays ``vwork`` (NUM_VWORK, V + 1),
    ``cwork`` (NUM_CWORK, 3T), ``info`` (2,).
    """
    T, V = welded.shape[0], degree.shape[0]
    info[0], info[1] = SERR_NONE, 0
    for g in range(V + 1):
        vwork[VW_SEAMS, g] = 0
        vwork[VW_KNOWN, g] = 0
    for c in range(3 * T):
        cwork[CW_PARENT, c] = c
        cwork[CW_MEMBER, c] = 0
    _seam_flags(mode, st, data, out, ctx, acc, trace, welded, twin, degree, border, faces, vwork, cwork)
    if mode == SINK_DECODE and dec_status(st) != 0:
        return
    _list_wedges(welded, vwork, cwork, V)
    _members(mode, st, data, out, ctx, acc, trace, welded, faces, member, kin, count, vwork, cwork, info, V)
    if mode == SINK_DECODE and dec_status(st) != 0:
        return
    vwork[VW_OFF, 0] = 0
    for g in range(V):
        vwork[VW_OFF, g + 1] = vwork[VW_OFF, g] + count[g]
    for c in range(3 * T):
        f, j = c // 3, c % 3
        rebuilt[f, j] = vwork[VW_OFF, welded[f, j]] + cwork[CW_MEMBER, _find(cwork, c)]


# ---- entry points: the walk over each sink (a global-constant mode, see mesh_kernels) --------

@cabac_jit
def encode_seams(es, out, ctx, acc, trace, no_data, welded, twin, degree, border, faces, member, kin,
                 count, rebuilt, vwork, cwork, info):
    acc[A_COST] = 0      # a rerun after a full buffer restarts the cost and the trace
    acc[A_ROWS] = 0
    walk_seams(SINK_ENCODE, es, no_data, out, ctx, acc, trace, welded, twin, degree, border, faces, member, kin,
               count, rebuilt, vwork, cwork, info)


@cabac_jit
def decode_seams(ds, data, ctx, acc, trace, no_out, welded, twin, degree, border, faces, member, kin,
                 count, rebuilt, vwork, cwork, info):
    walk_seams(SINK_DECODE, ds, data, no_out, ctx, acc, trace, welded, twin, degree, border, faces, member, kin,
               count, rebuilt, vwork, cwork, info)


@cabac_jit
def count_seams(st, data, out, ctx, acc, trace, welded, twin, degree, border, faces, member, kin,
                count, rebuilt, vwork, cwork, info):
    walk_seams(SINK_COUNT, st, data, out, ctx, acc, trace, welded, twin, degree, border, faces, member, kin,
               count, rebuilt, vwork, cwork, info)


# numba checks only this file's source; what it inlines lives in the modules below.
jitcache.refresh_kernels(__file__, walk_seams,
                         depends=(mesh_kernels.__file__, copies_kernels.__file__, corner_copies_kernels.__file__))

__all__ = ["walk_seams", "encode_seams", "decode_seams", "count_seams", "end_state", "CTX_SEAM_FLAG",
           "CTX_MEMBERS", "MAX_ONE_EACH", "CTX_SWAP", "NUM_SEAM_CTX", "NUM_END_STATES", "ELEMENT_NAMES", "SERR_NONE",
           "SERR_MEMBERS", "NUM_VWORK", "NUM_CWORK"]
