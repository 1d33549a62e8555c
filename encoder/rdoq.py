"""Rate–distortion optimised quantisation (RDOQ) of a segment's residual DCT coefficients.

Informative (encoder only): any levels within the range of 7.4.2 are a legal
stream, so the encoder may choose, per coefficient, the level that minimises
``J = D + λ·R`` instead of the dead-zone quantiser's.

* **Distortion** is measured in the coefficient domain: the temporal DCT is
  orthonormal (eq. 10) and the normative inverse (8.5) is its rounding, so the
  squared error of the reconstructed residual is, up to that rounding,
  ``Σ (|c| − |level|·Δ)²`` with Δ = residual_qstep / 16 grid units.
* **Rate** follows the residual syntax and contexts of docs/residuals.md
  (7.4.2, 9.6): each decision is priced with the bits its bins would cost in
  the contexts the coder will select — from the already-decided levels of the
  previous frequency and of the mesh neighbours coded before, exactly as
  :mod:`famc.bitstream.residual_kernels` computes them.  A bin costs
  ``−log2 p`` with ``p`` the probability of the context's *current adaptive
  state*: the decisions are made in coding order, so the encoder's context
  states at each decision are known exactly, and every decided bin advances
  them as the engine will (9.3.3.2).  A fixed table (e.g. the bin statistics of
  the dead-zone levels, :func:`bin_costs`) can be given instead; it saves about
  as much (within ±1 % of the residual rate on the test animations,
  ``benchmarks/rdoq.py --residual-only``) but needs a first pass.
* **Decisions** (one sequential pass in coding order, numba): per coefficient
  the rounded level ``l``, ``l − 1`` or 0; per vertex all-zero (one
  ``vertex_sig_flag`` of 0) against the best significant pattern (with the
  inferred z flag of 7.4.2); per frequency the whole band zero (one
  ``band_sig_flag`` of 0) against the coded band.
* **λ** = :data:`LAMBDA_SCALE` · Δ² (λ ∝ Δ² as in H.264/HEVC RDOQ): all costs
  are computed in units of Δ², so the decisions depend on the constant alone.
  Measured with benchmarks/rdoq.py: the residual rate at equal residual error
  (``--residual-only``: steps ×0.5…×2 of the qp-30 step) is best at 0.10–0.12
  and within 2 % of that at 0.15; the whole stream's rate ratio on/off at equal
  KG error (qp 24/30/36, ``--sweep``), mean of the four test animations, is
  0.990 / 0.971 / 0.962 at 0.06 / 0.10 / 0.15 (0.958 / 0.950 / 0.948 at
  0.12 / 0.16 / 0.22 on an earlier state of the encoder, where cow lost at 0.22).
  The whole stream's optimum lies above the residual's own.  (The transforms'
  RD quantiser, :mod:`famc.encoder.transform_rdo`, measures best at a far
  smaller constant, 0.01: its distortion counts only the error a coarser
  transform leaves on the part's vertices, not the residual bits it costs later.)
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from numba import njit

from famc.bitstream import residual_kernels as rk
from famc.bitstream.cabac import jitcache
from famc.bitstream.cabac.engine import init_contexts
from famc.bitstream.cabac.tables import PACKED_NEXT_LPS, PACKED_NEXT_MPS, RANGE_TAB_LPS
from famc.bitstream.dct import COEFF_FRAC_BITS
from famc.bitstream.residual_coding import ResidualCodec, lower_neighbours
from famc.bitstream.residual_kernels import (CTX_BAND_SIG, CTX_COEFF_SIG, CTX_GT1, CTX_REM, CTX_VERTEX_SIG,
                                             MAX_LEVEL, NUM_CONTEXTS, REM_CTX_PER_CLASS, REM_UCOFF)

# The contexts' selection functions of the normative kernels: the rate model must
# select the very contexts the coder will (private helpers, used read-only).
_band_class = rk.band_class
_coeff_class = rk._coeff_class
_rem_order = rk._rem_order
_vertex_context = rk.vertex_context
_sign_context = rk._sign_context
_NCC = rk.NUM_COEFF_CLASSES

#: λ / Δ²: the Lagrange multiplier relative to the squared quantiser step (measured,
#: module docstring).  High-rate theory of a uniform quantiser gives 2·ln2/12 ≈ 0.116.
LAMBDA_SCALE = 0.15
#: Probabilities of the rate model are clipped to those the CABAC engine can
#: represent (its most skewed state has p_LPS ≈ 0.019, docs/cabac.md 9.2.2).
_P_MIN = 0.019
#: Krichevsky–Trofimov prior of the bin counts: an unseen context costs 1 bit a bin.
_PRIOR = 0.5


def _state_bits() -> np.ndarray:
    """Bits of a bin 0 / 1 coded with each packed context state ``(pStateIdx << 1) | valMPS``.

    p_LPS of a state is rangeTabLPS over the middle of each quarter of codIRange
    (256..511), averaged over the four quarters (9.3.3.2).
    """
    mid = 256 + 64 * np.arange(4) + 31.5
    p_lps = (RANGE_TAB_LPS[:64].astype(np.float64) / mid[None, :]).mean(axis=1)
    packed = np.arange(128)
    p = p_lps[packed >> 1]
    mps = packed & 1
    bits = np.empty((128, 2))
    bits[packed, mps] = -np.log2(1.0 - p)
    bits[packed, 1 - mps] = -np.log2(p)
    return bits


_STATE_BITS = _state_bits()


# ----------------------------------------------------------------------------- statistics --

@njit(cache=True)
def _egk_bits(value, k):
    """Bypass bins of an EGk code of ``value`` (9.5.4): prefix ones, the stop bin, k bits."""
    bits = 1 + k
    while value >= (1 << k):
        value -= 1 << k
        k += 1
        bits += 2
    return bits


@njit(cache=True)
def _count_tu(counts, base, value):
    """Bins of the TU prefix of coeff_abs_level_minus2 (cMax = uCoff, 2 contexts, 9.5.3)."""
    u = min(value, REM_UCOFF)
    for i in range(u):
        counts[base + min(i, REM_CTX_PER_CLASS - 1), 1] += 1
    if u < REM_UCOFF:
        counts[base + min(u, REM_CTX_PER_CLASS - 1), 0] += 1


@njit(cache=True)
def _count_bins(levels, nbr_ptr, nbr_idx, tpl, counts):
    """Add to ``counts[ctx, bin]`` every context-coded bin ``encode_levels`` would code.

    Returns the number of bypass bins (EGk suffixes).  The walk, the
    inferences and the context selection are those of
    :func:`famc.bitstream.residual_kernels.encode_levels` (7.4.2, Table 9-6).
    """
    N, V = levels.shape[0], levels.shape[1]
    bypass = 0
    prev_band = 0
    for k in range(N):
        bc = _band_class(k)
        sig = 0
        for v in range(V):
            if levels[k, v, 0] != 0 or levels[k, v, 1] != 0 or levels[k, v, 2] != 0:
                sig = 1
                break
        counts[CTX_BAND_SIG + 2 * bc + prev_band, sig] += 1
        prev_band = sig
        if sig == 0:
            continue
        nsigv = 0
        for v in range(V):
            vs = 1 if (levels[k, v, 0] != 0 or levels[k, v, 1] != 0 or levels[k, v, 2] != 0) else 0
            vcls = _vertex_context(levels, k, v, nbr_ptr, nbr_idx, tpl)
            if v < V - 1 or nsigv > 0:
                counts[CTX_VERTEX_SIG + 6 * bc + vcls, vs] += 1
            if vs == 0:
                continue
            nsigv += 1
            ncoded = 0
            for c in range(3):
                m = abs(levels[k, v, c])
                a, b, nb = tpl[4 + c], tpl[c], tpl[3]
                cc = _coeff_class(a, b, nb)
                if c < 2 or ncoded > 0:
                    counts[CTX_COEFF_SIG + _NCC * bc + cc, 1 if m > 0 else 0] += 1
                if m == 0:
                    continue
                ncoded += 1
                counts[CTX_GT1 + _NCC * bc + cc, 1 if m > 1 else 0] += 1
                if m > 1:
                    _count_tu(counts, CTX_REM + REM_CTX_PER_CLASS * bc, m - 2)
                    if m - 2 >= REM_UCOFF:
                        bypass += _egk_bits(m - 2 - REM_UCOFF, _rem_order(a, b, nb))
                counts[_sign_context(levels, k, v, c, tpl), 1 if levels[k, v, c] < 0 else 0] += 1
    return bypass


def bin_costs(levels: np.ndarray, nbr_ptr: np.ndarray, nbr_idx: np.ndarray) -> np.ndarray:
    """Bits of a bin 0 / 1 in each residual context, ``(NUM_CONTEXTS, 2)`` float64.

    From the bin counts of coding ``levels`` (9.6 contexts), with a
    Krichevsky–Trofimov prior and the engine's probability range.
    """
    counts = np.zeros((NUM_CONTEXTS, 2), dtype=np.int64)
    _count_bins(np.ascontiguousarray(levels, dtype=np.int64), nbr_ptr, nbr_idx, rk.new_template(), counts)
    p1 = (counts[:, 1] + _PRIOR) / (counts.sum(axis=1) + 2 * _PRIOR)
    p1 = np.clip(p1, _P_MIN, 1.0 - _P_MIN)
    return -np.log2(np.stack([1.0 - p1, p1], axis=1))


# ------------------------------------------------------------------------------ decisions --

@njit(cache=True)
def _magnitude_bits(m, cost, bc, cc, krem):
    """Bits of a non-zero |level| ``m`` after its coeff_sig_flag: gt1, remainder, sign (9.6).

    The sign is priced at one bit: RDOQ chooses magnitudes, never signs, and a
    sign context's state hardly depends on the magnitudes chosen.
    """
    g = CTX_GT1 + _NCC * bc + cc
    if m == 1:
        return cost[g, 0] + 1.0
    bits = cost[g, 1] + 1.0
    base = CTX_REM + REM_CTX_PER_CLASS * bc
    u = min(m - 2, REM_UCOFF)
    if u > 0:
        bits += cost[base, 1] + (u - 1) * cost[base + 1, 1]
    if u < REM_UCOFF:
        bits += cost[base + min(u, 1), 0]
    else:
        bits += _egk_bits(m - 2 - REM_UCOFF, krem)
    return bits


@njit(cache=True)
def _best_nonzero(x, cost, bc, cc, krem, kappa):
    """(J, m) of the best non-zero level for |c|/Δ = x among round(x) and round(x) − 1.

    J excludes the coeff_sig_flag.  Ties keep the rounded level (λ = 0 is rounding).
    """
    lr = min(max(int(np.floor(x + 0.5)), 1), MAX_LEVEL)
    best_m = lr
    best_j = (x - lr) ** 2 + kappa * _magnitude_bits(lr, cost, bc, cc, krem)
    if lr > 1:
        j = (x - (lr - 1)) ** 2 + kappa * _magnitude_bits(lr - 1, cost, bc, cc, krem)
        if j < best_j:
            best_j, best_m = j, lr - 1
    return best_j, best_m


@njit(cache=True)
def _vertex_choice(x, k, v, cost, bc, tpl, kappa, fs, ms):
    """Best significant pattern of vertex v at frequency k: its cost, its levels in ms[0:3].

    The cost (units of Δ², without the vertex_sig_flag) of the vertex coded
    significant; ``tpl`` holds its context template.  Patterns: each of x, y
    zero or not; z free, except that with x = y = 0 its flag is inferred and it
    must be non-zero (7.4.2).  ``fs`` (9,) and ``ms`` (6,) are scratch.
    """
    for c in range(3):
        a, b, nb = tpl[4 + c], tpl[c], tpl[3]
        cc = _coeff_class(a, b, nb)
        s = CTX_COEFF_SIG + _NCC * bc + cc
        xc = x[k, v, c]
        fs[c] = xc * xc + kappa * cost[s, 0]                    # zero level, its flag 0
        fs[3 + c] = kappa * cost[s, 1]                          # the flag 1 of a non-zero level
        fs[6 + c], ms[3 + c] = _best_nonzero(xc, cost, bc, cc, _rem_order(a, b, nb), kappa)
    best = np.inf
    for pattern in range(4):
        nz0, nz1 = pattern & 1, pattern >> 1
        j = (fs[6] + fs[3] if nz0 else fs[0]) + (fs[7] + fs[4] if nz1 else fs[1])
        if nz0 or nz1:
            nz2 = 1 if fs[8] + fs[5] < fs[2] else 0
            j += fs[8] + fs[5] if nz2 else fs[2]
        else:
            nz2 = 1
            j += fs[8]
        if j < best:
            best = j
            ms[0] = ms[3] if nz0 else 0
            ms[1] = ms[4] if nz1 else 0
            ms[2] = ms[5] if nz2 else 0
    return best


@njit(cache=True)
def _update(ctx, cost, bits, i, b):
    """Adapt context ``i`` to bin ``b`` as the engine does (9.3.3.2) and re-price it."""
    s = ctx[i]
    ctx[i] = PACKED_NEXT_MPS[s] if b == (s & 1) else PACKED_NEXT_LPS[s]
    cost[i, 0] = bits[ctx[i], 0]
    cost[i, 1] = bits[ctx[i], 1]


@njit(cache=True)
def _commit_vertex(levels, k, v, bc, tpl, ctx, cost, bits):
    """Adapt the contexts to the coefficient bins of significant vertex v (7.4.2 order)."""
    ncoded = 0
    for c in range(3):
        m = levels[k, v, c]
        cc = _coeff_class(tpl[4 + c], tpl[c], tpl[3])
        if c < 2 or ncoded > 0:
            _update(ctx, cost, bits, CTX_COEFF_SIG + _NCC * bc + cc, 1 if m > 0 else 0)
        if m == 0:
            continue
        ncoded += 1
        _update(ctx, cost, bits, CTX_GT1 + _NCC * bc + cc, 1 if m > 1 else 0)
        if m > 1:
            base = CTX_REM + REM_CTX_PER_CLASS * bc
            u = min(m - 2, REM_UCOFF)
            for t in range(u):
                _update(ctx, cost, bits, base + min(t, REM_CTX_PER_CLASS - 1), 1)
            if u < REM_UCOFF:
                _update(ctx, cost, bits, base + min(u, REM_CTX_PER_CLASS - 1), 0)


@njit(cache=True)
def _decide(x, cost, kappa, nbr_ptr, nbr_idx, tpl, levels, ctx, bits, adaptive):
    """Magnitudes (N, V, 3) minimising Σ (x − m)² + κ·bits, greedily in coding order.

    ``x`` = |c| / Δ; ``levels`` (zeroed) receives the magnitudes.  Each vertex is
    decided with the contexts of the levels decided before it, as the coder
    will see them; a band is zeroed when that is cheaper than coding it.  With
    ``adaptive``, ``ctx`` (the coder's initial context states) follows every
    decided bin and ``cost`` holds the bits ``bits[state]`` of the current states;
    else ``cost`` is a fixed table.
    """
    N, V = x.shape[0], x.shape[1]
    fs = np.zeros(9)
    ms = np.zeros(6, dtype=np.int64)
    ctx_band = ctx.copy()
    cost_band = cost.copy()
    prev_band = 0
    for k in range(N):
        bc = _band_class(k)
        band = CTX_BAND_SIG + 2 * bc + prev_band
        j_coded = kappa * cost[band, 1]
        j_zero = kappa * cost[band, 0]
        if adaptive:
            ctx_band[:] = ctx
            cost_band[:] = cost
            _update(ctx, cost, bits, band, 1)
        nsigv = 0
        for v in range(V):
            vcls = _vertex_context(levels, k, v, nbr_ptr, nbr_idx, tpl)
            vctx = CTX_VERTEX_SIG + 6 * bc + vcls
            j0 = x[k, v, 0] ** 2 + x[k, v, 1] ** 2 + x[k, v, 2] ** 2
            j_zero += j0
            flag = v < V - 1 or nsigv > 0
            if flag and x[k, v, 0] < 0.5 and x[k, v, 1] < 0.5 and x[k, v, 2] < 0.5:
                # Rounding zeroes it and any non-zero level adds distortion: no search
                # (most vertices of most bands; it leaves λ = 0 exact).
                j_coded += j0 + kappa * cost[vctx, 0]
                if adaptive:
                    _update(ctx, cost, bits, vctx, 0)
                continue
            j_sig = _vertex_choice(x, k, v, cost, bc, tpl, kappa, fs, ms)
            if flag:
                j_sig += kappa * cost[vctx, 1]
                j0 += kappa * cost[vctx, 0]
            else:
                j0 = np.inf       # flag inferred 1: the zero band is the alternative
            if j0 < j_sig:
                j_coded += j0
                if adaptive:
                    _update(ctx, cost, bits, vctx, 0)
                continue
            j_coded += j_sig
            nsigv += 1
            levels[k, v, 0] = ms[0]
            levels[k, v, 1] = ms[1]
            levels[k, v, 2] = ms[2]
            if adaptive:
                if flag:
                    _update(ctx, cost, bits, vctx, 1)
                _commit_vertex(levels, k, v, bc, tpl, ctx, cost, bits)
        if nsigv > 0 and j_zero < j_coded:
            levels[k] = 0
            nsigv = 0
            if adaptive:
                ctx[:] = ctx_band
                cost[:] = cost_band
                _update(ctx, cost, bits, band, 0)
        prev_band = 1 if nsigv > 0 else 0


# Numba checks a cached kernel against this file only, but the kernels inline the
# context selection of residual_kernels.py and the engine's state tables: drop our
# cache files when any of them changed.
_probe_path = getattr(getattr(_count_bins, "_cache", None), "cache_path", None)
if _probe_path:
    jitcache.refresh(Path(_probe_path), (Path(__file__).resolve(), Path(rk.__file__).resolve(),
                                         *jitcache.CABAC_SOURCES),
                     modules=(Path(__file__).stem,), stamp_name="famc-encoder-rdoq-sources.sha256")


def rdoq_levels(coeffs: np.ndarray, qstep: int, faces: np.ndarray | None, kappa: float | None = None,
                prices: np.ndarray | None = None) -> np.ndarray:
    """RDOQ levels (N, V, 3) int64 of the coefficients ``coeffs`` (grid units) at ``qstep``.

    ``faces`` are the MESH faces (the neighbour contexts); ``kappa`` is λ/Δ²
    (default :data:`LAMBDA_SCALE`; 0 gives plain rounding).  The bins are priced
    with the coder's adaptive context states along the coding order, or, given
    ``prices`` (NUM_CONTEXTS, 2) bits (e.g. :func:`bin_costs` of the dead-zone
    levels), with that fixed table.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    N, V, _ = c.shape
    kappa = LAMBDA_SCALE if kappa is None else float(kappa)
    if not (np.isfinite(kappa) and kappa >= 0):
        raise ValueError(f"kappa must be a non-negative number, got {kappa!r}")
    ptr, idx = lower_neighbours(faces, V)
    x = np.ascontiguousarray(np.abs(c) * ((1 << COEFF_FRAC_BITS) / qstep))
    ctx = init_contexts(ResidualCodec(0).pre_ctx_state)
    adaptive = prices is None
    cost = _STATE_BITS[ctx] if adaptive else np.array(prices, dtype=np.float64)
    if cost.shape != (NUM_CONTEXTS, 2):
        raise ValueError(f"prices must be ({NUM_CONTEXTS}, 2) bits, got shape {cost.shape}")
    mags = np.zeros((N, V, 3), dtype=np.int64)
    _decide(x, cost, kappa, ptr, idx, rk.new_template(), mags, ctx, _STATE_BITS, adaptive)
    return np.where(c < 0, -mags, mags)


def model_cost(coeffs: np.ndarray, qstep: int, levels: np.ndarray, cost: np.ndarray,
               faces: np.ndarray | None, kappa: float | None = None) -> float:
    """``J / Δ²`` of ``levels`` under the rate model ``cost`` (bits per bin per context).

    Distortion in units of Δ² plus κ times the modelled bits (context bins from
    ``cost``, bypass bins 1 bit): the objective :func:`rdoq_levels` minimises.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    kappa = LAMBDA_SCALE if kappa is None else float(kappa)
    x = np.abs(c) * ((1 << COEFF_FRAC_BITS) / qstep)
    L = np.asarray(levels, dtype=np.int64)
    dist = float(np.square(x - np.abs(L)).sum())
    ptr, idx = lower_neighbours(faces, c.shape[1])
    counts = np.zeros((NUM_CONTEXTS, 2), dtype=np.int64)
    bypass = _count_bins(np.ascontiguousarray(L), ptr, idx, rk.new_template(), counts)
    return dist + kappa * (float((counts * cost).sum()) + bypass)


__all__ = ["LAMBDA_SCALE", "bin_costs", "rdoq_levels", "model_cost"]
