"""corner_texcoords( ) (docs/texcoords.md 7.2.6, 8.1.6), written once as a compiled walk.

:func:`walk_corner_texcoords` is the one description of the per-corner texture
coordinates of the Asset profile's mesh block: it decodes, encodes, counts and
traces through the bin sinks (:mod:`famc.bitstream.cabac.sink`), like the walks
of :mod:`famc.bitstream.mesh_kernels` whose element helpers it uses.

Polygon by polygon, first every corner's *entry* (an index into the list of N
texture coordinates): one of the entries already used at the corner's output
vertex (``tc_vertex_idx``; a UV seam is where this fails), else a new entry
(``tc_new_delta`` from lastNew + 1, so that entries numbered in first-use order
cost nothing) or an earlier one (``tc_old_delta`` from the previous corner's
entry + 1).  Then the two grid coordinates of each entry the polygon used for
the first time, predicted from entries whose values are known: across an edge
of the polygon's fan triangles with the opposite corner of the triangle on the
other side (the fan neighbour in the polygon, else a decoded triangle found
through the entries' incidence lists), the parallelogram *unfolded* with the
3D first-frame grid positions q1 in exact integer arithmetic (:func:`unfold`);
else the mean of nearby known corners of the polygon; else the last decoded
entry.  Residuals are coded like mesh_first_frame( )'s, with context sets by
prediction kind and, for the second coordinate, by the first one's length.

Conventions of mesh_kernels: no allocation, no raising; decoding stops at the
first engine error or out-of-range value, reported through ``info`` =
[TERR_*, index, decoded value, largest allowed value].
"""
from __future__ import annotations


import numpy as np

from famc.bitstream import mesh_kernels as mk
from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import cabac_jit, dec_status
from famc.bitstream.cabac.sink import (SINK_COUNT, SINK_DECODE, SINK_ENCODE, element_start, s_decision, s_tu,
                                       trace_element)
from famc.bitstream.mesh_kernels import _bypass, _flag, _report, _restart, _tu, _uegk, bit_length, inline_jit

# ---- constants of 8.1.6 -----------------------------------------------------------------------
MAX_VERTEX_ENTRIES = 4   #: entries remembered per output vertex (move-to-front)
MAX_WALK = 16            #: incident triangle corners visited per entry when looking for an opposite
GEO_BITS = 14            #: 3D difference vectors are shifted below 2^GEO_BITS before the products
FRAC = 16                #: fractional bits of the unfolding coefficients
COEF_MAX = 1 << (FRAC + 3)   #: |coefficient| bound (8.0)
MAX_TEXCOORD_BITS = 32   #: texcoord_bits (32: lossless)
NB_LEN = 8               #: contexts of tc_res_len per set (bin i uses min(i, 7))
NUM_SETS = 13            #: residual context sets
UCOFF_NEW, K_NEW = 2, 2  #: tc_new_delta: UEGk
UCOFF_OLD, K_OLD = 4, 2  #: tc_old_delta: UEGk

# ---- absolute context indices in the mesh block (Table 7-3) ---------------------------------------
CTX_VIDX = mk.CTX_TEXCOORD              #: tc_vertex_idx: bin 0 +0..+5 by (nList = 1, link state), +6, +7
CTX_NEWF = CTX_VIDX + 8                 #: tc_new_flag: +0 (nList = 0), +1 (escape)
CTX_NEWD = CTX_NEWF + 2                 #: tc_new_delta: UEGk prefix, 2 contexts
CTX_OLDD = CTX_NEWD + UCOFF_NEW         #: tc_old_delta: UEGk prefix, 4 contexts
CTX_TLEN = CTX_OLDD + UCOFF_OLD         #: tc_res_len: 13 sets of 8
CTX_TMSB = CTX_TLEN + NUM_SETS * NB_LEN  #: tc_res_msb_bit: by Min(tc_res_len, 9) - 2
CTX_TEXCOORD_END = CTX_TMSB + 8
if CTX_TEXCOORD_END > mk.CTX_MATERIAL:       # the range fixed in mesh_kernels
    raise ImportError("corner_texcoords( ) contexts overflow mesh_kernels.CTX_TEXCOORD's 128")

#: Sets: coordinate 0 of an unfolded prediction by the references' residual class 0..3,
#: coordinate 0 of a mean / last-entry prediction; coordinate 1 of an unfolded one by
#: Min(tc_res_len of coordinate 0, 4), of a mean / last-entry one.
SET_MEAN0, SET_LAST0, SET_UNFOLD1, SET_MEAN1, SET_LAST1 = 4, 5, 6, 11, 12

# ---- decoding errors (info[0]) --------------------------------------------------------------------
TERR_NONE, TERR_NEW, TERR_OLD, TERR_VALUE, TERR_UNUSED = 0, 1, 2, 3, 4

# ---- element ids of the trace rows ---------------------------------------------------------------
EL_VIDX, EL_NEWF, EL_NEWD, EL_OLDD = 41, 42, 43, 44
EL_LEN, EL_MSB, EL_LOW, EL_SIGN = 45, 46, 47, 48
ELEMENT_NAMES = {EL_VIDX: "tc_vertex_idx", EL_NEWF: "tc_new_flag", EL_NEWD: "tc_new_delta",
                 EL_OLDD: "tc_old_delta", EL_LEN: "tc_res_len", EL_MSB: "tc_res_msb_bit",
                 EL_LOW: "tc_res_low_bit", EL_SIGN: "tc_res_sign_flag"}


# ---- integer geometry (8.1.6 d) -------------------------------------------------------------------

@cabac_jit
def isqrt(n):
    """IntSqrt(n): the largest s with s * s <= n (0 for n <= 0); exact for n < 2^62."""
    if n <= 0:
        return 0
    s = np.int64(np.sqrt(np.float64(n)))
    while s * s > n:
        s -= 1
    while (s + 1) * (s + 1) <= n:
        s += 1
    return s


@cabac_jit
def unfold(q1, va, vb, vo, vx):
    """8.1.6 d: (ok, cb, co) with pred = U[a] + (cb·(U[b] − U[a]) − co·(U[o] − U[a])) / 2^FRAC.

    Triangle (x, a, b) and its neighbour (a, b, o) across edge ab, at the coded
    vertices va, vb, vo, vx of q1: x is o mirrored across ab and scaled to its own
    distance from the edge, in the plane of (a, b, o) — a parallelogram for
    x = a + b − o, exact for any triangles under a map that is affine on the
    unfolded surface.  ok = 0 (plain parallelogram) when ab or (a, b, o) is degenerate.
    """
    e0, e1, e2 = q1[vb, 0] - q1[va, 0], q1[vb, 1] - q1[va, 1], q1[vb, 2] - q1[va, 2]
    d0, d1, d2 = q1[vx, 0] - q1[va, 0], q1[vx, 1] - q1[va, 1], q1[vx, 2] - q1[va, 2]
    g0, g1, g2 = q1[vo, 0] - q1[va, 0], q1[vo, 1] - q1[va, 1], q1[vo, 2] - q1[va, 2]
    m = max(abs(e0), abs(e1), abs(e2), abs(d0), abs(d1), abs(d2), abs(g0), abs(g1), abs(g2))
    # Below 2^GEO_BITS the cross products' squared norms stay below 2^60.
    sh = max(0, bit_length(m) - GEO_BITS)
    e0, e1, e2 = e0 >> sh, e1 >> sh, e2 >> sh
    d0, d1, d2 = d0 >> sh, d1 >> sh, d2 >> sh
    g0, g1, g2 = g0 >> sh, g1 >> sh, g2 >> sh
    ee = e0 * e0 + e1 * e1 + e2 * e2
    if ee == 0:
        return 0, 0, 0
    de = d0 * e0 + d1 * e1 + d2 * e2
    ge = g0 * e0 + g1 * e1 + g2 * e2
    x0, x1, x2 = d1 * e2 - d2 * e1, d2 * e0 - d0 * e2, d0 * e1 - d1 * e0
    y0, y1, y2 = g1 * e2 - g2 * e1, g2 * e0 - g0 * e2, g0 * e1 - g1 * e0
    nd = isqrt(x0 * x0 + x1 * x1 + x2 * x2)
    ng = isqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if ng == 0:
        return 0, 0, 0
    one = np.int64(1) << FRAC
    tx = min(max((de * one) // ee, -COEF_MAX), COEF_MAX)
    to = min(max((ge * one) // ee, -COEF_MAX), COEF_MAX)
    rho = min((nd * one) // ng, COEF_MAX)
    return 1, tx + ((to * rho) >> FRAC), rho


# ---- references of a new entry (8.1.6 c) -----------------------------------------------------------

@cabac_jit
def opposite(tri, head, nxt, corner_tc, ea, eb):
    """The corner opposite edge (ea, eb) in a registered triangle: first one that runs
    eb -> ea (a consistently oriented neighbour), then one that runs ea -> eb; -1: none.
    Each pass visits at most MAX_WALK corners of ea's incidence list, most recent first."""
    for orient in range(2):
        tcn = head[ea]
        for _ in range(MAX_WALK):
            if tcn < 0:
                break
            t = tcn // 3
            i = tcn % 3
            if orient == 0:
                if corner_tc[tri[t, (i + 2) % 3]] == eb:
                    return tri[t, (i + 1) % 3]
            elif corner_tc[tri[t, (i + 1) % 3]] == eb:
                return tri[t, (i + 2) % 3]
            tcn = nxt[tcn]
    return -1


@cabac_jit
def _try_triangle(c0, d, k, m, corner_tc, known, tri, head, nxt):
    """Fan triangle m = (0, m, m + 1) for corner k in it: (a, b, o) corners, or (-1, -1, -1)."""
    if k == 0:
        ka, kb, ko = m, m + 1, -1
    elif k == m:
        ka, kb, ko = m + 1, 0, (m + 2 if m + 1 <= d - 2 else -1)
    else:
        ka, kb, ko = 0, m, (m - 1 if m >= 2 else -1)
    ca, cb = c0 + ka, c0 + kb
    if known[corner_tc[ca]] == 0 or known[corner_tc[cb]] == 0:
        return -1, -1, -1
    if ko >= 0 and known[corner_tc[c0 + ko]] != 0:
        return ca, cb, c0 + ko
    co = opposite(tri, head, nxt, corner_tc, corner_tc[ca], corner_tc[cb])
    if co < 0:
        return -1, -1, -1
    return ca, cb, co


@cabac_jit
def references(c0, d, k, corner_tc, known, tri, head, nxt):
    """8.1.6 c: the unfolding references (a, b, o) of corner k (corners), else (-1, -1, -1).

    The fan triangles holding corner k, in order: for k = 0 only the first and
    the last (the ones with a polygon edge at corner 0), which bounds the work by
    a constant per corner."""
    if k == 0:
        a, b, o = _try_triangle(c0, d, 0, 1, corner_tc, known, tri, head, nxt)
        if a < 0 and d > 3:
            a, b, o = _try_triangle(c0, d, 0, d - 2, corner_tc, known, tri, head, nxt)
        return a, b, o
    if k >= 2:
        a, b, o = _try_triangle(c0, d, k, k - 1, corner_tc, known, tri, head, nxt)
        if a >= 0:
            return a, b, o
    if k <= d - 2:
        return _try_triangle(c0, d, k, k, corner_tc, known, tri, head, nxt)
    return -1, -1, -1


@cabac_jit
def mean_prediction(c0, d, k, corner_tc, known, values, i):
    """8.1.6 e: (n, Floor((2s + n) / (2n))) over the n known corners among the polygon
    positions k − 1, k + 1, k − 2, k + 2 (cyclic; the first Min(d − 1, 4) are distinct)."""
    s = 0
    n = 0
    for j in range(min(d - 1, 4)):
        off = (j >> 1) + 1
        e = corner_tc[c0 + (k - off if j % 2 == 0 else k + off) % d]
        if known[e] != 0:
            s += values[e, i]
            n += 1
    if n == 0:
        return 0, 0
    return n, (2 * s + n) // (2 * n)


# ---- elements -------------------------------------------------------------------------------------

@inline_jit
def _residual(mode, st, data, out, ctx, acc, trace, r, base, bits, c, i):
    """tc_res_len, tc_res_msb_bit, tc_res_low_bit's, tc_res_sign_flag of residual r (7.2.6)."""
    mag = abs(r)
    n = _tu(mode, st, data, out, ctx, acc, trace, bit_length(mag), base, NB_LEN, bits, EL_LEN, c, i)
    if n == 0:
        return 0
    m = 1
    if n >= 2:
        m = 2 | _flag(mode, st, data, out, ctx, acc, trace, CTX_TMSB + min(n, 9) - 2, (mag >> (n - 2)) & 1,
                      EL_MSB, c, i)
        for b in range(n - 3, -1, -1):
            m = (m << 1) | _bypass(mode, st, data, out, acc, trace, (mag >> b) & 1, EL_LOW, c, i, n - 3 - b)
    if _bypass(mode, st, data, out, acc, trace, 1 if r < 0 else 0, EL_SIGN, c, i, -1) == 1:
        return -m
    return m


@cabac_jit
def linked(tri, head, nxt, corner_tc, e, f):
    """Whether a registered triangle holds both entries e and f (within MAX_WALK corners of e's list)."""
    tcn = head[e]
    for _ in range(MAX_WALK):
        if tcn < 0:
            return False
        t = tcn // 3
        if corner_tc[tri[t, 0]] == f or corner_tc[tri[t, 1]] == f or corner_tc[tri[t, 2]] == f:
            return True
        tcn = nxt[tcn]
    return False


@cabac_jit
def vertex_candidates(vlist, v, n, ref, tri, head, nxt, corner_tc, cand):
    """8.1.6 a: the entries used at vertex v into ``cand``, those linked to the entry ``ref``
    first, each group in move-to-front order; returns how many are linked."""
    m = 0
    for i in range(n):
        if linked(tri, head, nxt, corner_tc, vlist[v, i], ref):
            cand[m] = vlist[v, i]
            m += 1
    j = m
    for i in range(n):
        if not linked(tri, head, nxt, corner_tc, vlist[v, i], ref):
            cand[j] = vlist[v, i]
            j += 1
    return m


@cabac_jit
def _vertex_idx(mode, st, data, out, ctx, acc, trace, p, n, state, c):
    """tc_vertex_idx: TU with cMax = nList; bin 0 ctx by (nList = 1, state), bins i >= 1 by Min(i, 2)."""
    if trace is None:
        cost, pos = 0, 0
    else:
        cost, pos = element_start(mode, st, acc)
    got = s_decision(mode, st, data, out, ctx, acc, CTX_VIDX + (0 if n == 1 else 3) + state, 1 if p > 0 else 0)
    if got == 1 and n > 1:
        got = 1 + s_tu(mode, st, data, out, ctx, acc, p - 1, CTX_VIDX + 6, 2, n - 1)
    if trace is not None:
        trace_element(trace, acc, cost, pos, EL_VIDX, c, -1, -1, got, -1)
    return got


@inline_jit
def _corner_entry(mode, st, data, out, ctx, acc, trace, c, k, v, corner_tc, vlist, vcnt, alloc, newc, tri,
                  head, nxt, cand, last_new, prev_entry, n_alloc, num_tc, info):
    """Corner c's entry (7.2.6, 8.1.6 a): (entry or -1 after an error, lastNew, nAlloc)."""
    target = corner_tc[c] if mode != SINK_DECODE else -1
    n = vcnt[v]
    e = -1
    if n > 0:
        # A seam vertex's entries belong to different charts: the one sharing a triangle with
        # the previous corner's entry (in this polygon, or the previous polygon's last) is
        # likely this polygon's chart.  prevEntry >= 0 here: a vertex with entries is not first.
        m = vertex_candidates(vlist, v, n, prev_entry, tri, head, nxt, corner_tc, cand)
        state = 0 if k == 0 else (1 if m > 0 else 2)
        p = n
        if mode != SINK_DECODE:
            for i in range(n):
                if cand[i] == target:
                    p = i
                    break
        p = _vertex_idx(mode, st, data, out, ctx, acc, trace, p, n, state, c)
        if p < n:
            e = cand[p]
    if e < 0:
        if n_alloc == 0:
            new = 1              # inferred: nothing to refer to yet
        elif n_alloc == num_tc:
            new = 0              # inferred: every entry is allocated
        else:
            new = _flag(mode, st, data, out, ctx, acc, trace, CTX_NEWF + (0 if n == 0 else 1),
                        1 if mode != SINK_DECODE and alloc[target] == 0 else 0, EL_NEWF, c, -1)
        if new == 1:
            e = last_new + 1 + _uegk(mode, st, data, out, ctx, acc, trace, target - (last_new + 1), CTX_NEWD,
                                     UCOFF_NEW, K_NEW, UCOFF_NEW, True, EL_NEWD, c, -1)
            if e < 0 or e >= num_tc or alloc[e] != 0:
                _report(info, TERR_NEW, c, e, num_tc - 1)
                return -1, last_new, n_alloc
            alloc[e] = 1
            n_alloc += 1
            last_new = e
            newc[c] = 1
        else:
            e = prev_entry + 1 + _uegk(mode, st, data, out, ctx, acc, trace, target - (prev_entry + 1),
                                       CTX_OLDD, UCOFF_OLD, K_OLD, UCOFF_OLD, True, EL_OLDD, c, -1)
            if e < 0 or e >= num_tc or alloc[e] == 0:
                _report(info, TERR_OLD, c, e, num_tc - 1)
                return -1, last_new, n_alloc
    # Move-to-front list of the entries used at output vertex v.
    p = find_entry(vlist, v, n, e)
    if p == n:
        if n < MAX_VERTEX_ENTRIES:
            vcnt[v] = n + 1
            p = n
        else:
            p = n - 1
    for i in range(p, 0, -1):
        vlist[v, i] = vlist[v, i - 1]
    vlist[v, 0] = e
    if mode == SINK_DECODE:
        corner_tc[c] = e
    return e, last_new, n_alloc


@cabac_jit
def find_entry(vlist, v, n, e):
    for i in range(n):
        if vlist[v, i] == e:
            return i
    return n


@inline_jit
def _entry_value(mode, st, data, out, ctx, acc, trace, c0, d, k, corners, coded, q1, corner_tc, values,
                 known, res_abs, tri, head, nxt, last_value, bits, info):
    """The two grid coordinates of corner k's new entry (7.2.6, 8.1.6 b-f); False after an error."""
    c = c0 + k
    e = corner_tc[c]
    top = (np.int64(1) << bits) - 1
    ca, cb, co = references(c0, d, k, corner_tc, known, tri, head, nxt)
    ok, kb, ko = 0, 0, 0
    ea, eb, eo = 0, 0, 0
    base0 = 0
    if ca >= 0:
        ea, eb, eo = corner_tc[ca], corner_tc[cb], corner_tc[co]
        ok, kb, ko = unfold(q1, coded[corners[ca]], coded[corners[cb]], coded[corners[co]], coded[corners[c]])
        s = res_abs[ea, 0] + res_abs[ea, 1] + res_abs[eb, 0] + res_abs[eb, 1] + res_abs[eo, 0] + res_abs[eo, 1]
        base0 = min(bit_length(s // 6), 3)
    len0 = 0
    for i in range(2):
        if ca >= 0:
            ua = values[ea, i]
            if ok:
                pred = ua + ((kb * (values[eb, i] - ua) - ko * (values[eo, i] - ua) + (1 << (FRAC - 1))) >> FRAC)
            else:
                pred = ua + values[eb, i] - values[eo, i]
            pred = min(max(pred, 0), top)
            cset = base0 if i == 0 else SET_UNFOLD1 + min(len0, 4)
        else:
            n, pred = mean_prediction(c0, d, k, corner_tc, known, values, i)
            if n > 0:
                cset = SET_MEAN0 if i == 0 else SET_MEAN1
            else:
                pred = values[last_value, i] if last_value >= 0 else (top + 1) >> 1
                cset = SET_LAST0 if i == 0 else SET_LAST1
        r = _residual(mode, st, data, out, ctx, acc, trace, values[e, i] - pred if mode != SINK_DECODE else 0,
                      CTX_TLEN + cset * NB_LEN, bits, c, i)
        if mode == SINK_DECODE:
            if pred + r < 0 or pred + r > top:
                _report(info, TERR_VALUE, 2 * e + i, pred + r, top)
                return False
            values[e, i] = pred + r
        res_abs[e, i] = abs(r)
        len0 = bit_length(abs(r))
    known[e] = 1
    return True


@cabac_jit
def _register(c0, d, t0, corner_tc, tri, head, nxt):
    """8.1.6: the polygon's fan triangles t0 .. t0 + d - 3 join their entries' incidence lists."""
    for m in range(1, d - 1):
        t = t0 + m - 1
        tri[t, 0] = c0
        tri[t, 1] = c0 + m
        tri[t, 2] = c0 + m + 1
        for i in range(3):
            e = corner_tc[tri[t, i]]
            nxt[3 * t + i] = head[e]
            head[e] = 3 * t + i


@cabac_jit
def walk_corner_texcoords(mode, st, data, out, ctx, acc, trace, offsets, corners, coded, q1, bits, corner_tc,
                          values, vlist, vcnt, alloc, known, res_abs, tri, head, nxt, newc, cand, info):
    """corner_texcoords( ) (7.2.6, 8.1.6) over the sink ``mode``.

    Polygons ``offsets`` (P + 1,), ``corners`` (C,) output vertices, ``coded``
    (Vout,) their coded vertices, ``q1`` (V, 3) first-frame grid coordinates.
    Decoding fills ``corner_tc`` (C,) and ``values`` (N, 2); encoding and
    counting read them (checked by the caller: every entry used, values in
    0 .. 2^bits − 1).  Work arrays, reset here: vlist (Vout, 4), vcnt (Vout,),
    alloc, known (N,), res_abs (N, 2), tri (T, 3), head (N,), nxt (3T,), newc (C,), cand (4,).
    """
    vcnt[:] = 0
    alloc[:] = 0
    known[:] = 0
    res_abs[:] = 0
    head[:] = -1
    newc[:] = 0
    info[0] = TERR_NONE
    num_tc = values.shape[0]
    last_new = -1
    prev_entry = -1
    last_value = -1
    n_alloc = 0
    for p in range(offsets.shape[0] - 1):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return
        c0 = offsets[p]
        d = offsets[p + 1] - c0
        for k in range(d):
            c = c0 + k
            e, last_new, n_alloc = _corner_entry(mode, st, data, out, ctx, acc, trace, c, k, corners[c],
                                                 corner_tc, vlist, vcnt, alloc, newc, tri, head, nxt, cand,
                                                 last_new, prev_entry, n_alloc, num_tc, info)
            if e < 0:
                return
            prev_entry = e
        for k in range(d):
            if newc[c0 + k] != 0:
                if not _entry_value(mode, st, data, out, ctx, acc, trace, c0, d, k, corners, coded, q1,
                                    corner_tc, values, known, res_abs, tri, head, nxt, last_value, bits, info):
                    return
                last_value = corner_tc[c0 + k]
        _register(c0, d, c0 - 2 * p, corner_tc, tri, head, nxt)
    if n_alloc != num_tc:
        _report(info, TERR_UNUSED, n_alloc, n_alloc, num_tc)


# ---- entry points (see mesh_kernels: the sink a global constant) ----------------------------------

@cabac_jit
def encode_corner_texcoords(es, out, ctx, acc, trace, no_data, offsets, corners, coded, q1, bits, corner_tc,
                            values, vlist, vcnt, alloc, known, res_abs, tri, head, nxt, newc, cand, info):
    """:func:`walk_corner_texcoords` encoding (the ``CabacEncoder.run`` signature)."""
    _restart(acc)
    walk_corner_texcoords(SINK_ENCODE, es, no_data, out, ctx, acc, trace, offsets, corners, coded, q1, bits,
                          corner_tc, values, vlist, vcnt, alloc, known, res_abs, tri, head, nxt, newc, cand, info)


@cabac_jit
def decode_corner_texcoords(ds, data, ctx, acc, trace, no_out, offsets, corners, coded, q1, bits, corner_tc,
                            values, vlist, vcnt, alloc, known, res_abs, tri, head, nxt, newc, cand, info):
    """:func:`walk_corner_texcoords` decoding (the ``CabacDecoder.run`` signature)."""
    walk_corner_texcoords(SINK_DECODE, ds, data, no_out, ctx, acc, trace, offsets, corners, coded, q1, bits,
                          corner_tc, values, vlist, vcnt, alloc, known, res_abs, tri, head, nxt, newc, cand, info)


@cabac_jit
def count_corner_texcoords(st, data, out, ctx, acc, trace, offsets, corners, coded, q1, bits, corner_tc,
                           values, vlist, vcnt, alloc, known, res_abs, tri, head, nxt, newc, cand, info):
    """:func:`walk_corner_texcoords` counting: cost added to ``acc[A_COST]``, ``ctx`` advanced."""
    walk_corner_texcoords(SINK_COUNT, st, data, out, ctx, acc, trace, offsets, corners, coded, q1, bits,
                          corner_tc, values, vlist, vcnt, alloc, known, res_abs, tri, head, nxt, newc, cand, info)


# numba checks only this file's source; mesh_kernels' element helpers and constants and the
# engine are inlined too, so their sources are part of this module's cache stamp.
jitcache.refresh_kernels(__file__, walk_corner_texcoords, depends=(mk.__file__,))

__all__ = ["walk_corner_texcoords", "encode_corner_texcoords", "decode_corner_texcoords",
           "count_corner_texcoords", "unfold", "isqrt", "references", "opposite", "mean_prediction",
           "ELEMENT_NAMES", "MAX_VERTEX_ENTRIES", "MAX_WALK", "MAX_TEXCOORD_BITS", "FRAC", "GEO_BITS",
           "COEF_MAX", "NB_LEN", "NUM_SETS", "CTX_VIDX", "CTX_NEWF", "CTX_NEWD", "CTX_OLDD", "CTX_TLEN",
           "CTX_TMSB", "CTX_TEXCOORD_END", "TERR_NONE", "TERR_NEW", "TERR_OLD", "TERR_VALUE", "TERR_UNUSED"]
