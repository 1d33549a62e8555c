"""Issue 14 (helper rate20), lead A's other form: predict a part's linear map on the group
(rotation, stretch) instead of entry by entry, open loop before building.

    python experiments/rate20_polar.py --qp 30 --sequences cow horse-gallop chicken dance

Today (7.4.3.2) a linear entry is extrapolated along time, ``x1 + (m (x1 − x2)) >> 1``.  With
the polar decomposition ``L = R S``, a part turning at a steady rate while its stretch drifts
is predicted by ``(R1 R2ᵀ) R1 (2 S1 − S2)`` ("polar": the last frame's turn again, the stretch
extrapolated), or by the multiplicative extrapolation ``L1 L2⁻¹ L1`` ("geometric": the last
frame's linear change applied again; integer-friendly, ``adj`` and ``det``).  Frames 0 and 1 of
a segment are predicted as today, and so are the translations.

The encoder's fitted transforms (``build_model`` at the rules of ``--qp``, the rule's
``linear_bits``) are plainly rounded to ``tq``; each predictor reads the rounded previous
frames (as a decoder would) and its rounded prediction leaves a residual ``r``.  Bits are the
generic coder of ``transform_stats.py`` with the shipped contexts on the whole (N, K, 12)
residual of each segment; "today" uses ``choose_modes`` of the rounded tq (weights 0 in every
variant).  "per segment" keeps, per segment, the cheaper of today's and the variant's linear
part, as a signalled choice would (its flag not counted).  Open loop with plain rounding: the
RD quantiser would choose other values under each predictor.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "benchmarks"))
from transfer import TUNING, sequences  # noqa: E402
from xform17_prediction import shipped_bits  # noqa: E402

from famc.bitstream import process  # noqa: E402
from famc.bitstream.transform_coding import part_parents  # noqa: E402
from famc.encoder import transforms  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.pipeline import build_model  # noqa: E402


def polar_rotation(M: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the rotation factor of M's polar decomposition (nearest rotation)."""
    U, _, Wt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Wt))
    d[d == 0] = 1.0
    U = U.copy()
    U[..., :, 2] *= d[..., None]
    return U @ Wt


def group_prediction(x1: np.ndarray, x2: np.ndarray, kind: str) -> np.ndarray:
    """(K, 3, 3) prediction from the two previous linear maps (floats, any common scale)."""
    if kind == "polar":
        R1, R2 = polar_rotation(x1), polar_rotation(x2)
        S1, S2 = np.swapaxes(R1, -1, -2) @ x1, np.swapaxes(R2, -1, -2) @ x2
        return (R1 @ np.swapaxes(R2, -1, -2)) @ R1 @ (2 * S1 - S2)
    det = np.linalg.det(x2)
    ok = np.abs(det) > 1e-6 * np.abs(x2).max(axis=(1, 2)) ** 3
    out = 2 * x1 - x2                                    # singular: today's extrapolation
    out[ok] = x1[ok] @ np.linalg.inv(x2[ok]) @ x1[ok]
    return out


def residuals(tq: np.ndarray, ident: np.ndarray, modes: np.ndarray, kind: str | None, scale: float) -> np.ndarray:
    r = transforms.transform_residuals(tq, ident, modes)
    if kind is None or tq.shape[0] < 3:
        return r
    L = tq[..., :9].astype(np.float64).reshape(tq.shape[0], -1, 3, 3) / scale
    for n in range(2, tq.shape[0]):
        pred = group_prediction(L[n - 1], L[n - 2], kind).reshape(-1, 9) * scale
        r[n, :, :9] = tq[n, :, :9] - np.sign(pred) * np.floor(np.abs(pred) + 0.5)
    return r


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--qp", type=int, nargs="+", default=[30])
    p.add_argument("--sequences", nargs="+", default=list(TUNING))
    a = p.parse_args()
    data = sequences("tuning")
    for name in a.sequences:
        frames, faces = data[name]
        for qp in a.qp:
            model, _, cfg = build_model(frames, faces, EncoderConfig(qp=qp, jobs=1).resolved(), None)
            bl, bt = cfg.linear_bits, cfg.translation_bits
            K = model.skin.num_parts
            ident = process.identity_transforms(model.centroids, bl, bt)
            parent = part_parents(model.mesh.coded_faces, model.skin.labels, K)
            seq = model.ctx.seq
            tot = {"today": 0.0, "polar": 0.0, "geometric": 0.0, "polar per segment": 0.0,
                   "geometric per segment": 0.0}
            for s in range(seq.num_segments):
                first, end = seq.segment_range(s)
                tq = transforms.quantise_transforms(model.transforms[first:end], bl, bt)
                modes = transforms.choose_modes(tq, ident)
                today = shipped_bits(residuals(tq, ident, modes, None, 1 << bl), parent)
                tot["today"] += today
                for kind in ("polar", "geometric"):
                    b = shipped_bits(residuals(tq, ident, modes, kind, 1 << bl), parent)
                    tot[kind] += b
                    tot[kind + " per segment"] += min(b, today)
            print(f"{name:<13} qp {qp} K {K:>3} bl {bl}: today {tot['today'] / 8:.0f} B  " + "  ".join(
                f"{k} {v / tot['today']:.4f}" for k, v in tot.items() if k != "today"), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
