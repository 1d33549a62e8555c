"""Issue 14 (helper xform19): what the signalled parent-innovation weights buy, segment by segment.

    python experiments/xform19_weights.py --qp 30 --sequences chicken cow dance horse-gallop

For each segment at the rule's ``linear_bits`` the encoder's RD quantiser
(:func:`famc.encoder.transform_rdo.rdo_quantise`) runs twice: with the weights fixed at 0
(``candidates=(0,)``, the prediction before issue 14) and with the encoder's choice of
``parent_innovation_weight`` per class.  Prints the transform bits of the block (the walk's
counting sink, modes and weights included), the S-weighted squared error, the weights chosen
(how many segments took 0 / 1 / 2 per class) and the CPU seconds of each quantisation.
``--candidates 0 2`` measures the encoder trying fewer weights (two closed loops, not three).
"""
from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from transfer import TUNING, sequences  # noqa: E402

from famc.bitstream import process  # noqa: E402
from famc.bitstream.cabac import engine as en  # noqa: E402
from famc.bitstream.transform_coding import PRE_CTX_STATE, count_transforms, part_parents  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.pipeline import build_model  # noqa: E402
from famc.encoder.transform_rdo import rdo_quantise  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--qp", type=int, nargs="+", default=[30])
    p.add_argument("--sequences", nargs="+", default=list(TUNING))
    p.add_argument("--candidates", type=int, nargs="+", default=[0, 1, 2],
                   help="the weights the encoder tries (0 must be among them)")
    a = p.parse_args()
    tuning, held = sequences("tuning") if set(a.sequences) & set(TUNING) else {}, None
    for name in a.sequences:
        if name in TUNING:
            frames, faces = tuning[name]
        else:
            held = held or sequences("heldout")
            frames, faces = held[name]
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
            tot = {"w0": np.zeros(3), "chosen": np.zeros(3)}    # bits, S-error, cpu
            chosen = [Counter() for _ in range(3)]
            seq = model.ctx.seq
            for s in range(seq.num_segments):
                first, end = seq.segment_range(s)
                target = np.array(model.transforms[first:end], dtype=np.float64)
                target[..., :9] *= float(1 << bl)
                target[..., 9:] *= float(1 << bt)
                for key, cand in (("w0", (0,)), ("chosen", tuple(a.candidates))):
                    t0 = time.process_time()
                    tq, modes, w = rdo_quantise(target, ident, S, lam, bl, bt, parent=parent, candidates=cand)
                    cpu = time.process_time() - t0
                    bits = count_transforms(en.init_contexts(PRE_CTX_STATE), tq, ident, modes, parent, weights=w)
                    tot[key] += (bits, float((S[None] * (tq - target) ** 2).sum()), cpu)
                    if key == "chosen":
                        for c in range(3):
                            chosen[c][int(w[c])] += 1
            ref, new = tot["w0"], tot["chosen"]
            J = lambda t: t[1] + lam * t[0]    # noqa: E731
            print(f"{name:<13} qp {qp} K {K:>3} segs {seq.num_segments:>2}  bits {ref[0] / 8:8.0f} B -> "
                  f"{new[0] / ref[0]:.4f}  err {new[1] / ref[1]:.3f}  J {J(new) / J(ref):.4f}  "
                  f"cpu {ref[2]:.1f} -> {new[2]:.1f} s  weights " + " ".join(
                      "/".join(str(chosen[c][w]) for w in range(3)) for c in range(3)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
