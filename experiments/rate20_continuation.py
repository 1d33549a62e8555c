"""Issue 14 (helper rate20), lead B: a segment's frame 0 predicted from the previous segment's
last decoded transforms instead of the identity, on top of today's parent-innovation weights.

    python experiments/rate20_continuation.py --qp 30 --sequences chicken cow dance horse-gallop
    python experiments/rate20_continuation.py --qp 22 30 38 --set heldout

For each segment of the encoder's model (``build_model`` at the rules of ``--qp``, every
segment at the rule's ``linear_bits``) the shipped RD quantiser (``rdo_quantise``: modes,
weights 0 and 2 chosen per class in closed loop) runs with the identity as the prediction of
frame 0 (today), and, for every segment after the first, with the previous segment's last
decoded frame in its place (``continued``; frame 1 is predicted from frame 0 as today, the
parent's innovation at frame 0 is then its displacement from its own previous frame).  An
encoder that signals the choice per segment keeps the one of least ``Σ S·err² + λ·bits``
(``chosen``; one flag bin per segment, counted as 1 bit).  The bits are the walk's counting
sink (modes and weights included), the error the S-weighted squared error of the chosen tq.

The previous segment's tail is its tq at the same precision: the real encoder picks each
segment's ``linear_bits`` among rule ± 1 (``best_segment``), so a normative continuation would
have to rescale the tail to the segment's precision — and it makes segment s wait for
segment s − 1's final coding, which ``--jobs`` now codes in parallel (7.4: segments are
independent once the model is built).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from transfer import TUNING, sequences  # noqa: E402

from famc.bitstream import process  # noqa: E402
from famc.bitstream.cabac import engine as en  # noqa: E402
from famc.bitstream.transform_coding import PRE_CTX_STATE, count_transforms, part_parents  # noqa: E402
from famc.encoder import transform_rdo  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.pipeline import build_model  # noqa: E402


def run(name: str, frames: np.ndarray, faces: np.ndarray, qp: int) -> None:
    model, _, cfg = build_model(frames, faces, EncoderConfig(qp=qp, jobs=1).resolved(), None)
    bl, bt = cfg.linear_bits, cfg.translation_bits
    K = model.skin.num_parts
    ident = process.identity_transforms(model.centroids, bl, bt)
    parent = part_parents(model.mesh.coded_faces, model.skin.labels, K)
    S = model.sensitivity.copy()
    S[:, :9] /= float(4 ** bl)
    S[:, 9:] /= float(4 ** bt)
    lam = cfg.transform_lambda * (cfg.residual_qstep / 16.0) ** 2
    seq = model.ctx.seq
    tot = {k: np.zeros(2) for k in ("today", "continued", "chosen")}   # bits, S-error
    tail_today, tail_chosen, picks = None, None, []
    for s in range(seq.num_segments):
        first, end = seq.segment_range(s)
        target = np.array(model.transforms[first:end], dtype=np.float64)
        target[..., :9] *= float(1 << bl)
        target[..., 9:] *= float(1 << bt)

        def coded(ref):
            tq, modes, w = transform_rdo.rdo_quantise(target, ref, S, lam, bl, bt, parent=parent)
            bits = count_transforms(en.init_contexts(PRE_CTX_STATE), tq, ref, modes, parent, weights=w)
            return tq, np.array([bits, float((S[None] * (tq - target) ** 2).sum())])

        tq0, today = coded(ident)
        tot["today"] += today
        if s == 0:
            tot["continued"] += today
            tot["chosen"] += today + (1, 0)
            tail_today = tail_chosen = tq0[-1].copy()
            continue
        tqc, cont = coded(tail_today)
        tot["continued"] += cont
        # the per-segment choice continues from the *chosen* coding of the segment before
        if tail_chosen is not tail_today and not np.array_equal(tail_chosen, tail_today):
            tqc2, cont2 = coded(tail_chosen)
        else:
            tqc2, cont2 = tqc, cont
        J = lambda v: v[1] + lam * v[0]    # noqa: E731
        if J(cont2) < J(today):
            tot["chosen"] += cont2 + (1, 0)
            picks.append(1)
            tail_chosen = tqc2[-1].copy()
        else:
            tot["chosen"] += today + (1, 0)
            picks.append(0)
            tail_chosen = tq0[-1].copy()
        tail_today = tq0[-1].copy()
    ref = tot["today"]
    J = lambda v: v[1] + lam * v[0]    # noqa: E731
    print(f"{name:<13} qp {qp} K {K:>3} segs {seq.num_segments:>2} today {ref[0] / 8:8.0f} B  " + "  ".join(
        f"{k} bits {v[0] / ref[0]:.4f} err {v[1] / ref[1]:.4f} J {J(v) / J(ref):.4f}"
        for k, v in tot.items() if k != "today") + f"  continued segments {sum(picks)}/{len(picks)}", flush=True)


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--qp", type=int, nargs="+", default=[30])
    p.add_argument("--sequences", nargs="+", default=list(TUNING))
    p.add_argument("--set", choices=("tuning", "heldout"), default="tuning",
                   help="heldout: benchmarks/transfer.py's generated clips (--sequences ignored)")
    a = p.parse_args()
    data = sequences(a.set)
    for name in (a.sequences if a.set == "tuning" else list(data)):
        frames, faces = data[name]
        for qp in a.qp:
            run(name, frames, faces, qp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
