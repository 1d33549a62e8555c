"""Rate–distortion optimised quantisation (RDOQ) of a segment's residual DCT coefficients.

Informative (encoder only): any levels within the range of 7.4.2 are a legal
stream, so the encoder may choose, per coefficient, the level that minimises
``J = D + λ·R`` instead of the dead-zone quantiser's.

* **Distortion** is measured in the coefficient domain: the temporal DCT is
  orthonormal (eq. 10) and the normative inverse (8.5) is its rounding, so the
  squared error of the reconstructed residual is, up to that rounding,
  ``Σ (|c| − |level|·Δ)²`` with Δ = residual_qstep / 16 grid units.
* **Rate** is priced by the coder itself: each candidate of a vertex is coded by
  the residual walk's own vertex step
  (:func:`famc.bitstream.residual_kernels.code_vertex`: its vertex_sig_flag, then
  every coefficient's flags, remainder and sign) through the counting sink, from
  the context states the coder will have there.  The decisions are made in
  coding order, so the levels that select those contexts (the previous
  frequency's, the mesh neighbours' coded before) and every state are final by
  then, and each decided vertex advances the live states as the coder will
  (9.3.3.2).  The rate model is the coder's walk and cannot drift from it.
* **Decisions** (one sequential pass in coding order, numba): per vertex, every
  combination of each coefficient's rounded level ``l``, ``l − 1`` and 0 (the
  all-zero one being the vertex's vertex_sig_flag of 0, unless that flag is
  inferred, 7.4.2); per frequency the whole band zero (one ``band_sig_flag`` of
  0) against the coded band.  A vertex whose coefficients all round to zero is
  left zero without a search (most vertices of most bands; it keeps λ = 0 exact).
* **λ** = :data:`LAMBDA_SCALE` · Δ² (λ ∝ Δ² as in H.264/HEVC RDOQ): all costs
  are computed in units of Δ², so the decisions depend on the constant alone.
  Measured with benchmarks/rdoq.py: the residual rate at equal residual error
  (``--residual-only``: steps ×0.5…×2 of the qp-30 step) is best at 0.10–0.12
  and within 2 % of that at 0.15; the whole stream's rate ratio on/off at equal
  KG error (qp 24/30/36, ``--sweep``), mean of the four test animations, is
  0.990 / 0.971 / 0.962 at 0.06 / 0.10 / 0.15 (measured with the former rate
  model, a copy of the syntax over bin counts, which priced signs at one bit).
  The whole stream's optimum lies above the residual's own.  (The transforms'
  RD quantiser, :mod:`famc.encoder.transform_rdo`, measures best at a far
  smaller constant, 0.01: its distortion counts only the error a coarser
  transform leaves on the part's vertices, not the residual bits it costs later.)
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from famc.bitstream import residual_kernels as rk
from famc.bitstream.cabac import jitcache, sink
from famc.bitstream.cabac.engine import cabac_jit, init_contexts
from famc.bitstream.dct import COEFF_FRAC_BITS
from famc.bitstream.residual_coding import ResidualCodec, lower_neighbours
from famc.bitstream.residual_kernels import MAX_LEVEL

#: λ / Δ²: the Lagrange multiplier relative to the squared quantiser step (measured,
#: module docstring).  High-rate theory of a uniform quantiser gives 2·ln2/12 ≈ 0.116.
LAMBDA_SCALE = 0.15


@cabac_jit
def _advance(ctx, acc, st, data, out, levels, k, v, vcls, inferred, tpl, info):
    """Code vertex v as ``levels[k, v]`` holds it with the walk's own step over the counting
    sink: the states ``ctx`` advance as the coder's will; returns its bits (fixed point)."""
    acc[sink.A_COST] = 0
    rk.code_vertex(sink.SINK_COUNT, st, data, out, ctx, acc, None, levels, k, v, vcls, inferred, 0, tpl, info)
    return acc[sink.A_COST]


@cabac_jit
def _price(ctx, scratch, acc, st, data, out, levels, k, v, vcls, inferred, tpl, info):
    """:func:`_advance` on a copy of the live states ``ctx``, which stay as they are (the copy,
    not a per-bin table: a coefficient's later bins may use a context its earlier ones advanced)."""
    for i in range(ctx.shape[0]):
        scratch[i] = ctx[i]
    return _advance(scratch, acc, st, data, out, levels, k, v, vcls, inferred, tpl, info)


@cabac_jit
def _band_flag(ctx, acc, st, data, out, sig, k, prev_band):
    """Advance the live states by band_sig_flag[k] = sig; returns its bits (fixed point)."""
    acc[sink.A_COST] = 0
    rk.code_band(sink.SINK_COUNT, st, data, out, ctx, acc, None, sig, k, prev_band, 0)
    return acc[sink.A_COST]


@cabac_jit
def _add(opts, n, m):
    """Append level m to the first n options unless it is among them; returns the new count."""
    for i in range(n):
        if opts[i] == m:
            return n
    opts[n] = m
    return n + 1


@cabac_jit
def _options(x, opts):
    """Levels worth trying for |c| / Δ = x into ``opts``, the rounded one first: round(x), then
    l = max(round(x), 1), l − 1 (when l > 1) and 0, each once; returns how many (2 or 3)."""
    r0 = np.int64(min(np.floor(x + 0.5), MAX_LEVEL))
    lr = max(r0, 1)
    opts[0] = r0
    n = _add(opts, 1, lr)
    if lr > 1:
        n = _add(opts, n, lr - 1)
    return _add(opts, n, 0)


@cabac_jit
def _vertex(x, neg, kappa, levels, k, v, vcls, inferred, tpl, ctx, scratch, acc, st, data, out, info,
            opts, nopt):
    """Choose vertex v's levels (written to ``levels[k, v]``): the combination of its
    coefficients' options (:func:`_options`) of least distortion + κ·bits, each priced by
    the walk from the live states; an inferred vertex_sig_flag excludes the all-zero one.
    Returns its J (units of Δ², bits in fixed point scaled by ``kappa``)."""
    for c in range(3):
        nopt[c] = _options(x[k, v, c], opts[c])
    best = np.inf
    b0, b1, b2 = 0, 0, 0
    for i0 in range(nopt[0]):
        for i1 in range(nopt[1]):
            for i2 in range(nopt[2]):
                m0, m1, m2 = opts[0, i0], opts[1, i1], opts[2, i2]
                if inferred and m0 == 0 and m1 == 0 and m2 == 0:
                    continue
                d = (x[k, v, 0] - m0) ** 2 + (x[k, v, 1] - m1) ** 2 + (x[k, v, 2] - m2) ** 2
                if d >= best:             # the bits cannot make up for it
                    continue
                levels[k, v, 0] = -m0 if neg[k, v, 0] else m0
                levels[k, v, 1] = -m1 if neg[k, v, 1] else m1
                levels[k, v, 2] = -m2 if neg[k, v, 2] else m2
                j = d + kappa * _price(ctx, scratch, acc, st, data, out, levels, k, v, vcls, inferred,
                                       tpl, info)
                if j < best:              # ties keep the earlier: the rounded levels come first
                    best, b0, b1, b2 = j, m0, m1, m2
    levels[k, v, 0] = -b0 if neg[k, v, 0] else b0
    levels[k, v, 1] = -b1 if neg[k, v, 1] else b1
    levels[k, v, 2] = -b2 if neg[k, v, 2] else b2
    return best


@cabac_jit
def _decide(x, neg, kappa, nbr_ptr, nbr_idx, tpl, levels, ctx, ctx_band, scratch, acc, st, data, out, info,
            opts, nopt):
    """Levels (N, V, 3) minimising Σ (x − m)² + κ·bits, greedily in coding order.

    ``x`` = |c| / Δ, ``neg`` its signs; ``levels`` (zeroed) receives the signed
    levels and ``ctx`` (the coder's initial states) follows every decided bin.
    ``kappa`` is per bit in the sink's fixed point.  Each vertex is decided with the
    contexts of the levels decided before it, as the coder will see them; a band is
    zeroed when that is cheaper than coding it.  Returns the bits of the levels
    decided (fixed point), as the counting walk charges them from the initial states.
    """
    N, V = x.shape[0], x.shape[1]
    total = 0
    prev_band = 0
    for k in range(N):
        for i in range(ctx.shape[0]):
            ctx_band[i] = ctx[i]
        zero_bits = _band_flag(ctx_band, acc, st, data, out, 0, k, prev_band)   # ctx_band: after a 0
        band_bits = _band_flag(ctx, acc, st, data, out, 1, k, prev_band)
        j_zero = kappa * zero_bits
        j_coded = kappa * band_bits
        nsigv = 0
        for v in range(V):
            vcls = rk.vertex_context(levels, k, v, nbr_ptr, nbr_idx, tpl)
            inferred = rk.vertex_sig_inferred(v, V, nsigv)
            d0 = x[k, v, 0] ** 2 + x[k, v, 1] ** 2 + x[k, v, 2] ** 2
            j_zero += d0
            if not inferred and x[k, v, 0] < 0.5 and x[k, v, 1] < 0.5 and x[k, v, 2] < 0.5:
                # Rounding zeroes it and any level adds distortion: no search.
                bits = _advance(ctx, acc, st, data, out, levels, k, v, vcls, inferred, tpl, info)
                j_coded += d0 + kappa * bits
            else:
                j_coded += _vertex(x, neg, kappa, levels, k, v, vcls, inferred, tpl, ctx, scratch, acc, st,
                                   data, out, info, opts, nopt)
                bits = _advance(ctx, acc, st, data, out, levels, k, v, vcls, inferred, tpl, info)
            band_bits += bits
            nsigv += 1 if (levels[k, v, 0] != 0 or levels[k, v, 1] != 0 or levels[k, v, 2] != 0) else 0
        if j_zero < j_coded:
            for v in range(V):
                for c in range(3):
                    levels[k, v, c] = 0
            for i in range(ctx.shape[0]):
                ctx[i] = ctx_band[i]
            total += zero_bits
            prev_band = 0
        else:
            total += band_bits
            prev_band = 1
    return total


# Numba checks a cached kernel against this file only, but it inlines the residual walk
# (residual_kernels.py) and the engine and sinks: drop our cache files when any of them changed.
_probe_path = getattr(getattr(_decide, "_cache", None), "cache_path", None)
if _probe_path:
    jitcache.refresh(Path(_probe_path), (Path(__file__).resolve(), Path(rk.__file__).resolve(),
                                         *jitcache.CABAC_SOURCES),
                     modules=(Path(__file__).stem,), stamp_name="famc-encoder-rdoq-sources.sha256")


def decide(coeffs: np.ndarray, qstep: int, faces: np.ndarray | None,
           kappa: float | None = None, overwrite: bool = False) -> tuple[np.ndarray, float]:
    """``(levels (N, V, 3) int64, their bits)``: the RDOQ levels of the coefficients ``coeffs``
    (grid units) at ``qstep`` and their cost as the residual walk's counting sink charges it
    from the block's initial context states (:func:`rdoq_levels`).  With ``overwrite``, a
    C-contiguous float64 ``coeffs`` is turned into the scaled magnitudes in place (the same
    values; a segment of a large mesh then needs one (N, V, 3) float64 array less)."""
    c = np.asarray(coeffs, dtype=np.float64)
    N, V, _ = c.shape
    kappa = LAMBDA_SCALE if kappa is None else float(kappa)
    if not (np.isfinite(kappa) and kappa >= 0):
        raise ValueError(f"kappa must be a non-negative number, got {kappa!r}")
    ptr, idx = lower_neighbours(faces, V)
    neg = np.ascontiguousarray(c < 0)
    if overwrite and c.flags.c_contiguous and c.flags.writeable:
        x = np.abs(c, out=c)
    else:
        x = np.ascontiguousarray(np.abs(c))
    x *= (1 << COEFF_FRAC_BITS) / qstep          # in place: the values np.abs(c) * scale has
    del c
    ctx = init_contexts(ResidualCodec(0).pre_ctx_state)
    st, data, out = sink.count_state()
    levels = np.zeros((N, V, 3), dtype=np.int64)
    bits = _decide(x, neg, kappa / sink.ONE_BIT, ptr, idx, rk.new_template(), levels,
                   ctx, np.empty_like(ctx), np.empty_like(ctx), sink.new_accumulator(meter=True), st, data,
                   out, np.zeros(4, dtype=np.int64), np.zeros((3, 3), dtype=np.int64),
                   np.zeros(3, dtype=np.int64))
    return levels, bits / sink.ONE_BIT


def rdoq_levels(coeffs: np.ndarray, qstep: int, faces: np.ndarray | None,
                kappa: float | None = None, overwrite: bool = False) -> np.ndarray:
    """RDOQ levels (N, V, 3) int64 of the coefficients ``coeffs`` (grid units) at ``qstep``.

    ``faces`` are the MESH faces (the neighbour contexts); ``kappa`` is λ/Δ²
    (default :data:`LAMBDA_SCALE`; 0 gives plain rounding).  Every candidate is
    priced by the residual walk over the counting sink from the coder's adaptive
    context states along the coding order.  ``overwrite``: see :func:`decide`.
    """
    return decide(coeffs, qstep, faces, kappa, overwrite)[0]


__all__ = ["LAMBDA_SCALE", "rdoq_levels", "decide"]
