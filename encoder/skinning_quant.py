"""From the fitted real-valued skinning model to the coded one (SKINNING_MODEL unit, 7.3).

The fit (:mod:`famc.encoder.skinning`) gives every vertex real weights over
its influence set; the bitstream codes integer weights in units of ``2^-W``
over the *normative* candidates θ(v) (:mod:`famc.bitstream.influences`), at
most ``max_influences - 1`` besides the vertex's own part, with the own weight
implied so that each row sums to ``2^W`` exactly (the affine constraint of
docs/skinning.md survives quantisation).  :func:`quantise_skinning`:

1. keeps, per vertex, the valid influences that lie in θ(v) (the encoder's
   ``influence_sets(PART_GRAPH)`` equals θ(v), so none should be lost; the
   count is :func:`outside_candidates`);
2. keeps the ``max_influences - 1`` largest of them by |weight|;
3. optionally refits the weights on the kept sets (least squares, eq. 7,
   through :func:`famc.encoder.skinning.fit_weights`) when given the frames;
4. rounds the non-own weights to ``round(ω · 2^W)``, clipped to the coded
   range ``|q| < 2^(W+3)``, drops those that round to 0, and derives the own
   weight ``2^W − Σ q``.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from famc.bitstream.cabac.coder import CabacEncoder
from famc.bitstream.influences import part_graph
from famc.bitstream.skinning_model import (INFLUENCES, LABELS, MAX_WEIGHT_BITS, PRE_CTX_STATE,
                                           WEIGHT_RANGE_BITS, SkinningModelPayload)
from famc.encoder.errors import InputError, OptionError
from famc.encoder.skinning import fit_weights

__all__ = ["quantise_skinning", "outside_candidates", "dequantised_weights", "coded_bits"]


def _check(labels: np.ndarray, num_parts: int, faces: np.ndarray, weights_real: np.ndarray,
           influence_parts: np.ndarray, valid: np.ndarray | None) -> tuple[np.ndarray, ...]:
    labels = np.asarray(labels)
    if labels.ndim != 1 or not np.issubdtype(labels.dtype, np.integer) or labels.size == 0:
        raise InputError(f"labels must be a non-empty (V,) integer array, got {labels.dtype} {labels.shape}")
    V, K = labels.size, int(num_parts)
    if K < 1 or labels.min() < 0 or labels.max() >= K:
        raise InputError(f"labels must lie in [0, {K - 1}] for {K} parts")
    empty = np.flatnonzero(np.bincount(labels, minlength=K) == 0)
    if empty.size:
        raise InputError(f"{empty.size} part(s) have no vertex (first: part {empty[0]}); "
                         "renumber the parts so that every part is used")
    faces = np.asarray(faces)
    if faces.size == 0:
        faces = np.zeros((0, 3), dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer) \
            or faces.min(initial=0) < 0 or faces.max(initial=0) >= V:
        raise InputError(f"faces must be a (T, 3) integer array indexing {V} vertices")
    parts = np.asarray(influence_parts)
    w = np.asarray(weights_real, dtype=np.float64)
    if parts.ndim != 2 or parts.shape[0] != V or parts.shape[1] < 1 or w.shape != parts.shape \
            or not np.issubdtype(parts.dtype, np.integer):
        raise InputError(f"influence_parts (integer) and weights_real must both be ({V}, L >= 1), "
                         f"got {parts.shape} and {w.shape}")
    if not np.isfinite(w).all():
        raise InputError("weights_real holds NaN or infinite values")
    if parts.max() >= K or parts.min() < -1:
        raise InputError(f"influence_parts must lie in [-1, {K - 1}]")
    if not np.array_equal(parts[:, 0], labels):
        raise InputError("column 0 of influence_parts must be each vertex's own part")
    if valid is None:
        # The fit pads with the own part (weight 0) or -1: neither is an influence.
        valid = parts >= 0
        valid[:, 1:] &= parts[:, 1:] != labels[:, None]
    else:
        valid = np.asarray(valid, dtype=bool)
        if valid.shape != parts.shape:
            raise InputError(f"valid must have the shape of influence_parts, {parts.shape}")
        valid = valid & (parts >= 0)
    valid[:, 0] = True
    return labels.astype(np.int64), faces.astype(np.int64), w, parts.astype(np.int64), valid


def _in_candidates(labels: np.ndarray, K: int, faces: np.ndarray, parts: np.ndarray) -> np.ndarray:
    """(V, L) bool: parts[v, l] is in θ(v) (8.2.2)."""
    ptr, cand = part_graph(faces, labels, K)
    row = np.repeat(np.arange(K, dtype=np.int64), np.diff(ptr))
    return np.isin(labels[:, None] * K + parts, row * K + cand)


def outside_candidates(labels: np.ndarray, num_parts: int, faces: np.ndarray,
                       influence_parts: np.ndarray, valid: np.ndarray | None = None) -> int:
    """How many valid non-own influences are not normative candidates θ(v)."""
    parts = np.asarray(influence_parts)
    labels, faces, _, parts, valid = _check(labels, num_parts, faces, np.zeros(parts.shape),
                                            parts, valid)
    inside = _in_candidates(labels, int(num_parts), faces, parts)
    return int((valid[:, 1:] & ~inside[:, 1:]).sum())


def _select(w: np.ndarray, keep: np.ndarray, m: int) -> np.ndarray:
    """Mask of the ``m`` largest |w| among ``keep`` in columns 1.. of each row."""
    mag = np.where(keep[:, 1:], np.abs(w[:, 1:]), -1.0)
    order = np.argsort(-mag, axis=1, kind="stable")
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(order.shape[1])[None, :].repeat(len(w), 0), axis=1)
    sel = np.zeros_like(keep)
    sel[:, 0] = True
    sel[:, 1:] = keep[:, 1:] & (rank < m)
    return sel


def quantise_skinning(labels: np.ndarray, num_parts: int, faces: np.ndarray,
                      weights_real: np.ndarray, influence_parts: np.ndarray, weight_bits: int,
                      max_influences: int, *, valid: np.ndarray | None = None,
                      frames: np.ndarray | None = None, X1: np.ndarray | None = None,
                      transforms: np.ndarray | None = None) -> dict[str, Any]:
    """The coded skinning model: the fields of :class:`SkinningModelPayload` but ``ctx``.

    ``SkinningModelPayload(ctx=ctx, **quantise_skinning(...))`` is the unit's payload.
    With ``weight_bits == 0`` or ``max_influences == 1`` the weights are not used
    and ``weights_real`` / ``influence_parts`` may be None.

    ``influence_parts`` / ``weights_real`` (V, L') are the fit's influences
    (own part in column 0; padding -1 or the own part, or marked by ``valid``)
    and real weights.  Given ``frames`` (F, V, 3), ``X1`` (V, 3) and
    ``transforms`` (K, F, 3, 4) the weights of the kept influences are refitted
    (affine least squares) before rounding.
    """
    if not 0 <= int(weight_bits) <= MAX_WEIGHT_BITS:
        raise OptionError(f"weight_bits must be 0..{MAX_WEIGHT_BITS}, got {weight_bits}")
    if int(max_influences) < 1:
        raise OptionError(f"max_influences must be >= 1, got {max_influences}")
    if int(weight_bits) == 0 or int(max_influences) == 1:
        influence_parts = np.asarray(labels)[:, None]
        weights_real, valid = np.ones(influence_parts.shape), None
    elif weights_real is None or influence_parts is None:
        raise InputError("weights_real and influence_parts are needed when weight_bits > 0 "
                         "and max_influences > 1")
    labels, faces, w, parts, valid = _check(labels, num_parts, faces, weights_real,
                                            influence_parts, valid)
    K, W, M = int(num_parts), int(weight_bits), int(max_influences)
    V = labels.size
    infl = np.full((V, M), -1, dtype=np.int64)
    infl[:, 0] = labels
    q = np.zeros((V, M), dtype=np.int64)
    if W == 0 or M == 1:
        q[:, 0] = 1 << W
        return dict(num_parts=K, weight_bits=W, max_influences=M, labels=labels,
                    influences=infl, weights=q)
    keep = valid & _in_candidates(labels, K, faces, parts)
    # A part listed twice counts once (its first column).
    dup = (parts[:, :, None] == parts[:, None, :]) & np.tri(parts.shape[1], k=-1, dtype=bool).T[None]
    keep &= ~(dup & keep[:, :, None]).any(axis=1)
    keep = _select(w, keep, M - 1)
    if frames is not None and X1 is not None and transforms is not None:
        w = fit_weights(frames, X1, transforms, (np.where(keep, parts, labels[:, None]), keep))
    lim = (1 << (W + WEIGHT_RANGE_BITS)) - 1
    qr = np.clip(np.round(w * (1 << W)), -lim, lim).astype(np.int64)
    keep[:, 1:] &= qr[:, 1:] != 0
    # Kept non-own influences in increasing part index, moved to the front.
    key = np.where(keep[:, 1:], parts[:, 1:], K + 1)
    order = np.argsort(key, axis=1, kind="stable")[:, :M - 1]
    n = order.shape[1]
    cols = np.take_along_axis(keep[:, 1:], order, axis=1)
    infl[:, 1:1 + n] = np.where(cols, np.take_along_axis(parts[:, 1:], order, axis=1), -1)
    q[:, 1:1 + n] = np.where(cols, np.take_along_axis(qr[:, 1:], order, axis=1), 0)
    q[:, 0] = (1 << W) - q[:, 1:].sum(axis=1)
    return dict(num_parts=K, weight_bits=W, max_influences=M, labels=labels,
                influences=infl, weights=q)


def dequantised_weights(s: SkinningModelPayload) -> tuple[np.ndarray, np.ndarray]:
    """(indices, weights) for :func:`famc.encoder.skinning.predict`: -1 -> own part, w / 2^W."""
    infl = np.asarray(s.influences, dtype=np.int64)
    idx = np.where(infl >= 0, infl, infl[:, :1])
    return idx, np.asarray(s.weights, dtype=np.float64) / float(1 << s.weight_bits)


def coded_bits(s: SkinningModelPayload) -> dict[str, int]:
    """Bits of ``part_labels`` and ``vertex_influences`` of ``s`` as coded (for measurements).

    The block is really coded (the 9 bits of its end are left out); ``LABELS.count``
    and ``INFLUENCES.count`` give the same from the counting sink without coding.
    """
    enc = CabacEncoder(PRE_CTX_STATE)
    LABELS.encode(enc, s, s.labels)
    label_bits = enc.bit_estimate()
    if s.weight_bits > 0:
        INFLUENCES.encode(enc, s, s.influences)
    return {"part_labels": label_bits - 9, "vertex_influences": enc.bit_estimate() - label_bits}
