"""Rate–distortion optimised quantisation of the per-part transforms along time (non-normative).

The transforms are most of a famc stream (57–87 % of the bits on the test
animations), and their least-squares fits jitter from frame to frame by more
than the rate can afford: rounding each frame's fit on its own codes that
jitter at full precision.  This quantiser instead chooses, frame by frame in
closed loop with the normative temporal prediction
(:func:`famc.bitstream.transform_coding.predict_frame`, 7.4.3.2), the residual
``r`` of every (part, entry) that minimises

    J(r) = S[k, e] · (pred + r − x*)² + λ · bits(r)

where ``x*`` is the fitted entry in quantiser units, ``S[k, e]`` the squared
grid error one unit of that entry causes on the part's vertices (through the
skinning weights, :func:`sensitivities`), and ``bits(r)`` the cost of ``r``
in the transform coder's binarisation with adaptive statistics measured on
the segment itself (:class:`RateModel`).  Candidates are the rounded residual,
one step towards zero, and zero.  λ is in squared grid units per bit, tied to
the residual quantiser step (``λ = c · Δ²``; ``c`` is the encoder option
``transform_lambda``, measured in docs/codec.md).

What a coarse transform loses the residual coder can still correct, so this is
the transform half of one rate–distortion trade-off, not a separate one.
"""
from __future__ import annotations

import numpy as np

from famc.bitstream import transform_kernels as tk
from famc.bitstream.transform_coding import (ENTRY_CLASS, choose_modes, predict_frame, transform_limits,
                                            transform_residuals)

__all__ = ["sensitivities", "RateModel", "rdo_quantise"]
#: Prefix values counted separately by the rate model (TU bins up to uCoff, then an escape).
_PREFIX_BINS = tk.PREFIX_UCOFF + 1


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


def _bit_length(a: np.ndarray) -> np.ndarray:
    """Bits of each a >= 0 (0 for 0), as in the kernels' context derivation (7.4.3.3)."""
    out = np.zeros(a.shape, dtype=np.int64)
    nz = a > 0
    out[nz] = np.floor(np.log2(a[nz].astype(np.float64))).astype(np.int64) + 1
    return out


def _context_magnitudes(res: np.ndarray) -> np.ndarray:
    """7.4.3.3: ``a`` of every residual: the same parameter one frame earlier; at n = 0 the previous part's."""
    a = np.zeros_like(res)
    a[1:] = np.abs(res[:-1])
    a[0, 1:] = np.abs(res[0, :-1])
    return a


class RateModel:
    """Bits of a transform residual given its context, from counts on a set of residuals.

    The transform coder sends ``p = |r| >> kR`` with a TU prefix on the context
    set (class, ``Min(b, 5)``) and an EG0 escape beyond uCoff, ``kR`` bypass
    bits and a bypass sign (7.4.3.3).  The prefix's adaptive contexts are
    modelled by the empirical distribution of ``Min(p, uCoff)`` per context set
    (add-half smoothing); everything bypass-coded costs one bit per bin.
    """

    def __init__(self, residuals: np.ndarray) -> None:
        res = np.asarray(residuals, dtype=np.int64)
        b = _bit_length(_context_magnitudes(res))
        kr = np.maximum(0, b - tk.RICE_OFFSET)
        p = np.minimum(np.abs(res) >> kr, tk.PREFIX_UCOFF)
        cset = ENTRY_CLASS[None, None, :] * tk.NUM_MAG_SETS + np.minimum(b, tk.NUM_MAG_SETS - 1)
        counts = np.full((tk.NUM_CLASSES * tk.NUM_MAG_SETS, _PREFIX_BINS), 0.5)
        np.add.at(counts, (cset.ravel(), p.ravel()), 1.0)
        self.prefix_bits = -np.log2(counts / counts.sum(axis=1, keepdims=True))

    def bits(self, r: np.ndarray, a: np.ndarray, cls: np.ndarray) -> np.ndarray:
        """Estimated bits of residuals ``r`` with context magnitudes ``a`` and entry classes ``cls``."""
        b = _bit_length(a)
        kr = np.maximum(0, b - tk.RICE_OFFSET)
        mag = np.abs(r)
        p = mag >> kr
        cset = cls * tk.NUM_MAG_SETS + np.minimum(b, tk.NUM_MAG_SETS - 1)
        bits = self.prefix_bits[cset, np.minimum(p, tk.PREFIX_UCOFF)]
        esc = np.maximum(p - tk.PREFIX_UCOFF, 0)
        bits = bits + np.where(p >= tk.PREFIX_UCOFF, 2.0 * _bit_length(esc) + 1.0, 0.0)
        return bits + kr + (mag != 0)


def _round(x: np.ndarray) -> np.ndarray:
    """Round half away from zero, as :func:`famc.encoder.transforms.quantise_transforms`."""
    return (np.sign(x) * np.floor(np.abs(x) + 0.5)).astype(np.int64)


def _one_pass(target: np.ndarray, ident: np.ndarray, modes: np.ndarray, S: np.ndarray,
              lam: float, model: RateModel, limits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frame-by-frame closed-loop choice of ``tq``; returns (tq, residuals)."""
    N, K, _ = target.shape
    tq = np.zeros((N, K, 12), dtype=np.int64)
    res = np.zeros((N, K, 12), dtype=np.int64)
    cls = np.broadcast_to(ENTRY_CLASS, (K, 12))
    for n in range(N):
        pred = predict_frame(tq, n, ident, modes)
        d = target[n] - pred
        r0 = _round(d)
        cand = np.stack([r0, r0 - np.sign(r0), np.zeros_like(r0)])           # (3, K, 12)
        # Keep every candidate value in the coded range (7.4.3.4).
        cand = np.clip(pred + cand, -limits, limits) - pred
        if n > 0:
            a = np.abs(res[n - 1])
        else:   # the previous part's first-frame residual: take it from the rounded candidates
            a = np.zeros((K, 12), dtype=np.int64)
            a[1:] = np.abs(cand[0, :-1])
        J = S * np.square(cand - d) + lam * model.bits(cand, a, cls)
        pick = np.argmin(J, axis=0)
        r = np.take_along_axis(cand, pick[None], axis=0)[0]
        res[n] = r
        tq[n] = pred + r
    return tq, res


def rdo_quantise(A_scaled: np.ndarray, ident: np.ndarray, S: np.ndarray, lam: float,
                 bl: int, bt: int, passes: int = 1) -> np.ndarray:
    """``tq`` (N, K, 12) int64 of a segment chosen for least ``Σ S·err² + λ·bits``.

    ``A_scaled`` are the fitted transforms in quantiser units (linear × 2^bl,
    translation × 2^bt), ``ident`` the segment's identity transforms (8.3),
    ``S`` from :func:`sensitivities` at the same (bl, bt).  The prediction modes
    are those the transform coder picks for the plainly rounded fit; the rate
    model is re-estimated on each pass's residuals.  ``λ = 0`` gives the plain rounding.
    """
    target = np.asarray(A_scaled, dtype=np.float64)
    lin_max, tr_max = transform_limits(bl, bt)
    limits = np.array([lin_max] * 9 + [tr_max] * 3, dtype=np.int64)
    plain = np.clip(_round(target), -limits, limits)
    if lam <= 0.0:
        return plain
    modes = choose_modes(plain, ident)
    res = transform_residuals(plain, ident, modes)
    tq = plain
    for _ in range(passes):
        tq, res = _one_pass(target, ident, modes, S, lam, RateModel(res), limits)
    return tq
