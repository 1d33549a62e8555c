"""What predicting a vertex's residual levels from its decoded mesh neighbours would buy.

    python experiments/residual_prediction.py [--sequences chicken cow dance horse-gallop] [--qp 30]

Measurement only (no normative change).  For every segment the encoder codes
at ``--qp`` (its own levels: transforms, RDOQ and all), each vertex v gets a
prediction from the levels of its already-decoded neighbours NbLower(v) (the
vertices u < v joined to v by an edge, 7.4.2) at the same frequency and
coordinate; the prediction residual ``L − pred`` is coded with the normative
ResidualCodec (``write_payload`` of the segment payload with its levels
replaced) and its bits are compared with those of the actual levels.  The
prediction uses decoded levels only, so a decoder could add it back: the
reconstruction is identical and the comparison is at equal distortion.

Predictors: ``mean`` = round(mean of the neighbours' levels); ``half`` =
round(mean / 2) (shrunk towards 0, the neighbours' correlation is below 1);
``idw`` = round of the inverse-distance weighted mean (first-frame positions,
which the decoder has); ``nearest`` = the level of the closest neighbour.

A cheaper alternative is measured too: today coeff_sign_flag is a bypass bin
(1 bit).  Coded with a context from the sign of the neighbours' level sum
(negative / zero / positive), alone or crossed with the sign of the same
coefficient's level at the previous frequency, it would cost about the
conditional entropy H(sign | class), estimated from each segment's counts (an
adaptive coder's cost is close to it on thousands of signs).
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy import sparse

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ablation import DATA  # noqa: E402

from famc.bitstream.residual_coding import lower_neighbours  # noqa: E402
from famc.bitstream.stream import write_payload  # noqa: E402
from famc.bitstream.units import UnitType  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import build_model  # noqa: E402
from famc.encoder.segment_coding import best_segment  # noqa: E402

BLOCK = "segment_residuals"


def neighbour_matrices(faces: np.ndarray, q1: np.ndarray) -> dict[str, sparse.csr_matrix]:
    """Row-stochastic (V, V) matrices over NbLower(v): plain mean and inverse-distance weights."""
    V = q1.shape[0]
    ptr, idx = lower_neighbours(faces, V)
    rows = np.repeat(np.arange(V), np.diff(ptr))
    dist = np.linalg.norm(q1[rows].astype(np.float64) - q1[idx], axis=1)
    nearest = np.zeros(idx.size)
    if idx.size:
        order = np.lexsort((dist, rows))
        first = np.ones(idx.size, dtype=bool)
        first[1:] = rows[order][1:] != rows[order][:-1]
        nearest[order[first]] = 1.0
    out = {}
    for name, w in (("mean", np.ones(idx.size)), ("idw", 1.0 / np.maximum(dist, 1e-9)),
                    ("nearest", nearest)):
        W = sparse.csr_matrix((w, (rows, idx)), shape=(V, V))
        norm = np.asarray(W.sum(axis=1)).ravel()
        out[name] = sparse.diags(np.where(norm > 0, 1.0 / np.maximum(norm, 1e-300), 0.0)) @ W
    return out


def predict(levels: np.ndarray, W: sparse.csr_matrix, scale: float) -> np.ndarray:
    """Level-domain prediction (N, V, 3) int64: round(scale · W @ levels[k]) per frequency k.

    Only neighbours u < v enter row v, so a decoder walking v upwards has them.
    """
    N, V, _ = levels.shape
    flat = levels.transpose(1, 0, 2).reshape(V, N * 3).astype(np.float64)
    pred = scale * (W @ flat)
    pred = (np.sign(pred) * np.floor(np.abs(pred) + 0.5)).astype(np.int64)   # round half away
    return pred.reshape(V, N, 3).transpose(1, 0, 2)


def _entropy_bits(neg: np.ndarray, cls: np.ndarray) -> float:
    """Σ over classes of n · H(sign | class): the cost of the signs with one adaptive
    context per class, to within the coder's adaptation overhead."""
    bits = 0.0
    for c in np.unique(cls):
        sel = cls == c
        n, k = int(sel.sum()), int(neg[sel].sum())
        for m in (k, n - k):
            if m:
                bits -= m * np.log2(m / n)
    return bits


def sign_entropy_bits(levels: np.ndarray, W: sparse.csr_matrix) -> tuple[float, float]:
    """Bits of the non-zero levels' signs with a context from the sign of the neighbours'
    level sum (3 classes), and from that and the sign of the previous frequency's level
    of the same coefficient (3 x 3 classes)."""
    nbr = np.sign(predict(levels, W, 1000.0))          # sign of the (unnormalised) neighbour sum
    prev = np.zeros_like(levels)
    prev[1:] = np.sign(levels[:-1])
    nz = levels != 0
    neg = levels[nz] < 0
    return _entropy_bits(neg, nbr[nz]), _entropy_bits(neg, 3 * nbr[nz] + prev[nz])


def residual_bits(payload, levels: np.ndarray) -> int:
    bits: dict[str, int] = {}
    write_payload(UnitType.ANIMATION_SEGMENT, replace(payload, levels=np.ascontiguousarray(levels)), bits)
    return bits[BLOCK]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--qp", type=int, default=30)
    args = p.parse_args(argv)
    predictors = (("mean", 1.0), ("half", 0.5), ("idw", 1.0), ("nearest", 1.0))
    print(f"qp {args.qp}: residual bits of the actual levels, and of the prediction residual "
          f"(ratio to the actual; below 1 saves bits)")
    for seq in args.sequences:
        a = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
        model, _, cfg = build_model(a.frames, a.faces, EncoderConfig(qp=args.qp).resolved(), None)
        mats = neighbour_matrices(model.mesh.faces, model.mesh.q1)
        base, totals = 0, {name: 0 for name, _ in predictors}
        nonzero, exact = 0, {name: 0 for name, _ in predictors}
        sign_bits = np.zeros(2)
        for index in range(model.ctx.seq.num_segments):
            payload, _ = best_segment(model, model.transforms, index, cfg)
            L = np.asarray(payload.levels, dtype=np.int64)
            base += residual_bits(payload, L)
            sign_bits += sign_entropy_bits(L, mats["mean"])
            nonzero += int(np.count_nonzero(L))
            for name, scale in predictors:
                pred = predict(L, mats["mean" if name == "half" else name], scale)
                totals[name] += residual_bits(payload, L - pred)
                exact[name] += int(np.count_nonzero((L == pred) & (L != 0)))
        cells = "  ".join(f"{name} {totals[name]} ({totals[name] / base:.3f}, "
                          f"{exact[name] / max(nonzero, 1):.0%} of non-zero levels predicted exactly)"
                          for name, _ in predictors)
        print(f"{seq:<13} actual {base} bits, {nonzero} non-zero levels;  {cells}", flush=True)
        print(f"{'':<13} signs: {nonzero} bypass bits today; with a neighbour-sum context "
              f"{sign_bits[0]:.0f} (saves {(nonzero - sign_bits[0]) / base:.1%} of the residual bits), "
              f"with neighbour-sum x previous-frequency contexts {sign_bits[1]:.0f} "
              f"(saves {(nonzero - sign_bits[1]) / base:.1%})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
