"""Compiled CABAC kernels of the skinning model (clause 7.3.2, 7.3.3; docs/skinning-model.md).

Two pairs of kernels, run by :class:`~famc.bitstream.cabac.coder.CabacEncoder` /
:class:`~famc.bitstream.cabac.coder.CabacDecoder` ``.run``:

* ``part_labels``: every vertex's part, in vertex order, predicted from the
  labels of its already decoded mesh neighbours (ranked by how many of them
  carry each label) and from the previous vertex's label;
* ``vertex_influences``: per vertex, which of its candidate parts θ(v) are used
  (at most ``max_influences - 1``) and their signed weights, predicted from the
  weights of the already decoded neighbours of the same part.

Encoder and decoder share the derivations (:func:`rank_labels`,
:func:`neighbour_context`), so the contexts cannot drift apart.  Decoders
never raise: an impossible value stops the kernel with a code in ``status``
(``[code, vertex, value]``, codes ``ST_*``) that the Python wrapper turns into
a :class:`~famc.bitstream.errors.BitstreamError`.  Every loop is bounded by V,
the mesh's edges and the candidate sets, known before the kernel runs.
"""
from __future__ import annotations


import numpy as np

from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.binarization import (dec_fl, dec_tu, dec_uegk, enc_fl, enc_tu,
                                               enc_uegk)
from famc.bitstream.cabac.engine import cabac_jit, dec_decision, dec_status, enc_decision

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
#: uCoff of the weight_delta UEGk binarisation.
WEIGHT_UCOFF = 4

#: status codes of the decoders
ST_OK = 0
ST_LABEL_RANGE = 1       #: part_label_value >= num_parts
ST_LABEL_REDUNDANT = 2   #: part_label_value that the rank or the previous-label flag codes
ST_WEIGHT_RANGE = 3      #: |influence weight| >= 2^(W+3)


@cabac_jit
def weight_k_pred(weight_bits):
    """Exp-Golomb order of weight_delta with a predicted weight: max(0, W - 5)."""
    return max(0, weight_bits - 5)


@cabac_jit
def weight_k_none(weight_bits):
    """Exp-Golomb order of weight_delta without a prediction: max(0, W - 4)."""
    return max(0, weight_bits - 4)


@cabac_jit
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


@cabac_jit
def _rank_ctx(n_all):
    return CTX_RANK + 3 * (min(n_all, 3) - 1)


@cabac_jit
def _in(values, n, x):
    for i in range(n):
        if values[i] == x:
            return i
    return -1


@cabac_jit
def enc_labels(es, out, ctx, labels, num_parts, adj_ptr, adj, cnt, ranked, nbits):
    """7.3.2 part_labels( ) encoder; ``labels`` already checked by the caller."""
    if num_parts == 1:
        return 0
    for i in range(cnt.shape[0]):
        cnt[i] = 0
    for v in range(labels.shape[0]):
        lab = labels[v]
        n_all = rank_labels(v, adj_ptr, adj, labels, cnt, ranked)
        n = min(n_all, MAX_RANK)
        if n > 0:
            r = _in(ranked, n, lab)
            if r < 0:
                r = n
            enc_tu(es, out, ctx, r, _rank_ctx(n_all), 3, n)
            if r < n:
                continue
        if v > 0 and _in(ranked, n, labels[v - 1]) < 0:
            same = 1 if lab == labels[v - 1] else 0
            enc_decision(es, out, ctx, CTX_PREV + (1 if n > 0 else 0), same)
            if same:
                continue
        enc_fl(es, out, lab, nbits)
    return 0


@cabac_jit
def dec_labels(ds, data, ctx, labels, num_parts, adj_ptr, adj, cnt, ranked, nbits, status):
    """7.3.2 part_labels( ) decoder: fills ``labels`` (V,), stops at the first error."""
    for i in range(status.shape[0]):
        status[i] = 0
    if num_parts == 1:
        for v in range(labels.shape[0]):
            labels[v] = 0
        return 0
    for i in range(cnt.shape[0]):
        cnt[i] = 0
    for v in range(labels.shape[0]):
        if dec_status(ds) != 0:
            return 0
        n_all = rank_labels(v, adj_ptr, adj, labels, cnt, ranked)
        n = min(n_all, MAX_RANK)
        if n > 0:
            r = dec_tu(ds, data, ctx, _rank_ctx(n_all), 3, n)
            if r < n:
                labels[v] = ranked[r]
                continue
        prev_coded = v > 0 and _in(ranked, n, labels[v - 1]) < 0
        if prev_coded:
            if dec_decision(ds, data, ctx, CTX_PREV + (1 if n > 0 else 0)) == 1:
                labels[v] = labels[v - 1]
                continue
        lab = dec_fl(ds, data, nbits)
        if lab >= num_parts:
            status[0], status[1], status[2] = ST_LABEL_RANGE, v, lab
            return 0
        if _in(ranked, n, lab) >= 0 or (prev_coded and lab == labels[v - 1]):
            status[0], status[1], status[2] = ST_LABEL_REDUNDANT, v, lab
            return 0
        labels[v] = lab
    return 0


@cabac_jit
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


@cabac_jit
def enc_influences(es, out, ctx, labels, infl, wts, weight_bits, adj_ptr, adj, cptr, cand):
    """7.3.3 vertex_influences( ) encoder; ``infl``/``wts`` already checked by the caller."""
    m_max = infl.shape[1] - 1
    kp = weight_k_pred(weight_bits)
    kn = weight_k_none(weight_bits)
    for v in range(labels.shape[0]):
        own = labels[v]
        nused = 0
        for ci in range(cptr[own], cptr[own + 1]):
            if nused == m_max:
                break
            k = cand[ci]
            cls, pred = neighbour_context(v, k, own, adj_ptr, adj, labels, infl, wts)
            used = 1 if infl[v, 1 + nused] == k else 0
            enc_decision(es, out, ctx, CTX_USED + 2 * cls + min(nused, 1), used)
            if used:
                base = CTX_WPRED if cls == 0 else CTX_WNONE
                enc_uegk(es, out, ctx, wts[v, 1 + nused] - pred, base, 4,
                         kp if cls == 0 else kn, WEIGHT_UCOFF, True)
                nused += 1
    return 0


@cabac_jit
def dec_influences(ds, data, ctx, labels, infl, wts, weight_bits, adj_ptr, adj, cptr, cand,
                   status):
    """7.3.3 vertex_influences( ) decoder: fills columns 1.. of ``infl`` (-1 padded) and ``wts``."""
    for i in range(status.shape[0]):
        status[i] = 0
    m_max = infl.shape[1] - 1
    kp = weight_k_pred(weight_bits)
    kn = weight_k_none(weight_bits)
    limit = np.int64(1) << (weight_bits + 3)
    for v in range(labels.shape[0]):
        own = labels[v]
        infl[v, 0] = own
        for c in range(1, infl.shape[1]):
            infl[v, c] = -1
            wts[v, c] = 0
        if dec_status(ds) != 0:
            return 0
        nused = 0
        for ci in range(cptr[own], cptr[own + 1]):
            if nused == m_max:
                break
            k = cand[ci]
            cls, pred = neighbour_context(v, k, own, adj_ptr, adj, labels, infl, wts)
            if dec_decision(ds, data, ctx, CTX_USED + 2 * cls + min(nused, 1)) == 0:
                continue
            base = CTX_WPRED if cls == 0 else CTX_WNONE
            w = pred + dec_uegk(ds, data, ctx, base, 4, kp if cls == 0 else kn,
                                WEIGHT_UCOFF, True)
            if w >= limit or w <= -limit:
                status[0], status[1], status[2] = ST_WEIGHT_RANGE, v, w
                return 0
            infl[v, 1 + nused] = k
            wts[v, 1 + nused] = w
            nused += 1
    return 0


# -- numba cache coherence ---------------------------------------------------------------
# These kernels embed the CABAC engine and binarisations: their cache must be dropped when
# those sources change, not only this file (see famc.bitstream.cabac.jitcache).  A stamp
# of our own name keeps other modules of this folder from invalidating it.


# numba checks only this file's source; the engine it inlines lives elsewhere.
jitcache.refresh_kernels(__file__, enc_labels)
