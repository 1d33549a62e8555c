"""Issue 14 (helper xform17): what two normative transform predictors would save, before building them.

    python experiments/xform17_prediction.py --qp 30 [--set tuning|heldout] [--sequences cow ...]

For each sequence, the encoder's own quantised transforms (``build_model`` at the rules of
``--qp``, each segment's ``tq`` from ``quantised_transforms`` at the rule's ``linear_bits``)
are recoded open loop, with the contexts of 7.4.3.3 as shipped (direction sets, the
parent's and previous sign; the generic CABAC coder of ``transform_stats.py``), under:

* ``now``: the residuals of 7.4.3.2 (the reference of the ratios);
* ``parent innovation, translations``: each translation entry predicted by the temporal
  predictor plus the parent part's *temporal* innovation at the same frame
  (``d_p = x_p − tpred_p``; not the parent's coded residual, which would cancel a common
  motion every second generation of the tree), i.e. ``r' = d_k − d_p`` where parent ≥ 0;
* ``… all classes``: the same on the 12 entries;
* ``continuation``: each segment after the first predicted at its frame 0 from the previous
  segment's last decoded frame instead of the identity (frame 1 and later unchanged);
* ``both``: continuation and parent innovation on translations.

The tq were chosen by the RD quantiser under today's prediction, so these are open-loop
estimates (a closed loop under the new predictor would choose its own values).  Ratios are
transform bits against ``now``.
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
from transform_stats import ENTRY_CLASS, bit_length, generic_bits  # noqa: E402

from famc.bitstream import process  # noqa: E402
from famc.bitstream.transform_coding import part_parents  # noqa: E402
from famc.encoder import transforms  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.pipeline import build_model  # noqa: E402
from famc.encoder.segment_coding import quantised_transforms  # noqa: E402


def shipped_bits(r: np.ndarray, parent: np.ndarray) -> int:
    """Bits of residuals ``r`` (N, K, 12) under the contexts of 7.4.3.3 computed from ``r`` itself."""
    q = np.where(parent[None, :, None] >= 0, r[:, np.maximum(parent, 0)], 0)
    t = np.zeros_like(r)
    t[1:] = r[:-1]
    both = (np.arange(r.shape[0])[:, None, None] > 0) & (parent[None, :, None] >= 0)
    a = np.where(both, (np.abs(t) + np.abs(q) + 1) >> 1, np.abs(t) + np.abs(q))
    sign9 = ENTRY_CLASS * 9 + 3 * (np.sign(q) + 1) + (np.sign(t) + 1)
    direction = np.where(both, np.clip(bit_length(np.abs(q)) - bit_length(np.abs(t)), -1, 1) + 1, 1)
    return generic_bits(r, a, sets=direction, sign=sign9, pre0=40)


def variants(name: str, frames: np.ndarray, faces: np.ndarray, qp: int) -> dict[str, float]:
    model, _, cfg = build_model(frames, faces, EncoderConfig(qp=qp, jobs=1).resolved(), None)
    bl, bt = cfg.linear_bits, cfg.translation_bits
    K = model.skin.num_parts
    ident = process.identity_transforms(model.centroids, bl, bt)
    parent = part_parents(model.mesh.coded_faces, model.skin.labels, K)
    has_parent = (parent >= 0)[None, :, None]
    seq = model.ctx.seq
    tot: dict[str, float] = {}
    last = None
    for s in range(seq.num_segments):
        first, end = seq.segment_range(s)
        # the weights 0 (the quantiser before issue 14, WEIGHT_CANDIDATES patched below): the
        # temporal residuals this script measures are then the coded ones
        tq, modes, _ = quantised_transforms(model, model.transforms[first:end], bl, cfg)
        d = transforms.transform_residuals(tq, ident, modes)          # temporal innovations
        dp = np.where(has_parent, d[:, np.maximum(parent, 0)], 0)
        cont = d.copy()
        if last is not None:
            cont[0] = tq[0] - last
        dpc = np.where(has_parent, cont[:, np.maximum(parent, 0)], 0)
        tr = (ENTRY_CLASS == 2)[None, None, :]
        for label, r in (("now", d), ("parent innovation, translations", np.where(tr, d - dp, d)),
                         ("parent innovation, all classes", d - dp), ("continuation", cont),
                         ("both", np.where(tr, cont - dpc, cont))):
            tot[label] = tot.get(label, 0.0) + shipped_bits(r, parent)
        last = tq[-1]
    print(f"{name:<13} qp {qp} K {K:>3} transforms {tot['now'] / 8:8.0f} B  " +
          "  ".join(f"{k} {v / tot['now']:.4f}" for k, v in tot.items() if k != "now"), flush=True)
    return tot


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--qp", type=int, nargs="+", default=[30])
    p.add_argument("--set", choices=("tuning", "heldout", "both"), default="both")
    p.add_argument("--sequences", nargs="+")
    a = p.parse_args()
    sets = ("tuning", "heldout") if a.set == "both" else (a.set,)
    for which in sets:
        for name, (frames, faces) in sequences(which).items():
            if a.sequences and name not in a.sequences:
                continue
            for qp in a.qp:
                variants(name, frames, faces, qp)
    return 0


if __name__ == "__main__":
    from famc.encoder import transform_rdo
    transform_rdo.WEIGHT_CANDIDATES = (0,)      # the encoder these measurements were made with
    sys.exit(main())
