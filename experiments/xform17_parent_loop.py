"""Issue 14 (helper xform17): the parent-innovation predictor in the encoder's closed loop.

    python experiments/xform17_parent_loop.py --qp 30 --sequences chicken cow dance

``xform17_prediction.py`` recodes today's quantised transforms open loop.  Here the RD
quantiser itself (a copy of ``famc.encoder.transform_rdo``'s closed loop, with the
coder's own element function pricing every candidate) chooses the transforms under the
predictor ``pred = tpred_k + ((w[c] · (x_p − tpred_p)) >> 1)`` for a part k with a parent p
(7.4.3.1), ``w`` per class (0 = today's prediction, 2 = the parent's whole temporal
innovation).  The contexts stay those of 7.4.3.3 on the coded residuals.  In the
look-ahead the parent's next value, not chosen yet, is taken as its rounded target.
Prints, per sequence, the transform bits and the S-weighted squared error of the chosen
transforms for each ``w`` against ``w = (0, 0, 0)`` (which reproduces the encoder).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from transfer import TUNING, sequences  # noqa: E402

from famc.bitstream import process  # noqa: E402
from famc.bitstream import transform_kernels as tk  # noqa: E402
from famc.bitstream.cabac import engine as en  # noqa: E402
from famc.bitstream.cabac import sink  # noqa: E402
from famc.bitstream.transform_coding import PRE_CTX_STATE, part_parents, transform_limits  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.pipeline import build_model  # noqa: E402
from famc.encoder.transforms import choose_modes  # noqa: E402

_inline = njit(inline="always")


@_inline
def _tpred(tq, ident, n, k, e, mode):
    return tk.prediction(tq, ident, n, k, e, mode)


@_inline
def _pred(tq, ident, parent, w, modes, n, k, e, ahead, target):
    """Temporal prediction plus the parent's weighted temporal innovation (the parent's value
    at frame n is its chosen one, or in the look-ahead its rounded target)."""
    c = tk.param_class(e)
    pred = _tpred(tq, ident, n, k, e, modes[c])
    p = parent[k]
    if p >= 0 and w[c] != 0:
        xp = np.int64(np.floor(abs(target[n, p, e]) + 0.5)) * (1 if target[n, p, e] >= 0 else -1) \
            if ahead else tq[n, p, e]
        pred += (w[c] * (xp - _tpred(tq, ident, n, p, e, modes[c]))) >> 1
    return pred


@_inline
def _price(ctx, scratch, acc, st, data, out, trace, res, parent, n, k, e, r):
    for i in range(ctx.shape[0]):
        scratch[i] = ctx[i]
    acc[sink.A_COST] = 0
    tk.code_residual(sink.SINK_COUNT, st, data, out, scratch, acc, trace, res, parent, n, k, e, r, 0)
    return acc[sink.A_COST]


@_inline
def _cand(r0, i, pred, top):
    r = r0 if i == 0 else (r0 - np.sign(r0) if i == 1 else 0)
    return min(max(pred + r, -top), top) - pred


@njit
def closed_loop(target, ident, modes, parent, w, S, lam, limits, tq, res, ctx, scratch, acc, st, data, out,
                trace):
    lam_fixed = lam / sink.ONE_BIT
    total = 0
    for n in range(tq.shape[0]):
        for k in range(tq.shape[1]):
            for e in range(12):
                pred = _pred(tq, ident, parent, w, modes, n, k, e, False, target)
                d = target[n, k, e] - pred
                r0 = np.int64(np.floor(abs(d) + 0.5)) * (1 if d >= 0 else -1)
                best, best_j, last = 0, np.inf, -(1 << 62)
                for i in range(3):
                    r = _cand(r0, i, pred, limits[e])
                    if r == last:
                        continue
                    last = r
                    j = S[k, e] * (r - d) ** 2 + lam_fixed * _price(ctx, scratch, acc, st, data, out, trace,
                                                                    res, parent, n, k, e, r)
                    if n + 1 < tq.shape[0]:
                        res[n, k, e] = r
                        tq[n, k, e] = pred + r
                        p2 = _pred(tq, ident, parent, w, modes, n + 1, k, e, True, target)
                        d2 = target[n + 1, k, e] - p2
                        r2 = np.int64(np.floor(abs(d2) + 0.5)) * (1 if d2 >= 0 else -1)
                        bj, l2 = np.inf, -(1 << 62)
                        for i2 in range(3):
                            rr = _cand(r2, i2, p2, limits[e])
                            if rr == l2:
                                continue
                            l2 = rr
                            jj = S[k, e] * (rr - d2) ** 2 + lam_fixed * _price(
                                ctx, scratch, acc, st, data, out, trace, res, parent, n + 1, k, e, rr)
                            bj = min(bj, jj)
                        j += bj
                    if j < best_j:
                        best, best_j = r, j
                res[n, k, e] = best
                tq[n, k, e] = pred + best
                acc[sink.A_COST] = 0
                tk.code_residual(sink.SINK_COUNT, st, data, out, ctx, acc, trace, res, parent, n, k, e, best, 0)
                total += acc[sink.A_COST]
    return total


def run(target, ident, modes, parent, w, S, lam, limits):
    tq = np.zeros(target.shape, dtype=np.int64)
    res = np.zeros_like(tq)
    ctx = en.init_contexts(PRE_CTX_STATE)
    st, data, out = sink.count_state()
    bits = closed_loop(target, ident, modes, parent, np.asarray(w, dtype=np.int64), S, float(lam), limits, tq, res,
                       ctx, np.empty_like(ctx), sink.new_accumulator(meter=True), st, data, out, None)
    return bits / sink.ONE_BIT, float((S[None] * (tq - target) ** 2).sum())


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--qp", type=int, nargs="+", default=[30])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance"])
    a = p.parse_args()
    weights = {"today (0,0,0)": (0, 0, 0), "translations (0,0,2)": (0, 0, 2), "all (2,2,2)": (2, 2, 2),
               "halves (1,1,2)": (1, 1, 2)}
    for name in a.sequences:
        frames, faces = sequences("tuning" if name in TUNING else "heldout")[name]
        for qp in a.qp:
            model, _, cfg = build_model(frames, faces, EncoderConfig(qp=qp, jobs=1).resolved(), None)
            bl, bt = cfg.linear_bits, cfg.translation_bits
            K = model.skin.num_parts
            ident = process.identity_transforms(model.centroids, bl, bt)
            parent = part_parents(model.mesh.coded_faces, model.skin.labels, K)
            S = model.sensitivity.copy()
            S[:, :9] /= float(4 ** bl)
            S[:, 9:] /= float(4 ** bt)
            lam = cfg.transform_lambda * (cfg.residual_qstep / 16.0) ** 2
            lin_max, tr_max = transform_limits(bl, bt)
            limits = np.array([lin_max] * 9 + [tr_max] * 3, dtype=np.int64)
            tot = {k: np.zeros(2) for k in weights}
            seq = model.ctx.seq
            for s in range(seq.num_segments):
                first, end = seq.segment_range(s)
                target = np.array(model.transforms[first:end], dtype=np.float64)
                target[..., :9] *= float(1 << bl)
                target[..., 9:] *= float(1 << bt)
                plain = np.clip(np.sign(target) * np.floor(np.abs(target) + 0.5), -limits, limits).astype(np.int64)
                modes = choose_modes(plain, ident)
                for label, w in weights.items():
                    tot[label] += run(target, ident, modes, parent, w, S, lam, limits)
            ref = tot["today (0,0,0)"]
            print(f"{name:<13} qp {qp} K {K:>3} today {ref[0] / 8:.0f} B  " + "  ".join(
                f"{k}: bits {v[0] / ref[0]:.4f} err {v[1] / ref[1]:.3f}" for k, v in tot.items()
                if k != "today (0,0,0)"), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
