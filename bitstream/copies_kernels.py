"""``vertex_copies( )`` of the Asset profile's MESH unit (docs/copies.md 7.2.5, 8.1.5), one compiled walk.

:func:`walk_copies` is the one description of the structure: for every output
vertex v in order it codes whether v is a copy of an earlier output vertex
(``copy_flag``) and, for a copy, of which group, over a bin sink
(:mod:`famc.bitstream.cabac.sink`), so that the same code decodes, encodes,
counts bits and traces every element.

The source of a copy is coded as a position in a short list of *seam
candidates* (8.1.5): the split mesh's boundary edges form loops; walking from v
along its loop to the nearest already decoded vertex x on each side, a twin m
of x (another member of x's group) lies on the other chart's loop, and the seam
runs on there: the candidate is the vertex as many steps from m on the same
side (a seam runs the opposite way in the two charts, so "previous" maps to
"previous").  A source the list misses is coded explicitly, as a position in
the list of *open* boundary groups (not yet copied) or, failing that, of all
groups.  The loops (``prev`` / ``nxt``) and the vertex classes depend on the
faces only and are derived vectorised by :func:`famc.bitstream.copies.loop_neighbours`.

Conventions of the mesh walks (:mod:`famc.bitstream.mesh_kernels`): nothing is
allocated, nothing raises; the work arrays are reset here (``CabacEncoder.run``
reruns a walk whose output buffer overflowed).  Every decoded value is in range
by construction of its binarisation, so the only decoding errors are the
engine's (a truncated or inconsistent block), which stop the walk.  The work
per vertex is bounded by the constants below.
"""
from __future__ import annotations


from numba import njit

from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import cabac_jit, dec_status
from famc.bitstream.cabac.sink import (A_COST, A_ROWS, SINK_COUNT, SINK_DECODE, SINK_ENCODE, element_start,
                                       s_bypass, s_decision, s_tu, trace_element)
from famc.bitstream import mesh_kernels
from famc.bitstream.mesh_kernels import CTX_COPY, bit_length

#: Helpers inlined into the walk by numba (a call with a dozen array arguments per
#: element is what the other walks measured as 10-35 % of their time).
_inline = njit(cache=True, _nrt=False, inline="always")

MAX_STEPS = 8            #: loop steps walked from v on each side to a decoded vertex
MAX_TWINS = 4            #: members of that vertex's group visited (itself excluded)
MAX_COPY_CAND = 4        #: seam candidates kept (distinct groups)
MAX_ENTRIES = 2 * MAX_TWINS   #: raw candidate entries (two sides)

# ---- vertex classes (8.1.5, from the faces) -------------------------------------------------
CLASS_ISOLATED, CLASS_INTERIOR, CLASS_BOUNDARY = 0, 1, 2

# ---- contexts: absolute ctxIdx in the mesh block, range CTX_COPY .. CTX_COPY + 15 -----------
#: copy_flag, by flagCtx 0..7 (8.1.5): isolated, interior, boundary without / with one /
#: with two decoded loop sides and no candidate, candidate at distance 1, at distance >= 2,
#: candidate confirmed by a second entry.
CTX_FLAG = CTX_COPY
FLAG_ISOLATED, FLAG_INTERIOR, FLAG_OPEN_SIDES, FLAG_CAND_NEAR, FLAG_CAND_FAR, FLAG_CAND_CONFIRMED = 0, 1, 2, 5, 6, 7
#: copy_cand_idx: bin 0 with nCand = 1; bin 0 with nCand >= 2; later bins.
CTX_CAND = CTX_COPY + 8
#: copy_src_open_flag: boundary vertex v; other v.
CTX_OPEN = CTX_COPY + 11
NUM_COPY_CTX = 16        #: the range reserved in the mesh block (13..15 unused)

# ---- work rows (work[W_*, v]) ---------------------------------------------------------------
W_CODED = 0      #: coded index of a group's first member
W_HEAD = 1       #: output vertex of coded index i (the group heads in order)
W_NEXT = 2       #: next member of v's group (output order), -1 for the last
W_TAIL = 3       #: last member of the group of head h
W_SIZE = 4       #: members of the group of head h decoded so far
W_OPEN = 5       #: the open list: heads of boundary groups without a copy yet
W_OPEN_POS = 6   #: position of head h in the open list, -1 when not in it
NUM_WORK = 7

#: Element ids of the trace rows (famc.bitstream.cabac.sink.TRACE_COLS), names in ELEMENT_NAMES;
#: distinct from mesh_kernels' ids so that a block's traces never mix them up.
EL_FLAG, EL_CAND, EL_OPEN_FLAG, EL_OPEN_IDX, EL_HEAD_IDX = 21, 22, 23, 24, 25
ELEMENT_NAMES = {EL_FLAG: "copy_flag", EL_CAND: "copy_cand_idx", EL_OPEN_FLAG: "copy_src_open_flag",
                 EL_OPEN_IDX: "copy_src_open_idx", EL_HEAD_IDX: "copy_src_head_idx"}
#: Most elements a vertex can have (copy_flag, copy_cand_idx, copy_src_open_flag, an index).
MAX_VERTEX_ELEMENTS = 4


# ---- elements over the sinks, traced unless ``trace`` is None -------------------------------

@_inline
def _flag(mode, st, data, out, ctx, acc, trace, ctx_idx, value, element, v):
    """One context-coded bin as an element."""
    if trace is None:
        return s_decision(mode, st, data, out, ctx, acc, ctx_idx, value)
    cost, pos = element_start(mode, st, acc)
    b = s_decision(mode, st, data, out, ctx, acc, ctx_idx, value)
    trace_element(trace, acc, cost, pos, element, v, -1, -1, b, ctx_idx)
    return b


@_inline
def _tu(mode, st, data, out, ctx, acc, trace, value, ctx_base, n_ctx, cmax, element, v):
    """A TU element (9.5.3); traced with ctxIdx -1 (its bins use several contexts)."""
    if trace is None:
        return s_tu(mode, st, data, out, ctx, acc, value, ctx_base, n_ctx, cmax)
    cost, pos = element_start(mode, st, acc)
    got = s_tu(mode, st, data, out, ctx, acc, value, ctx_base, n_ctx, cmax)
    trace_element(trace, acc, cost, pos, element, v, -1, -1, got, -1)
    return got


@_inline
def _tb_bins(mode, st, data, out, acc, value, n):
    """TB(n) (8.1.5): truncated binary of a value in 0 .. n - 1, bypass bins, MSB first.

    k = bitLength(n) - 1, u = 2^(k+1) - n: a value below u is its k bits; any
    other value v is the k + 1 bits of v + u.  n = 1 has no bins.
    """
    k = bit_length(n) - 1
    u = (1 << (k + 1)) - n
    code = value if value < u else value + u
    extra = 0 if value < u else 1
    x = 0
    for i in range(k - 1, -1, -1):
        x = (x << 1) | s_bypass(mode, st, data, out, acc, (code >> (i + extra)) & 1)
    if x < u:
        return x
    return 2 * x + s_bypass(mode, st, data, out, acc, code & 1) - u


@_inline
def _tb(mode, st, data, out, acc, trace, value, n, element, v):
    """A TB(n) element; traced with ctxIdx -1 (bypass only)."""
    if trace is None:
        return _tb_bins(mode, st, data, out, acc, value, n)
    cost, pos = element_start(mode, st, acc)
    got = _tb_bins(mode, st, data, out, acc, value, n)
    trace_element(trace, acc, cost, pos, element, v, -1, -1, got, -1)
    return got


# ---- seam candidates (8.1.5) ----------------------------------------------------------------

@_inline
def _nearest_decoded(v, step):
    """(d, x): the first vertex x < v met walking from v along ``step``, d steps away
    (1 .. MAX_STEPS); (0, -1) when the loop ends, closes or runs longer first."""
    x = v
    for d in range(1, MAX_STEPS + 1):
        x = step[x]
        if x < 0 or x == v:
            return 0, -1
        if x < v:
            return d, x
    return 0, -1


@_inline
def _side_entries(v, step, d, x, first, work, ent, n_ent):
    """Append to ``ent`` the heads of the vertices d steps along ``step`` from x's twins.

    The twins are the members of x's group other than x, in output order, at most
    MAX_TWINS; an entry needs all d steps to exist and to end on a vertex < v.
    """
    if d == 0 or work[W_SIZE, first[x]] < 2:
        return n_ent
    m = first[x]
    visited = 0
    while m >= 0 and visited < MAX_TWINS:
        if m != x:
            visited += 1
            y = m
            for _ in range(d):
                y = step[y]
                if y < 0:
                    break
            if 0 <= y < v:
                ent[n_ent] = first[y]
                n_ent += 1
        m = work[W_NEXT, m]
    return n_ent


@_inline
def candidates(v, prev, nxt, vclass, first, work, ent, cand):
    """8.1.5: the seam candidates of v (group heads, in ``cand``) and copy_flag's context.

    Returns (nCand, flagCtx).  Entries: the nearer side's first (the previous side
    on a tie); candidates: their distinct groups, single-member groups first, at
    most MAX_COPY_CAND.
    """
    if vclass[v] != CLASS_BOUNDARY:
        return 0, (FLAG_INTERIOR if vclass[v] == CLASS_INTERIOR else FLAG_ISOLATED)
    dp, xp = _nearest_decoded(v, prev)
    dn, xn = _nearest_decoded(v, nxt)
    if dn > 0 and (dp == 0 or dn < dp):
        n_ent = _side_entries(v, nxt, dn, xn, first, work, ent, 0)
        n_first = n_ent
        n_ent = _side_entries(v, prev, dp, xp, first, work, ent, n_ent)
        d0 = dn if n_first > 0 else dp
    else:
        n_ent = _side_entries(v, prev, dp, xp, first, work, ent, 0)
        n_first = n_ent
        n_ent = _side_entries(v, nxt, dn, xn, first, work, ent, n_ent)
        d0 = dp if n_first > 0 else dn
    if n_ent == 0:
        return 0, FLAG_OPEN_SIDES + (1 if dp > 0 else 0) + (1 if dn > 0 else 0)
    # Distinct groups in entry order, those of a single member first: a group that has
    # a copy already is rarely copied again (only at a junction of three charts).
    n = 0
    for single in (True, False):
        for i in range(n_ent):
            h = ent[i]
            if (work[W_SIZE, h] == 1) != single or n >= MAX_COPY_CAND:
                continue
            dup = False
            for j in range(n):
                if cand[j] == h:
                    dup = True
                    break
            if not dup:
                cand[n] = h
                n += 1
    hits = 0
    for i in range(n_ent):
        if ent[i] == cand[0]:
            hits += 1
    if hits >= 2:
        return n, FLAG_CAND_CONFIRMED
    return n, (FLAG_CAND_NEAR if d0 == 1 else FLAG_CAND_FAR)


# ---- the walk (7.2.5, 8.1.5) ----------------------------------------------------------------

@_inline
def _source(mode, st, data, out, ctx, acc, trace, v, h, n, cand, vclass, work, n_heads, n_open):
    """The head of v's group (a copy): copy_cand_idx, else copy_src_open_flag and
    copy_src_open_idx or copy_src_head_idx.  ``h`` is the encoder's head (unused decoding)."""
    p = 0
    if mode != SINK_DECODE:
        p = n
        for i in range(n):
            if cand[i] == h:
                p = i
                break
    if n > 0:
        if n == 1:
            p = _tu(mode, st, data, out, ctx, acc, trace, p, CTX_CAND, 1, 1, EL_CAND, v)
        else:
            p = _tu(mode, st, data, out, ctx, acc, trace, p, CTX_CAND + 1, 2, n, EL_CAND, v)
        if p < n:
            return cand[p]
    is_open = 0
    if n_open > 0:       # inferred 0 when the open list is empty
        o = 1 if mode != SINK_DECODE and work[W_OPEN_POS, h] >= 0 else 0
        c = CTX_OPEN if vclass[v] == CLASS_BOUNDARY else CTX_OPEN + 1
        is_open = _flag(mode, st, data, out, ctx, acc, trace, c, o, EL_OPEN_FLAG, v)
    if is_open == 1:
        i = work[W_OPEN_POS, h] if mode != SINK_DECODE else 0
        return work[W_OPEN, _tb(mode, st, data, out, acc, trace, i, n_open, EL_OPEN_IDX, v)]
    i = n_heads - 1 - work[W_CODED, h] if mode != SINK_DECODE else 0
    return work[W_HEAD, n_heads - 1 - _tb(mode, st, data, out, acc, trace, i, n_heads, EL_HEAD_IDX, v)]


@_inline
def _register(v, h, vclass, work, n_heads, n_open):
    """8.1.5: v joins group h (a new group when h = v); returns (nHeads, nOpen) after it."""
    if h == v:
        work[W_CODED, v] = n_heads
        work[W_HEAD, n_heads] = v
        work[W_TAIL, v] = v
        work[W_SIZE, v] = 1
        if vclass[v] == CLASS_BOUNDARY:
            work[W_OPEN, n_open] = v
            work[W_OPEN_POS, v] = n_open
            n_open += 1
        return n_heads + 1, n_open
    work[W_NEXT, work[W_TAIL, h]] = v
    work[W_TAIL, h] = v
    work[W_SIZE, h] += 1
    p = work[W_OPEN_POS, h]
    if p >= 0:           # the first copy closes the group: the last entry takes its place
        n_open -= 1
        last = work[W_OPEN, n_open]
        work[W_OPEN, p] = last
        work[W_OPEN_POS, last] = p
        work[W_OPEN_POS, h] = -1
    return n_heads, n_open


@cabac_jit
def walk_copies(mode, st, data, out, ctx, acc, trace, first, prev, nxt, vclass, work, ent, cand):
    """vertex_copies( ) (7.2.5, 8.1.5) over the sink ``mode`` (famc.bitstream.cabac.sink).

    Decoding fills ``first`` (Vout,) with the head (smallest member) of every
    output vertex's group; encoding and counting read it (validated by the
    caller).  ``prev``, ``nxt``, ``vclass`` (Vout,) come from the faces; work
    arrays: ``work`` (NUM_WORK, Vout), ``ent`` (MAX_ENTRIES,), ``cand`` (MAX_COPY_CAND,).
    """
    work[W_NEXT, :] = -1
    work[W_SIZE, :] = 0
    work[W_OPEN_POS, :] = -1
    n_heads = 0
    n_open = 0
    for v in range(first.shape[0]):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return
        h = first[v] if mode != SINK_DECODE else v
        if v > 0:        # copy_flag of vertex 0 is inferred 0
            n, fctx = candidates(v, prev, nxt, vclass, first, work, ent, cand)
            if _flag(mode, st, data, out, ctx, acc, trace, CTX_FLAG + fctx, 1 if h != v else 0, EL_FLAG, v):
                h = _source(mode, st, data, out, ctx, acc, trace, v, h, n, cand, vclass, work, n_heads, n_open)
            else:
                h = v
        if mode == SINK_DECODE:
            first[v] = h
        n_heads, n_open = _register(v, h, vclass, work, n_heads, n_open)


# ---- entry points: the walk over each sink (a global-constant mode, see mesh_kernels) --------

@cabac_jit
def encode_copies(es, out, ctx, acc, trace, no_data, first, prev, nxt, vclass, work, ent, cand):
    """:func:`walk_copies` encoding (the ``CabacEncoder.run`` signature)."""
    acc[A_COST] = 0      # a rerun after a full buffer restarts the cost and the trace
    acc[A_ROWS] = 0
    walk_copies(SINK_ENCODE, es, no_data, out, ctx, acc, trace, first, prev, nxt, vclass, work, ent, cand)


@cabac_jit
def decode_copies(ds, data, ctx, acc, trace, no_out, first, prev, nxt, vclass, work, ent, cand):
    """:func:`walk_copies` decoding (the ``CabacDecoder.run`` signature)."""
    walk_copies(SINK_DECODE, ds, data, no_out, ctx, acc, trace, first, prev, nxt, vclass, work, ent, cand)


@cabac_jit
def count_copies(st, data, out, ctx, acc, trace, first, prev, nxt, vclass, work, ent, cand):
    """:func:`walk_copies` counting: the cost of ``first`` from the states ``ctx``
    (advanced as the encoder would), added to ``acc[A_COST]``."""
    walk_copies(SINK_COUNT, st, data, out, ctx, acc, trace, first, prev, nxt, vclass, work, ent, cand)


# numba checks only this file's source; the engine and sinks it inlines live elsewhere, and
# CTX_COPY is frozen into the compiled code from mesh_kernels.
jitcache.refresh_kernels(__file__, walk_copies, depends=(mesh_kernels.__file__,))

__all__ = ["walk_copies", "encode_copies", "decode_copies", "count_copies", "candidates",
           "MAX_STEPS", "MAX_TWINS", "MAX_COPY_CAND", "MAX_ENTRIES", "CLASS_ISOLATED", "CLASS_INTERIOR",
           "CLASS_BOUNDARY", "CTX_FLAG", "CTX_CAND", "CTX_OPEN", "NUM_COPY_CTX", "NUM_WORK", "ELEMENT_NAMES",
           "MAX_VERTEX_ELEMENTS", "EL_FLAG", "EL_CAND", "EL_OPEN_FLAG", "EL_OPEN_IDX", "EL_HEAD_IDX"]
