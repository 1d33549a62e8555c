"""The skinning model's CABAC syntax (clause 7.3.2, 7.3.3; docs/skinning-model.md), written once.

Each bulk structure is one compiled walk over its syntax elements that asks a
bin sink (:mod:`famc.bitstream.cabac.sink`) for every bin, so the same code
decodes, encodes, counts bits and traces every element:

* :func:`walk_labels` — ``part_labels( )``: every vertex's part, in vertex
  order, predicted from the labels of its already decoded mesh neighbours
  (ranked by how many of them carry each label) and from the previous vertex's;
* :func:`walk_influences` — ``vertex_influences( )``: per vertex, which of its
  candidate parts θ(v) are used (at most ``max_influences - 1``) and their
  signed weights, predicted from the already decoded neighbours of the same part.

The derivations (:func:`rank_labels`, :func:`neighbour_context`) read only what
both sides know at that point, so the contexts cannot drift apart.  Decoding
never raises: an impossible value stops the walk with a code in ``status``
(``[code, vertex, value]``, codes ``ST_*``) that the Python side turns into a
:class:`~famc.bitstream.errors.BitstreamError`.  Every loop is bounded by V,
the mesh's edges and the candidate sets, known before the walk runs.

Trace rows (``sink.TRACE_COLS``): element ``EL_*``, vertex, candidate part
(-1 for labels), value, and the ctxIdx of the element's first bin (-1:
bypass); the later bins of ``part_label_rank`` and ``weight_delta`` use the
contexts that follow it (Table 7-3).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import cabac_jit, dec_status
from famc.bitstream.cabac.sink import (SINK_COUNT, SINK_DECODE, SINK_ENCODE, mark, record, restart,
                                       s_decision, s_fl, s_tu, s_uegk)

# -- context layout (Table 7-4 of docs/skinning-model.md) --------------------------------
#: part_label_rank: 3 classes (1, 2, >= 3 distinct neighbour labels) x bins 0, 1, >= 2.
CTX_RANK = 0
#: part_label_prev_flag: without / with decoded neighbours.
CTX_PREV = 9
#: influence_used_flag: 4 neighbour classes x (no influence used yet, one or more).
CTX_USED = 11
#: weight_delta prefix with a predicted weight (4 contexts), then without (4).
CTX_WPRED = 19
CTX_WNONE = 23
NUM_CTX = 27
#: Distinct neighbour labels that the rank can select (the rest are escapes).
MAX_RANK = 8
#: uCoff of the weight_delta UEGk binarisation, and its prefix contexts per set.
WEIGHT_UCOFF = 4
WEIGHT_CTX = 4

#: The walks' own helpers are inlined into them at numba's IR level: a call per element
#: with a dozen array arguments cost the walks 20-35 % of their time (measured against
#: the kernel pairs they replace); the per-bin engine and sinks stay cabac_jit.
_inline = njit(cache=True, _nrt=False, inline="always")

#: status codes of decoding
ST_OK = 0
ST_LABEL_RANGE = 1       #: part_label_value >= num_parts
ST_LABEL_REDUNDANT = 2   #: part_label_value that the rank or the previous-label flag codes
ST_WEIGHT_RANGE = 3      #: |influence weight| >= 2^(W+3)

#: Element ids of the trace rows, names in ELEMENT_NAMES.
EL_RANK, EL_PREV, EL_VALUE, EL_USED, EL_WEIGHT = 1, 2, 3, 4, 5
ELEMENT_NAMES = {EL_RANK: "part_label_rank", EL_PREV: "part_label_prev_flag",
                 EL_VALUE: "part_label_value", EL_USED: "influence_used_flag",
                 EL_WEIGHT: "weight_delta"}
#: Elements whose bins use several contexts from the traced one on.
MULTI_CTX_ELEMENTS = (EL_RANK, EL_WEIGHT)


@cabac_jit
def weight_k_pred(weight_bits):
    """Exp-Golomb order of weight_delta with a predicted weight: max(0, W - 5)."""
    return max(0, weight_bits - 5)


@cabac_jit
def weight_k_none(weight_bits):
    """Exp-Golomb order of weight_delta without a prediction: max(0, W - 4)."""
    return max(0, weight_bits - 4)


@_inline
def rank_labels(v, adj_ptr, adj, labels, cnt, ranked):
    """8.2.3: distinct labels of v's decoded neighbours (u < v), most frequent first.

    Ties keep the order of first appearance scanning the neighbours from the
    highest index down (the most recently decoded first).  Writes them to
    ``ranked`` and returns how many there are (all, not capped); ``cnt`` is a
    zeroed scratch array of K entries, left zeroed.
    """
    n = 0
    for i in range(adj_ptr[v + 1] - 1, adj_ptr[v] - 1, -1):
        u = adj[i]
        if u >= v:
            continue
        lab = labels[u]
        if cnt[lab] == 0:
            ranked[n] = lab
            n += 1
        cnt[lab] += 1
    for i in range(1, n):          # stable insertion sort by count, decreasing
        x = ranked[i]
        c = cnt[x]
        j = i - 1
        while j >= 0 and cnt[ranked[j]] < c:
            ranked[j + 1] = ranked[j]
            j -= 1
        ranked[j + 1] = x
    for i in range(n):
        cnt[ranked[i]] = 0
    return n


@_inline
def rank_ctx(n_all):
    """ctxIdx of bin 0 of part_label_rank: 3 · (Min(|R(v)|, 3) − 1) (Table 7-3)."""
    return CTX_RANK + 3 * (min(n_all, 3) - 1)


@_inline
def _in(values, n, x):
    for i in range(n):
        if values[i] == x:
            return i
    return -1


@_inline
def neighbour_context(v, k, own, adj_ptr, adj, labels, infl, wts):
    """8.2.4: (class, predicted weight) of candidate part k at vertex v of part ``own``.

    Over v's decoded neighbours u < v: class 0 if a neighbour of the same part
    uses k (the prediction is then the rounded mean of their weights of k,
    ``floor((2 s + n) / (2 n))``), 1 if neighbours of the same part exist but
    none uses k, 2 if none is of the same part but one is of part k, else 3.
    """
    n_same = 0
    n_use = 0
    n_k = 0
    s = 0
    for i in range(adj_ptr[v], adj_ptr[v + 1]):
        u = adj[i]
        if u >= v:
            break
        lu = labels[u]
        if lu == own:
            n_same += 1
            for c in range(1, infl.shape[1]):
                if infl[u, c] == k:
                    n_use += 1
                    s += wts[u, c]
                    break
        elif lu == k:
            n_k += 1
    if n_use > 0:
        return 0, (2 * s + n_use) // (2 * n_use)
    if n_same > 0:
        return 1, 0
    if n_k > 0:
        return 2, 0
    return 3, 0


# -- the walks ---------------------------------------------------------------------------------

# Each element is written once between sink.mark and sink.record: with ``trace`` None (a type
# of its own to numba) the walks are compiled without the trace code.

@_inline
def _flag(mode, st, data, out, ctx, acc, trace, idx, value, element, v, k):
    """One context-coded flag as an element."""
    cost, pos = mark(mode, st, acc, trace)
    b = s_decision(mode, st, data, out, ctx, acc, idx, value)
    record(trace, acc, cost, pos, element, v, k, -1, b, idx)
    return b


@_inline
def _fail(status, code, v, value):
    status[0] = code
    status[1] = v
    status[2] = value
    return code


@_inline
def _label_value(mode, st, data, out, acc, trace, v, lab, nbits, num_parts, ranked, n, prev,
                 status):
    """part_label_value of vertex v (FL, bypass): ``(ST_*, label)``.  Decoding checks it is
    neither out of range nor a label that the rank or, when coded (``prev`` >= 0), the
    previous-label flag codes: every model has exactly one coding."""
    cost, pos = mark(mode, st, acc, trace)
    lab = s_fl(mode, st, data, out, acc, lab, nbits)
    record(trace, acc, cost, pos, EL_VALUE, v, -1, -1, lab, -1)
    if mode != SINK_DECODE:
        return ST_OK, lab
    if lab >= num_parts:
        return _fail(status, ST_LABEL_RANGE, v, lab), lab
    if _in(ranked, n, lab) >= 0 or lab == prev:
        return _fail(status, ST_LABEL_REDUNDANT, v, lab), lab
    return ST_OK, lab


@_inline
def _label(mode, st, data, out, ctx, acc, trace, labels, v, n_all, ranked, nbits, num_parts,
           status):
    """The label of vertex v (7.3.2): part_label_rank, part_label_prev_flag, part_label_value.

    Decoding stores it in ``labels[v]``; returns ST_OK or the ST_* code it stopped at.
    """
    n = min(n_all, MAX_RANK)
    lab = labels[v] if mode != SINK_DECODE else 0
    if n > 0:
        r = _in(ranked, n, lab) if mode != SINK_DECODE else 0
        cost, pos = mark(mode, st, acc, trace)
        r = s_tu(mode, st, data, out, ctx, acc, n if r < 0 else r, rank_ctx(n_all), 3, n)
        record(trace, acc, cost, pos, EL_RANK, v, -1, -1, r, rank_ctx(n_all))
        if r < n:
            if mode == SINK_DECODE:
                labels[v] = ranked[r]
            return ST_OK
    prev = -1
    if v > 0 and _in(ranked, n, labels[v - 1]) < 0:
        prev = labels[v - 1]
        if _flag(mode, st, data, out, ctx, acc, trace, CTX_PREV + (1 if n > 0 else 0),
                 1 if lab == prev else 0, EL_PREV, v, -1) == 1:
            if mode == SINK_DECODE:
                labels[v] = prev
            return ST_OK
    code, lab = _label_value(mode, st, data, out, acc, trace, v, lab, nbits, num_parts, ranked,
                             n, prev, status)
    if mode == SINK_DECODE:
        labels[v] = lab
    return code


@cabac_jit
def walk_labels(mode, st, data, out, ctx, acc, trace, labels, num_parts, adj_ptr, adj, cnt,
                ranked, nbits, status):
    """part_labels( ) (7.3.2) over the sink ``mode`` (famc.bitstream.cabac.sink).

    Decoding fills ``labels`` (V,) and stops at the first engine error or ST_*
    code (in ``status``); encoding and counting read them (checked by the caller).
    ``cnt`` and ``ranked`` are scratch arrays of K entries.
    """
    for i in range(status.shape[0]):
        status[i] = 0
    if num_parts == 1:                  # nothing coded: every label is 0
        if mode == SINK_DECODE:
            for v in range(labels.shape[0]):
                labels[v] = 0
        return
    for i in range(cnt.shape[0]):
        cnt[i] = 0
    for v in range(labels.shape[0]):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return                      # corrupt data must not run on
        n_all = rank_labels(v, adj_ptr, adj, labels, cnt, ranked)
        if _label(mode, st, data, out, ctx, acc, trace, labels, v, n_all, ranked, nbits,
                  num_parts, status) != ST_OK:
            return


@_inline
def _weight(mode, st, data, out, ctx, acc, trace, delta, cls, kp, kn, v, k):
    """weight_delta of candidate k at vertex v (signed UEGk; the contexts by cls == 0)."""
    base = CTX_WPRED if cls == 0 else CTX_WNONE
    cost, pos = mark(mode, st, acc, trace)
    d = s_uegk(mode, st, data, out, ctx, acc, delta, base, WEIGHT_CTX, kp if cls == 0 else kn,
               WEIGHT_UCOFF, True)
    record(trace, acc, cost, pos, EL_WEIGHT, v, k, -1, d, base)
    return d


@_inline
def _influences(mode, st, data, out, ctx, acc, trace, v, labels, infl, wts, kp, kn, limit,
                adj_ptr, adj, cptr, cand, status):
    """The influences of vertex v (7.3.3): per candidate k of θ(v), influence_used_flag and
    weight_delta.  Decoding fills row v of ``infl`` / ``wts`` (-1 / 0 padded)."""
    own = labels[v]
    m_max = infl.shape[1] - 1
    if mode == SINK_DECODE:
        infl[v, 0] = own
        for c in range(1, m_max + 1):
            infl[v, c] = -1
            wts[v, c] = 0
    nused = 0
    for ci in range(cptr[own], cptr[own + 1]):
        if nused == m_max:
            break
        k = cand[ci]
        cls, pred = neighbour_context(v, k, own, adj_ptr, adj, labels, infl, wts)
        used = 1 if mode != SINK_DECODE and infl[v, 1 + nused] == k else 0
        if _flag(mode, st, data, out, ctx, acc, trace, CTX_USED + 2 * cls + min(nused, 1), used,
                 EL_USED, v, k) == 0:
            continue
        delta = wts[v, 1 + nused] - pred if mode != SINK_DECODE else 0
        w = pred + _weight(mode, st, data, out, ctx, acc, trace, delta, cls, kp, kn, v, k)
        if mode == SINK_DECODE:
            if w >= limit or w <= -limit:
                return _fail(status, ST_WEIGHT_RANGE, v, w)
            infl[v, 1 + nused] = k
            wts[v, 1 + nused] = w
        nused += 1
    return ST_OK


@cabac_jit
def walk_influences(mode, st, data, out, ctx, acc, trace, labels, infl, wts, weight_bits,
                    adj_ptr, adj, cptr, cand, status):
    """vertex_influences( ) (7.3.3) over the sink ``mode`` (famc.bitstream.cabac.sink).

    Decoding fills ``infl`` (V, L) and columns 1.. of ``wts`` (the own weight is
    the caller's, 8.2.5) and stops at the first engine error or ST_* code (in ``status``);
    encoding and counting read them (checked by the caller).  θ(v) is row
    ``labels[v]`` of the part graph ``(cptr, cand)``.
    """
    for i in range(status.shape[0]):
        status[i] = 0
    kp = weight_k_pred(weight_bits)
    kn = weight_k_none(weight_bits)
    limit = np.int64(1) << (weight_bits + 3)
    for v in range(labels.shape[0]):
        if mode == SINK_DECODE and dec_status(st) != 0:
            return                      # corrupt data must not run on
        if _influences(mode, st, data, out, ctx, acc, trace, v, labels, infl, wts, kp, kn, limit,
                       adj_ptr, adj, cptr, cand, status) != ST_OK:
            return


# -- entry points: the walks over each sink (famc.bitstream.cabac.sink, "running a walk") ------

@cabac_jit
def encode_labels(es, out, ctx, acc, trace, no_data, labels, num_parts, adj_ptr, adj, cnt, ranked, nbits,
                  status):
    """:func:`walk_labels` encoding."""
    restart(acc)
    walk_labels(SINK_ENCODE, es, no_data, out, ctx, acc, trace, labels, num_parts, adj_ptr, adj,
                cnt, ranked, nbits, status)


@cabac_jit
def decode_labels(ds, data, ctx, acc, trace, no_out, labels, num_parts, adj_ptr, adj, cnt, ranked, nbits,
                  status):
    """:func:`walk_labels` decoding."""
    walk_labels(SINK_DECODE, ds, data, no_out, ctx, acc, trace, labels, num_parts, adj_ptr, adj,
                cnt, ranked, nbits, status)


@cabac_jit
def count_labels(st, data, out, ctx, acc, trace, labels, num_parts, adj_ptr, adj, cnt, ranked, nbits,
                 status):
    """:func:`walk_labels` counting: the cost from the states ``ctx`` (advanced as the encoder
    would), added to ``acc[A_COST]``."""
    walk_labels(SINK_COUNT, st, data, out, ctx, acc, trace, labels, num_parts, adj_ptr, adj,
                cnt, ranked, nbits, status)


@cabac_jit
def encode_influences(es, out, ctx, acc, trace, no_data, labels, infl, wts, weight_bits, adj_ptr, adj,
                      cptr, cand, status):
    """:func:`walk_influences` encoding."""
    restart(acc)
    walk_influences(SINK_ENCODE, es, no_data, out, ctx, acc, trace, labels, infl, wts,
                    weight_bits, adj_ptr, adj, cptr, cand, status)


@cabac_jit
def decode_influences(ds, data, ctx, acc, trace, no_out, labels, infl, wts, weight_bits, adj_ptr, adj,
                      cptr, cand, status):
    """:func:`walk_influences` decoding."""
    walk_influences(SINK_DECODE, ds, data, no_out, ctx, acc, trace, labels, infl, wts,
                    weight_bits, adj_ptr, adj, cptr, cand, status)


@cabac_jit
def count_influences(st, data, out, ctx, acc, trace, labels, infl, wts, weight_bits, adj_ptr, adj,
                     cptr, cand, status):
    """:func:`walk_influences` counting (see :func:`count_labels`)."""
    walk_influences(SINK_COUNT, st, data, out, ctx, acc, trace, labels, infl, wts, weight_bits,
                    adj_ptr, adj, cptr, cand, status)


# numba checks only this file's source; the engine and the sinks it inlines live elsewhere.
jitcache.refresh_kernels(__file__, encode_labels)
