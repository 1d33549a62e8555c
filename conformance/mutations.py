"""Mutation test of the conformance suite (issue 17): does every normative rule matter?

Each :class:`Mutation` is an *alternative reading* of one rule of the decoding
process — a different rounding, clip, tie-break, cap, inference or context
selection that an implementer could take from the text — written as an exact
textual replacement in one source file of the reference decoder.  Its
``reading`` (the mutation's docstring) cites the clause it reads differently.

:func:`run_mutations` applies each one, alone, to a *copy* of the installed
package sources in a temporary directory (the product is never touched),
asserts that the replaced snippet occurs exactly once (or the stated number of
times, for a rule the source writes in several places; a refactor that moves
the code makes the mutation fail loudly instead of silently testing nothing),
and decodes the conformance streams in a subprocess that has the copy first on
``sys.path``.  A mutation is *killed* when a stream fails the syntax check,
fails to decode, or decodes to another MD5 than the recorded one; the kill
rate of the suite is the share of mutations killed (target: 100 %).

The subprocesses run with ``NUMBA_DISABLE_JIT=1``: the conformance streams are
small, and the whole suite decodes in about 2 s as plain Python, against about
40 s for compiling the kernels of each mutated copy (measured).  Before any
mutation, the unmutated copy must pass every stream under the same settings,
so that a kill is the mutation's doing.

``python -m famc.conformance --mutations`` (or ``python -m famc.conformance.mutations``)
runs the whole list, two subprocesses at a time at most.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, TextIO

from famc.conformance.asset_mutations import ASSET_READINGS

#: The packages copied into the mutated tree (what the decoder and the checker import).
PACKAGES = ("bitstream", "decoder", "conformance", "encoder")
#: Parts of the packages the subprocesses never need.
_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "streams", "evaluation", "*.famc")
#: The worker's last record: without it the worker died (which kills the mutation too).
_DONE = "<done>"
#: Seconds one subprocess may take (a mutation that makes the decoder loop is killed by it).
TIMEOUT = 300.0


@dataclass(frozen=True)
class Mutation:
    """One alternative reading: replace ``old`` (exactly ``count`` times in ``file``) with ``new``.

    ``file`` is relative to the package sources (``bitstream/mesh_kernels.py``);
    ``clause`` is the clause of docs/ the reading differs from; ``reading``
    says what the mutated decoder does instead, and why the text allows it.
    ``count`` > 1 is for a rule the source states in several places (e.g. a
    walk's traced and untraced paths): every place is replaced.
    """
    name: str
    clause: str
    reading: str
    file: str
    old: str
    new: str
    count: int = 1


def _m(name: str, clause: str, reading: str, file: str, old: str, new: str, count: int = 1) -> Mutation:
    return Mutation(name, clause, reading, file, old, new, count)


_MK = "bitstream/mesh_kernels.py"
_SK = "bitstream/skinning_kernels.py"
_TK = "bitstream/transform_kernels.py"
_RK = "bitstream/residual_kernels.py"

# ---------------------------------------------------------------------------------- mesh faces
_FACES = (
    _m("walk_cap_17", "8.1.1", "Each candidate walk visits at most 17 corners of incident(x), "
       "not MAX_WALK = 16 (the cap counts corners, and the text could be read as 'more than 16').",
       _MK, "MAX_WALK = 16 ", "MAX_WALK = 17 "),
    _m("walk_cap_15", "8.1.1", "Each candidate walk visits at most 15 corners (MAX_WALK read as "
       "an exclusive bound).", _MK, "MAX_WALK = 16 ", "MAX_WALK = 15 "),
    _m("candidates_cap_9", "8.1.1", "cand holds at most 9 vertices, not MAX_CANDIDATES = 8.",
       _MK, "MAX_CANDIDATES = 8 ", "MAX_CANDIDATES = 9 "),
    _m("candidates_cap_7", "8.1.1", "cand holds at most 7 vertices (the escape value nCand counted "
       "among the 8).", _MK, "MAX_CANDIDATES = 8 ", "MAX_CANDIDATES = 7 "),
    _m("cache_size_255", "8.1.1", "The move-to-front cache holds 255 vertices, not CACHE_SIZE = 256 "
       "(a cache of 257 or more is indistinguishable on conforming streams: the encoder never codes "
       "an index beyond 255, and the first 256 entries are the same).",
       _MK, "CACHE_SIZE = 256 ", "CACHE_SIZE = 255 "),
    _m("incident_lower_corner_first", "8.1.1", "Within one face, incident(v) lists the lower corner "
       "j first (the text: higher j first); only a face with a repeated vertex has two corners at v.",
       _MK, "    for j in range(3):\n        v = faces[f, j]\n        nxt[3 * f + j] = head[v]",
       "    for j in range(2, -1, -1):\n        v = faces[f, j]\n        nxt[3 * f + j] = head[v]"),
    _m("cache_update_last_corner_first", "8.1.1", "After a face, its vertices are moved to the cache "
       "front for j = 2, 1, 0 (corner 0 ends in front) instead of j = 0, 1, 2.",
       _MK, "    for j in range(3):\n        v = faces[f, j]\n        if seen[v] == CACHED:",
       "    for j in range(2, -1, -1):\n        v = faces[f, j]\n        if seen[v] == CACHED:"),
    _m("walks_j1_shift1_first", "8.1.1", "For j = 1 the walk with shift 1 comes before the one with "
       "shift 2 (orientation-consistent vertices no longer first).",
       _MK, "        n = _walk_add(faces, head, nxt, i0, 2, i0, i0, cand, 0)\n"
            "        return _walk_add(faces, head, nxt, i0, 1, i0, i0, cand, n)",
       "        n = _walk_add(faces, head, nxt, i0, 1, i0, i0, cand, 0)\n"
       "        return _walk_add(faces, head, nxt, i0, 2, i0, i0, cand, n)"),
    _m("walks_j2_i0_first", "8.1.1", "For j = 2 the walk (x = i0, shift 1) comes before "
       "(x = i1, shift 2).",
       _MK, "    n = _walk_add(faces, head, nxt, i1, 2, i0, i1, cand, 0)\n"
            "    n = _walk_add(faces, head, nxt, i0, 1, i0, i1, cand, n)",
       "    n = _walk_add(faces, head, nxt, i0, 1, i0, i1, cand, 0)\n"
       "    n = _walk_add(faces, head, nxt, i1, 2, i0, i1, cand, n)"),
    _m("walks_j2_opposite_swapped", "8.1.1", "For j = 2 the two opposite-orientation walks come in the "
       "other order: (x = i0, shift 2) before (x = i1, shift 1).",
       _MK, "    n = _walk_add(faces, head, nxt, i1, 1, i0, i1, cand, n)\n"
            "    return _walk_add(faces, head, nxt, i0, 2, i0, i1, cand, n)",
       "    n = _walk_add(faces, head, nxt, i0, 2, i0, i1, cand, n)\n"
       "    return _walk_add(faces, head, nxt, i1, 1, i0, i1, cand, n)"),
    _m("walk_keeps_i1", "8.1.1", "A walk excludes only i0, not i1 (for j = 2 the text excludes both).",
       _MK, "        if w != exclude0 and w != exclude1:", "        if w != exclude0:"),
    _m("last_new_is_largest", "8.1.1", "lastNew is the largest index seen so far, not the last vertex "
       "seen for the first time.", _MK, "            seen[v] = SEEN\n            last_new = v",
       "            seen[v] = SEEN\n            last_new = max(last_new, v)"),
    _m("corner_group_j2_only", "7.2.4", "The corner group g is 1 for corner 2 only (the text: g = 1 for "
       "corners 1 and 2).", _MK, "    g = 0 if j == 0 else 1", "    g = 0 if j < 2 else 1"),
    _m("adj_contexts_shared", "7.2.4", "face_adj_idx of corners 1 and 2 share one set of contexts "
       "(the text: 0 + 4·(j − 1)).", _MK, "CTX_ADJ + (j - 1) * NB_ADJ, NB_ADJ", "CTX_ADJ, NB_ADJ"),
    _m("cache_idx_contexts_shared", "7.2.4", "face_cache_idx has one context set for every corner "
       "(the text: 10 + 6·g).", _MK, "CTX_CACHE + g * NB_CACHE, NB_CACHE", "CTX_CACHE, NB_CACHE"),
    _m("hit_flag_not_inferred", "7.2.2", "face_cache_hit_flag is coded even when the cache is empty.",
       _MK, "    if fill > 0:       # inferred 0", "    if fill >= 0:       # inferred 0"),
    _m("cache_idx_k1", "7.2.4", "face_cache_idx's Exp-Golomb suffix has order 1, not k = 2.",
       _MK, "K_CACHE = 2 ", "K_CACHE = 1 "),
    _m("new_delta_ucoff_3", "7.2.4", "face_new_delta's UEGk prefix has uCoff 3, not 4.",
       _MK, "UCOFF_NEW = 4 ", "UCOFF_NEW = 3 "),
)

# ---------------------------------------------------------------------------------- first frame
_FIRST_FRAME = (
    _m("opposite_largest", "8.1.2", "opp(e) is the largest vertex opposite e, not the smallest.",
       _MK, "    cmin = np.full(uniq.shape[0], num_vertices, dtype=np.int64)\n    np.minimum.at(cmin, inv, v)",
       "    cmin = np.full(uniq.shape[0], -1, dtype=np.int64)\n    np.maximum.at(cmin, inv, v)"),
    _m("parallelogram_degenerate", "8.1.2", "Degenerate faces give parallelogram terms and opposite "
       "vertices too (the text: non-degenerate faces only).", _MK,
       "    good = ((faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])\n"
       "            & (faces[:, 0] != faces[:, 2]))",
       "    good = np.ones(faces.shape[0], dtype=bool)"),
    _m("mean_skips_degenerate", "8.1.2", "MEAN's decoded neighbours come from non-degenerate faces "
       "only (the text: any face, degenerate or not).", _MK,
       "    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])\n"
       "    lo, hi = e.min(axis=1), e.max(axis=1)",
       "    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])\n"
       "                  & (faces[:, 0] != faces[:, 2])]\n"
       "    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])\n"
       "    lo, hi = e.min(axis=1), e.max(axis=1)"),
    _m("prediction_truncated", "8.1.3", "PARA and MEAN divide s by n rounding down, "
       "Floor(s ÷ n), instead of rounding half up.", _MK,
       "    p = (2 * s + n) // (2 * n)", "    p = s // n"),
    _m("prediction_half_down", "8.1.3", "PARA and MEAN round halves down, "
       "Floor((2 s + n − 1) ÷ (2 n)).", _MK,
       "    p = (2 * s + n) // (2 * n)", "    p = (2 * s + n - 1) // (2 * n)"),
    _m("parallelogram_unclipped", "8.1.3", "The PARA prediction is not clipped to 0 .. top.",
       _MK, "    return min(max(p, 0), top)", "    return p"),
    _m("context_sets_merged", "8.1.3", "MEAN vertices use the PARA sets (set = cls for both kinds). "
       "(Swapping the two families would be indistinguishable: a one-to-one relabelling of contexts "
       "that all start at preCtxState 64 decodes the same bins.)",
       _MK, "    return cls if k == KIND_PARA else NUM_CLASSES + cls", "    return cls"),
    _m("context_mean_per_vertex", "8.1.3", "M = Floor(A ÷ length): the mean over the references, "
       "not over their 3 · length coordinates.", _MK,
       "    m = s // (3 * (ptr[v + 1] - ptr[v]))", "    m = s // (ptr[v + 1] - ptr[v])"),
    _m("context_class_cap_10", "8.1.3", "cls = Min(BitLength(M), 10), not 11.", _MK,
       "    while m > 0 and cls < NUM_CLASSES - 1:", "    while m > 0 and cls < NUM_CLASSES - 2:"),
    _m("msb_one_context", "7.2.4", "res_msb_bit has one context, not one per res_len (505 + res_len).",
       _MK, "CTX_MSB + n, (mag", "CTX_MSB, (mag"),
    _m("const_prediction_low", "8.1.3", "CONST predicts top >> 1 instead of (top + 1) >> 1.",
       _MK, "        return (top + 1) >> 1", "        return top >> 1"),
)

# ---------------------------------------------------------------------------------- skinning
_SKINNING = (
    _m("rank_cap_7", "7.3.2", "n = Min(|R(v)|, 7), not 8.", _SK, "MAX_RANK = 8", "MAX_RANK = 7"),
    _m("rank_scan_ascending", "8.2.3", "R(v)'s ties keep the order of first occurrence scanning the "
       "neighbours from the lowest index up (the text: from the highest down).", _SK,
       "    for i in range(adj_ptr[v + 1] - 1, adj_ptr[v] - 1, -1):",
       "    for i in range(adj_ptr[v], adj_ptr[v + 1]):"),
    _m("rank_ties_by_label", "8.2.3", "R(v)'s ties are broken by the smaller label, not by first "
       "occurrence.", _SK, "        while j >= 0 and cnt[ranked[j]] < c:",
       "        while j >= 0 and (cnt[ranked[j]] < c or (cnt[ranked[j]] == c and ranked[j] > x)):"),
    _m("rank_bin_contexts_2", "7.3.2", "part_label_rank's bins use Min(b, 1), two contexts per class, "
       "not Min(b, 2).", _SK, "rank_ctx(n_all), 3, n)", "rank_ctx(n_all), 2, n)"),
    _m("prev_flag_whole_list", "7.3.2", "part_label_prev_flag is absent when label[v − 1] is anywhere "
       "in R(v), not only in R(v)[0 .. n − 1].", _SK,
       "    if v > 0 and _in(ranked, n, labels[v - 1]) < 0:",
       "    if v > 0 and _in(ranked, n_all, labels[v - 1]) < 0:"),
    _m("prev_flag_one_context", "7.3.2", "part_label_prev_flag has one context, not 9 + (n > 0).",
       _SK, "CTX_PREV + (1 if n > 0 else 0)", "CTX_PREV"),
    _m("label_bits_of_K", "7.3.2", "part_label_value has BitLength(K) bits instead of Ceil(Log2(K)) "
       "(they differ when K is a power of two).", "bitstream/skinning_model.py",
       "    return int(num_parts - 1).bit_length()", "    return int(num_parts).bit_length()"),
    _m("used_flag_ignores_nused", "7.3.3", "influence_used_flag's context ignores Min(nused, 1).",
       _SK, "CTX_USED + 2 * cls + min(nused, 1)", "CTX_USED + 2 * cls"),
    _m("flag_after_cap", "7.3.3", "influence_used_flag is still coded for the next candidate after "
       "the (L − 1)-th used one (and ignored): the loop tests the cap after the flag.", _SK,
       "        if nused == m_max:\n            break",
       "        if nused == m_max:\n"
       "            cls, pred = neighbour_context(v, cand[ci], own, adj_ptr, adj, labels, infl, wts)\n"
       "            _flag(mode, st, data, out, ctx, acc, trace, CTX_USED + 2 * cls + 1, 0, EL_USED, v, cand[ci])\n"
       "            break"),
    _m("weight_prediction_truncated", "8.2.4", "pred(v, k) = Floor(Σ w ÷ |U|) instead of the mean "
       "rounded half up.", _SK, "        return 0, (2 * s + n_use) // (2 * n_use)",
       "        return 0, s // n_use"),
    _m("weight_prediction_toward_zero", "8.2.4", "pred(v, k)'s division rounds toward zero for "
       "negative sums (the text: Floor, also for negative sums).", _SK,
       "        return 0, (2 * s + n_use) // (2 * n_use)",
       "        return 0, int((2 * s + n_use) / (2 * n_use))"),
    _m("weight_context_all_neighbours", "8.2.4", "S and U range over every neighbour of v, not only "
       "the decoded ones u < v (the later ones have no influence yet).", _SK,
       "        if u >= v:\n            break", "        if u >= v and False:\n            break"),
    _m("candidates_decreasing", "7.3.3", "The candidates θ(v) are visited in decreasing part index.",
       _SK, "    for ci in range(cptr[own], cptr[own + 1]):",
       "    for ci in range(cptr[own + 1] - 1, cptr[own] - 1, -1):"),
    _m("weight_class_2_as_3", "8.2.4", "cls 2 (a decoded neighbour of part k) is not distinguished "
       "from cls 3.", _SK, "        return 2, 0", "        return 3, 0"),
    _m("weight_order_w4", "Table 7-3", "weight_delta's order with a prediction is Max(0, W − 4), "
       "not W − 5.", _SK, "    return max(0, weight_bits - 5)", "    return max(0, weight_bits - 4)"),
    _m("weight_contexts_cls01", "Table 7-3", "weight_delta's prefix uses ctxIdx 19 + … for cls 0 "
       "and 1, not for cls 0 only.", _SK, "    base = CTX_WPRED if cls == 0 else CTX_WNONE",
       "    base = CTX_WPRED if cls <= 1 else CTX_WNONE"),
    _m("weight_limit_w2", "7.3.3", "A weight must satisfy |w| < 2^(W+2), not 2^(W+3).", _SK,
       "    limit = np.int64(1) << (weight_bits + 3)", "    limit = np.int64(1) << (weight_bits + 2)"),
    _m("centroid_rounded", "8.2.1", "c_k is the mean rounded half up, not Floor.",
       "bitstream/process.py", "    return np.floor_divide(sums, np.maximum(counts, 1)[:, None])",
       "    return np.floor_divide(sums + np.maximum(counts, 1)[:, None] // 2, "
       "np.maximum(counts, 1)[:, None])"),
)

# ---------------------------------------------------------------------------------- transforms
_TRANSFORMS = (
    _m("tree_edges_once", "7.4.3.1", "The part tree counts each mesh edge once, not once per face "
       "side (the text: an edge shared by two faces counts twice).", "bitstream/transform_coding.py",
       "    lf = np.asarray(labels, dtype=np.int64)[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]\n"
       "    a, b = lf.ravel(), np.roll(lf, -1, axis=1).ravel()",
       "    fv = np.asarray(faces, dtype=np.int64).reshape(-1, 3)\n"
       "    ea, eb = fv.ravel(), np.roll(fv, -1, axis=1).ravel()\n"
       "    nv = int(fv.max(initial=0)) + 1\n"
       "    ek = np.unique(np.minimum(ea, eb) * nv + np.maximum(ea, eb))\n"
       "    lab = np.asarray(labels, dtype=np.int64)\n"
       "    a, b = lab[ek // nv], lab[ek % nv]"),
    _m("tree_tie_largest", "7.4.3.1", "Among equal counts parent[k] is the largest j, not the smallest.",
       "bitstream/transform_coding.py", "    order = np.lexsort((lo, -counts, hi))",
       "    order = np.lexsort((-lo, -counts, hi))"),
    _m("tree_orphan_root", "7.4.3.1", "A part that touches no lower part has no parent (−1), not k − 1.",
       "bitstream/transform_coding.py", "    parent = np.arange(K, dtype=np.int64) - 1",
       "    parent = np.full(K, -1, dtype=np.int64)"),
    _m("magnitude_mean_floor", "7.4.3.3", "a = (t + q) >> 1, the mean rounded down.", _TK,
       "        a = (t + q + 1) >> 1", "        a = (t + q) >> 1"),
    _m("direction_by_value", "7.4.3.3", "d = 1 + Clip3(−1, 1, q − t): 'shorter / longer' read as "
       "smaller / larger instead of fewer / more bits.", _TK,
       "max(-1, min(1, bit_length(q) - bit_length(t)))", "max(-1, min(1, q - t))"),
    _m("rice_offset_1", "7.4.3.3", "kR = Max(0, b(a) − 1), not b(a) − 2.", _TK,
       "RICE_OFFSET = 2 ", "RICE_OFFSET = 1 "),
    _m("magnitude_set_cap_4", "7.4.3.3", "s = Min(b(a), 4), not 5.", _TK,
       "min(b, NUM_MAG_SETS - 1)", "min(b, NUM_MAG_SETS - 2)"),
    _m("sign_no_parent_negative", "7.4.3.3", "sq = 0 when the parent is not available (k = 0), "
       "as for a negative parent residual, instead of 1.", _TK,
       "    sq = _sign3(res[n, p, e]) if p >= 0 else 1", "    sq = _sign3(res[n, p, e]) if p >= 0 else 0"),
    _m("tree_lowest_neighbour", "7.4.3.1", "parent[k] is the lowest adjacent part j < k, whatever "
       "the counts.", "bitstream/transform_coding.py", "    order = np.lexsort((lo, -counts, hi))",
       "    order = np.lexsort((lo, hi))"),
    _m("extrapolation_toward_zero", "7.4.3.2", "(m · (x1 − x2)) >> 1 read as a division rounding "
       "toward zero.", _TK, "    return x1 + ((mode * (x1 - tq[n - 2, k, e])) >> 1)",
       "    return x1 + int((mode * (x1 - tq[n - 2, k, e])) / 2)"),
    _m("second_frame_extrapolated", "7.4.3.2", "Frame 1 is extrapolated from the identity and "
       "frame 0 like the later frames, not predicted by frame 0.", _TK,
       "    if n == 1:\n        return x1", "    if n == 1:\n        return x1 + ((mode * (x1 - ident[k, e])) >> 1)"),
    _m("linear_range_bl2", "7.4.3.4", "A linear entry must satisfy |x| ≤ 2^(bl+2) − 1, not 2^(bl+3) − 1.",
       "bitstream/transform_coding.py", "    return (1 << (bl + 3)) - 1, (1 << (20 + bt)) - 1",
       "    return (1 << (bl + 2)) - 1, (1 << (20 + bt)) - 1"),
    _m("translation_range_19", "7.4.3.4", "A translation must satisfy |x| ≤ 2^(19+bt) − 1, "
       "not 2^(20+bt) − 1.", "bitstream/transform_coding.py",
       "    return (1 << (bl + 3)) - 1, (1 << (20 + bt)) - 1",
       "    return (1 << (bl + 3)) - 1, (1 << (19 + bt)) - 1"),
    _m("zero_sets_equiprobable", "7.4.3.3", "Every transform context starts at preCtxState 64 "
       "(the text: 40 for the first bin of the magnitude-zero sets).", "bitstream/transform_coding.py",
       "            pre[((c * tk.NUM_MAG_SETS) * tk.NUM_DIRECTIONS + d) * tk.CTX_PER_SET] = 40",
       "            pre[((c * tk.NUM_MAG_SETS) * tk.NUM_DIRECTIONS + d) * tk.CTX_PER_SET] = 64"),
    _m("mode_contexts_shared", "7.4.3.3", "The three transform_pred_mode share two contexts "
       "(the text: 243 + 2c + Min(binIdx, 1)).", _TK,
       "        base = ctx_base + MODE_CTX_OFFSET + c * MODE_CTX_PER_CLASS",
       "        base = ctx_base + MODE_CTX_OFFSET"),
    _m("innovation_weight_contexts_shared", "7.4.3.3", "The three parent_innovation_weight share two contexts "
       "(the text: 249 + 2c + Min(binIdx, 1)).", _TK,
       "        base = ctx_base + WEIGHT_CTX_OFFSET + c * WEIGHT_CTX_PER_CLASS",
       "        base = ctx_base + WEIGHT_CTX_OFFSET"),
    _m("parent_innovation_toward_zero", "7.4.3.2", "(w · (x_p − tpred_p)) >> 1 read as a division "
       "rounding toward zero.", _TK,
       "        pred += (w * (tq[n, p, e] - prediction(tq, ident, n, p, e, modes[c]))) >> 1",
       "        pred += int((w * (tq[n, p, e] - prediction(tq, ident, n, p, e, modes[c]))) / 2)"),
    _m("parent_innovation_not_halved", "7.4.3.2", "The weight counts whole innovations: "
       "w · (x_p − tpred_p), not half of it.", _TK,
       "        pred += (w * (tq[n, p, e] - prediction(tq, ident, n, p, e, modes[c]))) >> 1",
       "        pred += w * (tq[n, p, e] - prediction(tq, ident, n, p, e, modes[c]))"),
    _m("parent_innovation_previous_frame", "7.4.3.2", "The parent's innovation is taken one frame "
       "earlier (the parent's values of frame n read as not yet available), none at frame 0.", _TK,
       "        pred += (w * (tq[n, p, e] - prediction(tq, ident, n, p, e, modes[c]))) >> 1",
       "        pred += (w * (tq[n - 1, p, e] - prediction(tq, ident, n - 1, p, e, modes[c]))) >> 1 "
       "if n > 0 else 0"),
)

# ---------------------------------------------------------------------------------- prediction, output
_PROCESS = (
    _m("linear_column_major", "8.3", "Lq[i][j] = tq[i + 3j] (column-major) instead of tq[3i + j].",
       "bitstream/process.py",
       "                p0 = ((t[0] << lin_shift) * rel[0] + (t[1] << lin_shift) * rel[1]\n"
       "                      + (t[2] << lin_shift) * rel[2] + (t[9] << tr_shift))\n"
       "                p1 = ((t[3] << lin_shift) * rel[0] + (t[4] << lin_shift) * rel[1]\n"
       "                      + (t[5] << lin_shift) * rel[2] + (t[10] << tr_shift))\n"
       "                p2 = ((t[6] << lin_shift) * rel[0] + (t[7] << lin_shift) * rel[1]\n",
       "                p0 = ((t[0] << lin_shift) * rel[0] + (t[3] << lin_shift) * rel[1]\n"
       "                      + (t[6] << lin_shift) * rel[2] + (t[9] << tr_shift))\n"
       "                p1 = ((t[1] << lin_shift) * rel[0] + (t[4] << lin_shift) * rel[1]\n"
       "                      + (t[7] << lin_shift) * rel[2] + (t[10] << tr_shift))\n"
       "                p2 = ((t[2] << lin_shift) * rel[0] + (t[5] << lin_shift) * rel[1]\n"),
    _m("blend_floor", "8.4", "The blended prediction is shifted without the rounding offset "
       "2^(S+W−1).", "bitstream/process.py", "    half = np.int64(1) << (shift - 1)",
       "    half = np.int64(0)"),
    _m("blend_toward_zero", "8.4", "The blend's >> (S + W) rounds toward zero for negative sums "
       "(the text: an arithmetic shift).", "bitstream/process.py",
       "            out[n, v, 0] = (a0 + half) >> shift",
       "            out[n, v, 0] = (abs(a0 + half) >> shift) * (1 if a0 + half >= 0 else -1)"),
    _m("frac_bits_19", "8.3", "S = 19 fractional bits instead of 20.", "bitstream/process.py",
       "TRANSFORM_FRAC_BITS = 20", "TRANSFORM_FRAC_BITS = 19"),
    _m("output_in_binary32", "8.6", "origin + q · step is evaluated in binary32 instead of binary64 "
       "rounded once.", "bitstream/process.py",
       "    x = np.asarray(origin, dtype=np.float64) + q.astype(np.float64) * np.float64(step)",
       "    x = (np.asarray(origin, dtype=np.float32) + q.astype(np.float32) * np.float32(step))"
       ".astype(np.float64)"),
    _m("frame0_from_q1", "8.6", "Output frame 0 is float32(origin + q1 · step) (the former reading "
       "of 7.2.1), not the reconstruction of segment 0.", "decoder/api.py",
       "        q = process.reconstruct_segment(seg, self.mesh.q1, self.centroids, self.skin)\n",
       "        q = process.reconstruct_segment(seg, self.mesh.q1, self.centroids, self.skin)\n"
       "        if index == 0:\n            q[0] = self.mesh.q1\n"),
)

# ---------------------------------------------------------------------------------- inverse DCT
_DCT = (
    _m("basis_truncated", "8.5", "Bint = Sign(x) · Floor(Abs(x)) (truncation) instead of RoundHalfAway "
       "(round half to even would be indistinguishable: no entry is a tie).", "bitstream/dct.py",
       "    return (np.sign(x) * np.floor(np.abs(x) + 0.5)).astype(np.int64)",
       "    return (np.sign(x) * np.floor(np.abs(x))).astype(np.int64)"),
    _m("basis_dc_scale", "8.5", "s_0 = Sqrt(2 ÷ N) like the other frequencies.", "bitstream/dct.py",
       "    scale[0] = np.sqrt(1.0 / N)", "    scale[0] = np.sqrt(2.0 / N)"),
    _m("inverse_floor", "8.5", "r = (Σ Bint · d) >> 18 without the rounding offset 2^17.",
       "bitstream/dct.py", "    acc += 1 << (INVERSE_SHIFT - 1)", "    acc += 0"),
    _m("inverse_toward_zero", "8.5", "The inverse's >> 18 rounds toward zero for negative sums.",
       "bitstream/dct.py", "    acc >>= INVERSE_SHIFT",
       "    acc = np.sign(acc) * (np.abs(acc) >> INVERSE_SHIFT)"),
    _m("basis_transposed", "8.5", "r[n] = Σ_k Bint[k][n] · d[k] (the basis transposed, a DCT-II "
       "instead of its inverse).", "bitstream/dct.py", "acc[n, c] += table[n, k] * d",
       "acc[n, c] += table[k, n] * d"),
    _m("qstep_eighths", "8.5", "residual_qstep in units of 2^−3 grid steps instead of 2^−4.",
       "bitstream/dct.py", "COEFF_FRAC_BITS = 4", "COEFF_FRAC_BITS = 3"),
)

# ---------------------------------------------------------------------------------- residual contexts
_RESIDUALS = (
    _m("band_class_7", "9.6", "bc(k) = 2 for k = 3..6 and 3 from k = 7 (the text: 3..7, then 8..).",
       _RK, "    if k <= 7:", "    if k <= 6:"),
    _m("band_class_2", "9.6", "bc(k) = 1 for k = 1 only, 2 from k = 2.", _RK,
       "    if k <= 2:", "    if k <= 1:"),
    _m("prev_band_any", "9.6", "prevBand is 1 when any earlier band was significant, not band k − 1.",
       _RK, "        prev_band = sig", "        prev_band = max(prev_band, sig)"),
    _m("vertex_sig_never_inferred", "7.4.2", "vertex_sig_flag is coded for the last vertex even when "
       "no earlier vertex of the band was significant.", _RK,
       "    return v == num_vertices - 1 and nsigv == 0", "    return False"),
    _m("coeff_sig_never_inferred", "7.4.2", "coeff_sig_flag of z is coded even when x and y are 0.",
       _RK, "        if c < 2 or ncoded > 0:", "        if True:"),
    _m("nsig_per_coordinate", "9.6", "nsig counts the neighbours whose x level is non-zero (one "
       "coordinate), not those with any non-zero level.", _RK,
       "        if m0 + m1 + m2 > 0:", "        if m0 > 0:"),
    _m("nv_all_as_some", "9.6", "nv = 1 also when nsig = nb (no class 2).", _RK,
       "    elif nsig < nb:", "    elif nsig <= nb:"),
    _m("vertex_prev_x_only", "9.6", "vertex_sig_flag's previous-frequency term is a_0 > 0, not "
       "a_0 + a_1 + a_2 > 0.", _RK, "        prev += a", "        prev += a if c == 0 else 0"),
    _m("coeff_class_prev_cap_1", "9.6", "cc = 3 · Min(a_c, 1) + n_c, not Min(a_c, 2).", _RK,
       "    return 3 * min(a, 2) + n", "    return 3 * min(a, 1) + n"),
    _m("coeff_class_strict", "9.6", "n_c = 1 when b_c < nb (strict), not b_c ≤ nb.", _RK,
       "    elif b <= nb:", "    elif b < nb:"),
    _m("krem_floor", "9.6", "kRem's template uses Floor(b_c ÷ nb) instead of Ceil.", _RK,
       "        t += (b + nb - 1) // nb", "        t += b // nb"),
    _m("krem_cap_11", "9.6", "kRem = Min(BitLength(t >> 2), 11), not 12.", _RK,
       "REM_MAX_K = 12", "REM_MAX_K = 11"),
    _m("krem_shift_1", "9.6", "kRem = Min(BitLength(t >> 1), 12), not t >> 2.", _RK,
       "    t >>= 2\n    while", "    t >>= 1\n    while"),
    _m("remainder_one_context", "9.6", "coeff_abs_level_minus2's prefix has one context per band "
       "class (nCtx = 1), not 2.", _RK, "REM_CTX_PER_CLASS = 2", "REM_CTX_PER_CLASS = 1"),
    _m("remainder_ucoff_13", "Table 9-3", "coeff_abs_level_minus2 has uCoff 13, not 14.", _RK,
       "REM_UCOFF = 14", "REM_UCOFF = 13"),
    _m("residual_sign_of_signs", "9.6", "s_c sums the signs of the neighbours' levels, "
       "Σ Sign(level), instead of the signed levels.", _RK,
       "        tpl[7] += levels[k, u, 0]\n        tpl[8] += levels[k, u, 1]\n        tpl[9] += levels[k, u, 2]",
       "        tpl[7] += int(levels[k, u, 0] > 0) - int(levels[k, u, 0] < 0)\n"
       "        tpl[8] += int(levels[k, u, 1] > 0) - int(levels[k, u, 1] < 0)\n"
       "        tpl[9] += int(levels[k, u, 2] > 0) - int(levels[k, u, 2] < 0)"),
    _m("nblower_all_neighbours", "7.4.2", "NbLower(v) holds every neighbour, not only u < v "
       "(the later ones are not decoded yet and count 0, but nb counts them).",
       "bitstream/residual_coding.py",
       "    keys = sorted_unique(hi[hi != lo] * V + lo[hi != lo])",
       "    keys = sorted_unique(np.concatenate([hi[hi != lo] * V + lo[hi != lo], "
       "lo[hi != lo] * V + hi[hi != lo]]))"),
    _m("nblower_counts_edges", "7.4.2", "A neighbour joined by several edges counts once per edge.",
       "bitstream/residual_coding.py", "    keys = sorted_unique(hi[hi != lo] * V + lo[hi != lo])",
       "    keys = np.sort(hi[hi != lo] * V + lo[hi != lo])"),
    _m("vertex_sig_equiprobable", "9.6", "vertex_sig_flag's contexts start at preCtxState 64, not 40.",
       "bitstream/residual_coding.py", "_PRE_VERTEX_SIG = 40", "_PRE_VERTEX_SIG = 64"),
)

# ---------------------------------------------------------------------------------- CABAC, container
_CABAC = (
    _m("mps_never_swaps", "9.2.2", "valMPS does not switch after an LPS in state 0.",
       "bitstream/cabac/tables.py", "    swapped = np.where(state == 0, 1 - mps, mps)",
       "    swapped = mps"),
    _m("tu_always_terminated", "9.5.3", "TU always ends with a 0 bin, also at value = cMax.",
       "bitstream/cabac/sink.py",
       "    for i in range(cmax):\n        b = s_decision(", "    for i in range(cmax + 1):\n        b = s_decision("),
    _m("bypass_strict", "9.3.4", "DecodeBypass gives 1 when codIOffset > codIRange (strict).",
       "bitstream/cabac/engine.py", "    rng = ds[D_RANGE]\n    if off >= rng:",
       "    rng = ds[D_RANGE]\n    if off > rng:"),
    _m("decision_strict", "9.3.2", "DecodeDecision takes the LPS when codIOffset > codIRange (strict).",
       "bitstream/cabac/engine.py", "    rng -= lps\n    if off >= rng:", "    rng -= lps\n    if off > rng:"),
    _m("reserved_from_0x10", "6.3", "Only types 0x10..0xFF are reserved (clause 4's former text): "
       "0x06..0x0E are rejected.", "bitstream/units.py",
       "    tail = UNIT_CRC_BYTES if h.unit_crc_present_flag else 0\n",
       "    if 0x06 <= h.unit_type <= 0x0E:\n"
       "        raise BitstreamError('unit type not reserved', element='unit_type', bitpos=start)\n"
       "    tail = UNIT_CRC_BYTES if h.unit_crc_present_flag else 0\n"),
)

#: The Asset profile's structures (famc.conformance.asset_mutations).
_ASSET = tuple(Mutation(*fields) for fields in ASSET_READINGS)

#: Every alternative reading of the decoding process that the suite must detect.
MUTATIONS: tuple[Mutation, ...] = (_FACES + _FIRST_FRAME + _SKINNING + _TRANSFORMS + _PROCESS + _DCT
                                   + _RESIDUALS + _CABAC + _ASSET)


# ---------------------------------------------------------------------------------- applying them

def source_dirs() -> dict[str, Path]:
    """Where the installed packages' sources are (``famc.bitstream`` → its folder, …)."""
    out = {}
    for name in PACKAGES:
        spec = importlib.util.find_spec(f"famc.{name}")
        if spec is None or not spec.submodule_search_locations:
            raise RuntimeError(f"famc.{name} is not installed as a package folder")
        out[name] = Path(list(spec.submodule_search_locations)[0])
    return out


def _target(root: dict[str, Path] | Path, file: str) -> Path:
    package, _, rest = file.partition("/")
    base = root[package] if isinstance(root, dict) else Path(root) / "famc" / package
    return base / rest


def snippet_problems(mutations: Iterable[Mutation] = MUTATIONS,
                     root: dict[str, Path] | Path | None = None) -> list[str]:
    """Mutations whose snippet does not occur exactly ``count`` times in its file (empty: all apply)."""
    root = source_dirs() if root is None else root
    problems = []
    names = set()
    for m in mutations:
        if m.name in names:
            problems.append(f"{m.name}: name used twice")
        names.add(m.name)
        if m.old == m.new:
            problems.append(f"{m.name}: replacement equals the snippet")
        path = _target(root, m.file)
        try:
            count = path.read_text(encoding="utf-8").count(m.old)
        except OSError as exc:
            problems.append(f"{m.name}: cannot read {m.file}: {exc.strerror}")
            continue
        if count != m.count:
            problems.append(f"{m.name}: snippet occurs {count} times in {m.file}, not {m.count}")
    return problems


def copy_sources(dest: Path) -> Path:
    """A copy of the installed packages under ``dest/famc/`` (put ``dest`` first on sys.path)."""
    for name, src in source_dirs().items():
        shutil.copytree(src, dest / "famc" / name, ignore=_IGNORE)
    return dest


def apply(mutation: Mutation, root: Path) -> None:
    """Replace the mutation's snippet in the copy ``root``; it must occur exactly ``count`` times."""
    path = _target(root, mutation.file)
    text = path.read_text(encoding="utf-8")
    count = text.count(mutation.old)
    if count != mutation.count:
        raise ValueError(f"mutation {mutation.name}: snippet occurs {count} times in {mutation.file}, "
                         f"not {mutation.count}")
    path.write_text(text.replace(mutation.old, mutation.new), encoding="utf-8")


# ---------------------------------------------------------------------------------- running them

@dataclass
class MutationResult:
    """The outcome of one mutation: killed by ``stream`` (``detail`` says how), or survived."""
    mutation: Mutation | None
    killed: bool
    stream: str = ""
    detail: str = ""
    seconds: float = 0.0
    killers: tuple[str, ...] = ()


def _worker_command(streams: Path, names: list[str], every: bool) -> list[str]:
    cmd = [sys.executable, "-m", "famc.conformance.mutations", "--worker", str(streams)]
    if every:
        cmd.append("--all-streams")
    return cmd + (["--only", *names] if names else [])


def _run_copy(root: Path, streams: Path, names: list[str], every: bool) -> tuple[list[dict], str]:
    """Run the worker on the copy ``root``: its per-stream records and its stderr."""
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_DISABLE_JIT="1",
               NUMBA_CACHE_DIR=str(root / "numba-cache"))
    env.pop("FAMC_REGENERATE_CONFORMANCE", None)
    try:
        done = subprocess.run(_worker_command(streams, names, every), capture_output=True, text=True,
                              env=env, cwd=str(root), timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        return [{"stream": "*", "passed": False, "detail": f"no answer within {TIMEOUT:.0f} s"}], ""
    records = [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    if not records or records[-1].get("stream") != _DONE:
        tail = done.stderr.strip().splitlines()[-1:] or [f"exit status {done.returncode}"]
        records.append({"stream": "*", "passed": False, "detail": f"worker stopped: {tail[0]}"})
    return [r for r in records if r.get("stream") != _DONE], done.stderr


def run_one(mutation: Mutation | None, streams: Path, names: list[str] | None = None,
            every: bool = False) -> MutationResult:
    """Apply ``mutation`` (None: the unmutated copy) to a fresh copy and run the suite on it."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="famc-mutation-") as tmp:
        root = copy_sources(Path(tmp))
        if mutation is not None:
            apply(mutation, root)
        records, _ = _run_copy(root, streams, list(names or []), every)
    failed = [r for r in records if not r["passed"]]
    seconds = time.perf_counter() - start
    if not failed:
        return MutationResult(mutation, False, seconds=seconds)
    return MutationResult(mutation, True, failed[0]["stream"], failed[0]["detail"], seconds,
                          tuple(r["stream"] for r in failed))


def run_mutations(mutations: Iterable[Mutation] = MUTATIONS, streams: Path | None = None,
                  names: list[str] | None = None, jobs: int = 2, every: bool = False,
                  out: TextIO | None = None) -> list[MutationResult]:
    """Every mutation against the suite (``jobs`` ≤ 2 subprocesses at a time), after checking that
    the unmutated copy passes.  Prints one line per mutation to ``out``."""
    from famc.conformance.runner import package_streams
    streams = package_streams() if streams is None else Path(streams)
    mutations = list(mutations)
    problems = snippet_problems(mutations)
    if problems:
        raise ValueError("mutations that no longer match the sources:\n  " + "\n  ".join(problems))
    base = run_one(None, streams, names, every=True)
    if base.killed:
        raise RuntimeError(f"the unmutated copy fails {base.stream}: {base.detail} (the harness, "
                           "not a mutation, is at fault)")
    results = []
    with ThreadPoolExecutor(max_workers=max(1, min(jobs, 2))) as pool:
        for r in pool.map(lambda m: run_one(m, streams, names, every), mutations):
            results.append(r)
            if out is not None:
                print(format_result(r), file=out, flush=True)
    return results


def format_result(r: MutationResult) -> str:
    m = r.mutation
    head = f"{'KILLED  ' if r.killed else 'SURVIVED'}  {m.name:<32} {m.clause:<9} {r.seconds:5.1f} s"
    if not r.killed:
        return f"{head}  {m.reading}"
    by = f"{r.stream}" + (f" (+{len(r.killers) - 1} more)" if len(r.killers) > 1 else "")
    return f"{head}  by {by}: {r.detail[:120]}"


def summary(results: list[MutationResult]) -> str:
    killed = sum(r.killed for r in results)
    rate = 100.0 * killed / len(results) if results else 0.0
    return f"mutation kill rate: {killed} of {len(results)} ({rate:.1f} %)"


# ---------------------------------------------------------------------------------- the worker

def _worker(streams: Path, only: list[str] | None, every: bool) -> int:
    """Inside the mutated copy: check and decode each stream, one JSON record per stream."""
    import famc.bitstream
    from famc.conformance.runner import run_folder
    here = Path(famc.bitstream.__file__).resolve()
    expected_root = Path(os.environ.get("PYTHONPATH", "")).resolve()
    if expected_root not in here.parents:
        print(f"famc.bitstream imported from {here}, not from the copy {expected_root}", file=sys.stderr)
        return 3
    from famc.conformance.generate import read_md5_list
    names = sorted(read_md5_list(streams))
    if only:
        names = [n for n in names if n in only or n.removesuffix(".famc") in only]
    for name in names:
        try:
            (result,) = run_folder(streams, [name])
            record = {"passed": result.passed, "detail": result.detail}
        except Exception as exc:     # a decoder that raises anything else is wrong too
            record = {"passed": False, "detail": f"raised {type(exc).__name__}: {exc}"}
        print(json.dumps({"stream": name.removesuffix(".famc"), **record}), flush=True)
        if not record["passed"] and not every:
            break
    print(json.dumps({"stream": _DONE, "passed": True, "detail": ""}), flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="famc-conformance --mutations", description=__doc__.split("\n\n")[0])
    p.add_argument("--worker", type=Path, metavar="STREAMS", help=argparse.SUPPRESS)
    p.add_argument("--streams", type=Path, help="folder of the streams and md5.txt (default: the package's)")
    p.add_argument("--only", nargs="+", metavar="STREAM", help="run only these streams")
    p.add_argument("--mutation", nargs="+", metavar="NAME", help="run only these mutations")
    p.add_argument("--jobs", type=int, default=2, help="subprocesses at a time (1 or 2)")
    p.add_argument("--all-streams", action="store_true",
                   help="run every stream against every mutation (slower; lists all the killers)")
    p.add_argument("--list", action="store_true", help="list the mutations and exit")
    args = p.parse_args(argv)
    if args.worker is not None:
        return _worker(args.worker, args.only, args.all_streams)
    chosen = [m for m in MUTATIONS if not args.mutation or m.name in args.mutation]
    if args.list:
        for m in chosen:
            print(f"{m.name:<32} {m.clause:<9} {m.file}: {m.reading}")
        return 0
    start = time.perf_counter()
    results = run_mutations(chosen, args.streams, args.only, args.jobs, args.all_streams, sys.stdout)
    print(f"{summary(results)} in {time.perf_counter() - start:.0f} s")
    survivors = [r.mutation.name for r in results if not r.killed]
    if survivors:
        print("survivors: " + " ".join(survivors))
    return 0 if not survivors else 1


__all__ = ["MUTATIONS", "Mutation", "MutationResult", "apply", "copy_sources", "format_result", "main",
           "run_mutations", "run_one", "snippet_problems", "source_dirs", "summary"]

if __name__ == "__main__":
    sys.exit(main())
