"""Issue 14 (helper xform17): where a sequence's transform bits go, and what a segment
continuation would save.

    python experiments/xform17_stats.py cow --qp 30

Builds the encoder's model (``build_model``), quantises every segment's transforms as the
encoder does at the rule's ``linear_bits`` (``quantised_transforms``: RD along time) and
counts them with the coder's own walk (``count_transforms``).  Prints the bits per entry by
parameter class, by frame of the segment (0, 1, >= 2), by part size, the share of zero
residuals; then the same closed loop with each segment after the first predicted from
the previous segment's last two decoded frames instead of the identity (``ident`` = the
last frame; the segment's frame 1 still predicted from its frame 0): the bits a signalled
continuation would save.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from transfer import MPEG_LD, sequences  # noqa: E402

from famc.bitstream import process  # noqa: E402
from famc.bitstream.cabac import engine as en  # noqa: E402
from famc.bitstream.transform_coding import PRE_CTX_STATE, count_transforms, part_parents, transform_limits  # noqa: E402
from famc.encoder import transform_rdo, transforms  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.pipeline import build_model  # noqa: E402


def per_entry_bits(tq, ident, modes, parent) -> np.ndarray:
    """(N, K, 12) bits of each value: each frame's bits exactly (the walk counted over frames
    0..n, differenced), shared among the frame's entries in proportion to 1 + log2(1 + |r|)."""
    N = tq.shape[0]
    out = np.zeros(tq.shape)
    prev = 0.0
    for n in range(N):
        total = count_transforms(en.init_contexts(PRE_CTX_STATE), tq[:n + 1], ident, modes, parent)
        r = np.abs(transforms.transform_residuals(tq[:n + 1], ident, modes)[n]).astype(float)
        w = 1.0 + np.log2(1.0 + r)
        out[n] = (total - prev) * w / w.sum()
        prev = total
    return out


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("sequence")
    p.add_argument("--qp", type=int, default=30)
    a = p.parse_args()
    which = "tuning" if a.sequence in MPEG_LD else "heldout"
    frames, faces = sequences(which)[a.sequence]
    model, _, cfg = build_model(frames, faces, EncoderConfig(qp=a.qp, jobs=1).resolved(), None)
    from famc.encoder.segment_coding import quantised_transforms
    seq = model.ctx.seq
    bl, bt = cfg.linear_bits, cfg.translation_bits
    K = model.skin.num_parts
    parent = part_parents(model.mesh.coded_faces, model.skin.labels, K)
    ident = process.identity_transforms(model.centroids, bl, bt)
    sizes = np.bincount(model.skin.labels, minlength=K)
    F, V = seq.num_frames, seq.num_vertices
    print(f"{a.sequence} qp {a.qp}: K {K}, bl {bl}, bt {bt}, qstep {cfg.residual_qstep}, part sizes "
          f"min {sizes.min()} median {np.median(sizes):.0f} max {sizes.max()}")
    total, cont_total, zeros, count = 0.0, 0.0, 0, 0
    by_cls, by_pos, by_size = np.zeros(3), np.zeros(3), {}
    size_bins = np.digitize(sizes, [10, 20, 40, 80, 160])
    prev_tail = None
    for s in range(seq.num_segments):
        first, end = seq.segment_range(s)
        # the weights 0 (the quantiser before issue 14, WEIGHT_CANDIDATES patched below): the
        # temporal residuals this script measures are then the coded ones
        tq, modes, _ = quantised_transforms(model, model.transforms[first:end], bl, cfg)
        bits = count_transforms(en.init_contexts(PRE_CTX_STATE), tq, ident, modes, parent)
        total += bits
        r = transforms.transform_residuals(tq, ident, modes)
        zeros += int((r == 0).sum())
        count += r.size
        eb = per_entry_bits(tq, ident, modes, parent)
        for c in range(3):
            by_cls[c] += eb[..., transforms.ENTRY_CLASS == c].sum()
        by_pos += [eb[0].sum(), eb[1:2].sum(), eb[2:].sum()]
        for b in range(6):
            by_size[b] = by_size.get(b, 0.0) + eb[:, size_bins == b].sum()
        # continuation: the previous segment's decoded last frame predicts frame 0
        if prev_tail is None:
            cont_total += bits
        else:
            scaled = np.array(model.transforms[first:end], dtype=np.float64)
            scaled[..., :9] *= float(1 << bl)
            scaled[..., 9:] *= float(1 << bt)
            S = model.sensitivity.copy()
            S[:, :9] /= float(4 ** bl)
            S[:, 9:] /= float(4 ** bt)
            lam = cfg.transform_lambda * (cfg.residual_qstep / 16.0) ** 2
            lin_max, tr_max = transform_limits(bl, bt)
            limits = np.array([lin_max] * 9 + [tr_max] * 3, dtype=np.int64)
            tq2, b2 = transform_rdo.closed_loop(scaled, prev_tail, modes, parent, S, lam, limits)
            cont_total += b2
            print(f"  segment {s}: {bits / 8:.0f} B from identity, {b2 / 8:.0f} B continued "
                  f"(frame 0 alone: {eb[0].sum() / 8:.0f} B)")
        prev_tail = tq[-1].copy()
    print(f"  transform bits {total / 8:.0f} B = {total / (V * F):.3f} bpvf, {total / count:.2f} bits/entry, "
          f"zero residuals {zeros / count:.3f}")
    print("  by class (diag, off-diag, transl): " + " ".join(f"{v / total:.3f}" for v in by_cls))
    print("  by frame of segment (0, 1, >=2): " + " ".join(f"{v / total:.3f}" for v in by_pos))
    names = ["<10", "10-19", "20-39", "40-79", "80-159", ">=160"]
    print("  by part size (vertices): " + ", ".join(
        f"{names[b]}: {int((size_bins == b).sum())} parts {by_size[b] / total:.3f}" for b in range(6)))
    print(f"  continuation: {cont_total / 8:.0f} B, {cont_total / total:.4f} of the transform bits")
    return 0


if __name__ == "__main__":
    from famc.encoder import transform_rdo
    transform_rdo.WEIGHT_CANDIDATES = (0,)      # the encoder these measurements were made with
    sys.exit(main())
