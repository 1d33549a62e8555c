"""Rate–distortion optimised quantisation of the per-part transforms along time (non-normative).

The transforms are most of a famc stream (57–87 % of the bits on the test
animations), and their least-squares fits jitter from frame to frame by more
than the rate can afford: rounding each frame's fit on its own codes that
jitter at full precision.  This quantiser instead chooses, frame by frame in
closed loop with the normative temporal prediction (7.4.3.2), the residual
``r`` of every (part, entry) that minimises

    J(r) = S[k, e] · (pred + r − x*)² + λ · bits(r) + min over r' of J'(r' | r)

where ``x*`` is the fitted entry in quantiser units, ``S[k, e]`` the squared
grid error one unit of that entry causes on the part's vertices (through the
skinning weights, :func:`sensitivities`), ``bits(r)`` the cost of ``r`` and
``J'`` the same criterion for the entry one frame later, predicted from
``pred + r``.  The bits are priced by the normative walk itself,
:func:`famc.bitstream.transform_kernels.code_residual` through the counting
sink, from the context states the coder will have at that entry: the entries
are chosen in coding order, so the parent's residual at the same frame and
every state are final by then.  The rate model is the coder and cannot drift
from it.  The look-ahead is what keeps the closed loop stable: with adaptive
states a zero after zeros costs a fraction of a bit and a correction several,
so a choice of one frame alone leaves deviations uncorrected, and the
extrapolating prediction (7.4.3.2) doubles them at the next frame until a large
correction is due.  Candidates are the rounded residual, one step towards zero,
and zero.  λ is in squared grid units per bit, tied to the residual quantiser
step (``λ = c · Δ²``; ``c`` is the encoder option ``transform_lambda``,
measured in docs/codec.md).

What a coarse transform loses the residual coder can still correct, so this is
the transform half of one rate–distortion trade-off, not a separate one.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from numba import njit

from famc.bitstream import transform_kernels as tk
from famc.bitstream.cabac import engine as en
from famc.bitstream.cabac import jitcache, sink
from famc.bitstream.cabac.engine import cabac_jit
from famc.bitstream.transform_coding import PRE_CTX_STATE, transform_limits
from famc.encoder.transforms import ENTRY_CLASS, choose_modes

__all__ = ["sensitivities", "rdo_quantise", "closed_loop", "choose_weights", "WEIGHT_CANDIDATES", "ALL_CLASSES"]

#: ``parent_innovation_weight`` values the encoder tries per segment (7.4.3.2 allows 0 .. MAX_WEIGHT).
#: 1 is left out: one closed loop fewer per segment and precision for 0-0.13 % of the
#: stream on the four animations (docs/transforms.md, "Issue 14: the signalled weights").
WEIGHT_CANDIDATES = (0, tk.MAX_WEIGHT)
_CLASS_COLUMNS = [np.flatnonzero(ENTRY_CLASS == c) for c in range(tk.NUM_CLASSES)]
#: Every parameter class (7.4.3.1: diagonal, off-diagonal, translation).
ALL_CLASSES = tuple(range(tk.NUM_CLASSES))

#: The per-entry helpers are inlined into the loop at numba's IR level (a call with a dozen
#: array arguments per candidate is what LLVM will not inline).
_inline = njit(cache=True, _nrt=False, inline="always")


def sensitivities(q1: np.ndarray, centroids: np.ndarray, influences: np.ndarray,
                  weights: np.ndarray, weight_bits: int, bl: int, bt: int) -> np.ndarray:
    """(K, 12): squared grid error, summed over the vertices, of one unit of each ``tq`` entry.

    Vertex v moves by ``w_vk · δL_ij · (q1_vj − c_kj) / 2^bl`` along i when entry
    (i, j) of part k's ``L`` changes by δ units (8.4), and by ``w_vk · δ / 2^bt``
    for a translation entry, so ``S = Σ_v w_vk² (q1_vj − c_kj)² / 4^bl``
    (resp. ``Σ_v w_vk² / 4^bt``).  Cross terms between entries are left out.
    """
    K = centroids.shape[0]
    inf = np.asarray(influences, dtype=np.int64)
    w = np.asarray(weights, dtype=np.float64) / float(1 << weight_bits)
    used = inf >= 0
    k = inf[used]
    w2 = np.square(w[used])
    v = np.nonzero(used)[0]
    x2 = np.square(np.asarray(q1, dtype=np.float64)[v] - np.asarray(centroids, dtype=np.float64)[k])
    S = np.empty((K, 12))
    lin = np.stack([np.bincount(k, w2 * x2[:, j], minlength=K) for j in range(3)], axis=1)
    S[:, :9] = np.tile(lin, 3) / float(4 ** bl)
    S[:, 9:] = np.bincount(k, w2, minlength=K)[:, None] / float(4 ** bt)
    return S


@_inline
def _round(x):
    """Round half away from zero, as :func:`famc.encoder.transforms.quantise_transforms`."""
    m = np.int64(np.floor(abs(x) + 0.5))
    return -m if x < 0 else m


@_inline
def _price(ctx, scratch, acc, st, data, out, trace, res, parent, n, k, e, r):
    """Cost of ``r`` as ``r[n][k][e]`` (fixed point) from the live states ``ctx``, left unchanged.

    The walk's own element on a copy of the states (a few hundred bytes): the TU
    prefix's later bins share a context, so the states must evolve within the
    element to price it exactly.
    """
    for i in range(ctx.shape[0]):
        scratch[i] = ctx[i]
    acc[sink.A_COST] = 0
    tk.code_residual(sink.SINK_COUNT, st, data, out, scratch, acc, trace, res, parent, n, k, e, r, 0)
    return acc[sink.A_COST]


@_inline
def _candidate(r0, i, pred, top):
    """Candidate i of a residual rounded to r0: r0, one step towards zero, zero; each kept
    within ``|pred + r| <= top`` (7.4.3.4)."""
    r = r0 if i == 0 else (r0 - np.sign(r0) if i == 1 else 0)
    return min(max(pred + r, -top), top) - pred


@_inline
def _next_least(ctx, scratch, acc, st, data, out, trace, tq, res, ident, modes, weights, parent, target, S,
                lam_fixed, limits, n, k, e):
    """The least ``J`` of entry (n, k, e) with the frames before it as they stand now (its parent's
    residual at frame n, not chosen yet, counts as zero, and its parent's value is the rounded
    target :func:`_closed_loop` put there; the states are those of frame n − 1's entry, close
    enough for a look-ahead)."""
    pred = tk.full_prediction(tq, ident, parent, n, k, e, modes, weights)
    d = target[n, k, e] - pred
    r0 = _round(d)
    best_j, last = np.inf, -(1 << 62)
    for i in range(3):
        r = _candidate(r0, i, pred, limits[e])
        if r == last:
            continue
        last = r
        j = S[k, e] * (r - d) ** 2 + lam_fixed * _price(ctx, scratch, acc, st, data, out, trace, res,
                                                        parent, n, k, e, r)
        best_j = min(best_j, j)
    return best_j


@_inline
def _choose(ctx, scratch, acc, st, data, out, trace, tq, res, ident, modes, weights, parent, target, S,
            lam_fixed, limits, n, k, e):
    """The residual of entry (n, k, e) of least ``J = S · (r − d)² + λ · bits(r)`` (d = x* − pred)
    plus the least J of the same entry one frame later given r: a residual left uncorrected
    shifts the next prediction (by up to twice itself with extrapolation), which a choice of
    this frame alone would not see; the zeros it favours then drift off the target.  The
    prediction is the decoder's (7.4.3.2), the parent's value at frame n already chosen."""
    pred = tk.full_prediction(tq, ident, parent, n, k, e, modes, weights)
    d = target[n, k, e] - pred
    r0 = _round(d)
    best, best_j, last = 0, np.inf, -(1 << 62)
    for i in range(3):
        r = _candidate(r0, i, pred, limits[e])
        if r == last:                 # r0 = 0 or ±1: the same candidate again
            continue
        last = r
        j = S[k, e] * (r - d) ** 2 + lam_fixed * _price(ctx, scratch, acc, st, data, out, trace, res,
                                                        parent, n, k, e, r)
        if n + 1 < tq.shape[0]:
            res[n, k, e] = r
            tq[n, k, e] = pred + r
            j += _next_least(ctx, scratch, acc, st, data, out, trace, tq, res, ident, modes, weights,
                             parent, target, S, lam_fixed, limits, n + 1, k, e)
        if j < best_j:
            best, best_j = r, j
    res[n, k, e] = best
    tq[n, k, e] = pred + best
    return best


@cabac_jit
def _closed_loop(target, ident, modes, weights, parent, S, lam, limits, tq, res, ctx, scratch, acc, st, data,
                 out, trace, class_bits, entries):
    """Choose ``tq`` frame by frame, entry by entry in coding order, for the entries ``entries``
    (increasing) of every part, the others left 0; ``class_bits`` (3,) gets the chosen
    residuals' cost (fixed point) per parameter class as the counting sink charges it, the
    states in ``ctx`` advanced."""
    lam_fixed = lam / sink.ONE_BIT
    for n in range(tq.shape[0]):
        if n + 1 < tq.shape[0]:
            # The look-ahead's parent values at frame n + 1 (7.4.3.2 predicts from them), not
            # chosen yet: their rounded targets, replaced by the choices when frame n + 1 comes.
            for k in range(tq.shape[1]):
                for e in entries:
                    tq[n + 1, k, e] = min(max(_round(target[n + 1, k, e]), -limits[e]), limits[e])
        for k in range(tq.shape[1]):
            for e in entries:
                r = _choose(ctx, scratch, acc, st, data, out, trace, tq, res, ident, modes, weights, parent,
                            target, S, lam_fixed, limits, n, k, e)
                acc[sink.A_COST] = 0      # advance the live states by the value chosen
                tk.code_residual(sink.SINK_COUNT, st, data, out, ctx, acc, trace, res, parent,
                                 n, k, e, r, 0)
                class_bits[tk.param_class(e)] += acc[sink.A_COST]


def closed_loop(target: np.ndarray, ident: np.ndarray, modes: np.ndarray, parent: np.ndarray,
                S: np.ndarray, lam: float, limits: np.ndarray,
                weights: np.ndarray | None = None,
                classes: tuple[int, ...] = ALL_CLASSES) -> tuple[np.ndarray, np.ndarray]:
    """``(tq, bits of its residuals per parameter class (3,))``: the RD choice of every entry of
    ``target`` (N, K, 12) float under ``modes`` and ``parent_innovation_weight`` ``weights``
    (None: 0), priced from the states of a block whose ``segment_transforms`` start with
    :data:`PRE_CTX_STATE`.  Only the entries of the parameter classes ``classes`` are chosen
    (the others' columns and bits 0): each class's come out the same either way, since an
    entry is predicted from the same entry only and each class has contexts of its own
    (7.4.3.2, 7.4.3.3).

    The states start as the coder's: the transforms open the segment's CABAC
    block on contexts of their own (7.4, 9.2.1), and the mode and weight bins that
    precede the values use other contexts again, so they change no price.
    """
    target = np.ascontiguousarray(target, dtype=np.float64)
    w = np.zeros(tk.NUM_CLASSES, dtype=np.int64) if weights is None else weights
    ints = [np.ascontiguousarray(a, dtype=np.int64) for a in (ident, modes, w, parent)]
    tq = np.zeros(target.shape, dtype=np.int64)
    ctx = en.init_contexts(PRE_CTX_STATE)
    st, data, out = sink.count_state()
    class_bits = np.zeros(tk.NUM_CLASSES, dtype=np.int64)
    # trace None: the walk's element function is compiled without its trace code.
    _closed_loop(target, *ints, np.ascontiguousarray(S, dtype=np.float64), float(lam),
                 np.ascontiguousarray(limits, dtype=np.int64), tq, np.zeros_like(tq), ctx,
                 np.empty_like(ctx), sink.new_accumulator(meter=True), st, data, out, None, class_bits,
                 _entries(classes))
    return tq, class_bits / sink.ONE_BIT


def _entries(classes: tuple[int, ...]) -> np.ndarray:
    """The entries e (increasing) of the parameter classes ``classes``."""
    return np.flatnonzero(np.isin(ENTRY_CLASS, np.asarray(classes, dtype=np.int64))).astype(np.int64)


def choose_weights(target: np.ndarray, ident: np.ndarray, modes: np.ndarray, parent: np.ndarray,
                   S: np.ndarray, lam: float, limits: np.ndarray,
                   candidates: tuple[int, ...] = WEIGHT_CANDIDATES,
                   classes: tuple[int, ...] = ALL_CLASSES) -> tuple[np.ndarray, np.ndarray]:
    """``(tq, parent_innovation_weight)``: per parameter class the weight of least
    ``Σ S·err² + λ·bits`` over the class's entries, each candidate in the closed loop.

    The classes are independent in the closed loop: an entry's prediction uses the
    same entry of the same and the parent part (7.4.3.2), its contexts are its
    class's own (7.4.3.3), so the entries of class c come out the same whatever the
    other classes' weights.  One closed loop per candidate weight, all classes at
    once, then the winner of each class, is the closed loop of the winning weights
    (the tests hold them equal).  The weight 0 is always a candidate: no class can
    cost more than the temporal prediction alone by this criterion.  Only the classes
    ``classes`` are chosen (the others' columns and weights 0, as :func:`closed_loop`).
    """
    best_j = np.full(tk.NUM_CLASSES, np.inf)
    tq = np.zeros(target.shape, dtype=np.int64)
    weights = np.zeros(tk.NUM_CLASSES, dtype=np.int64)
    for w in candidates:
        got, bits = closed_loop(target, ident, modes, parent, S, lam, limits,
                                np.full(tk.NUM_CLASSES, w, dtype=np.int64), classes)
        err = np.asarray(S, dtype=np.float64)[None] * np.square(got - target)
        for c in classes:
            cols = _CLASS_COLUMNS[c]
            j = float(err[..., cols].sum()) + lam * float(bits[c])
            if j < best_j[c]:        # ties: the smaller weight, tried first
                best_j[c] = j
                weights[c] = w
                tq[..., cols] = got[..., cols]
    return tq, weights


def rdo_quantise(A_scaled: np.ndarray, ident: np.ndarray, S: np.ndarray, lam: float,
                 bl: int, bt: int, parent: np.ndarray | None = None,
                 candidates: tuple[int, ...] | None = None,
                 classes: tuple[int, ...] = ALL_CLASSES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(tq, modes, weights)``: a segment's ``tq`` (N, K, 12) int64 chosen for least
    ``Σ S·err² + λ·bits`` and the ``transform_pred_mode`` and ``parent_innovation_weight`` (3,)
    it was chosen under, which the writer must code.

    ``A_scaled`` are the fitted transforms in quantiser units (linear × 2^bl,
    translation × 2^bt), ``ident`` the segment's identity transforms (8.3),
    ``S`` from :func:`sensitivities` at the same (bl, bt), ``parent`` the part
    tree of the contexts (7.4.3.1, :func:`famc.bitstream.transform_coding.part_parents`;
    without it the chain ``k − 1``, the tree of parts that touch no lower part).
    The modes are :func:`choose_modes` of the plainly rounded fit: the closed loop
    predicts with them, so coding other modes would price residuals it never chose.
    The weights are :func:`choose_weights` over ``candidates`` (default
    :data:`WEIGHT_CANDIDATES`, read at the call: benchmarks/ablation.py sets it to ``(0,)``,
    the temporal prediction alone).  ``λ = 0`` gives the plain rounding, with the weights 0.
    With ``classes`` only those classes are chosen (the others' columns and weights 0; the
    modes are every class's): a caller that has a class's choice from another call with the
    same inputs for it (the translations do not depend on ``bl``) merges the two.
    """
    target = np.asarray(A_scaled, dtype=np.float64)
    lin_max, tr_max = transform_limits(bl, bt)
    limits = np.array([lin_max] * 9 + [tr_max] * 3, dtype=np.int64)
    plain = np.clip(np.sign(target) * np.floor(np.abs(target) + 0.5), -limits, limits).astype(np.int64)
    modes = choose_modes(plain, ident)
    if lam <= 0.0:
        return plain, modes, np.zeros(tk.NUM_CLASSES, dtype=np.int64)
    K = target.shape[1]
    tree = np.arange(K, dtype=np.int64) - 1 if parent is None else np.asarray(parent, dtype=np.int64)
    tq, weights = choose_weights(target, ident, modes, tree, S, lam, limits,
                                 WEIGHT_CANDIDATES if candidates is None else candidates, classes)
    return tq, modes, weights


# numba checks only this file's source; the walk and the sinks it inlines live elsewhere.
_cache = getattr(getattr(_closed_loop, "_cache", None), "cache_path", None)
if _cache:
    jitcache.refresh(Path(_cache), (Path(__file__).resolve(), Path(tk.__file__).resolve(),
                                    *jitcache.CABAC_SOURCES),
                     modules=("transform_rdo",), stamp_name="famc-transform_rdo-sources.sha256")
