"""Issue 14 (helper xform17): with fewer parts, would a spatial predictor of the residual levels
make the residual coder cheap enough to pay for them?

    python experiments/xform17_residual_neighbours.py cow

Encodes the sequence at qp 30 with the rule's segmentation bound × 1 and × 2.5, parses
the stream and measures, per segment, the correlation of each residual level with the
mean of its lower-index mesh neighbours' levels (the causal neighbours of the residual
coder, ``lower_neighbours``) and the zeroth-order entropy of the levels before and after
subtracting that mean (docs/transforms.md, issue 14).
"""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from transfer import sequences  # noqa: E402

from famc.bitstream.residual_coding import lower_neighbours  # noqa: E402
from famc.bitstream.stream import parse_stream  # noqa: E402
from famc.bitstream.units import UnitType  # noqa: E402
from famc.encoder.config import EncoderConfig, residual_step_rel, segmentation_bound  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def entropy_bits(v: np.ndarray) -> float:
    _, c = np.unique(np.asarray(v, dtype=np.int64).ravel(), return_counts=True)
    return float(-(c * np.log2(c / c.sum())).sum())


def main() -> int:
    name = sys.argv[1] if len(sys.argv) > 1 else "cow"
    frames, faces = sequences("tuning")[name]
    for scale in (1.0, 2.5):
        cfg = replace(EncoderConfig(qp=30), max_error=segmentation_bound(residual_step_rel(30)) * scale)
        r = encode_animation(frames, faces, cfg)
        parsed = parse_stream(r.data)
        mesh = parsed.of_type(UnitType.MESH)[0]
        V = np.asarray(mesh.q1).shape[0]
        ptr, idx = lower_neighbours(np.asarray(mesh.coded_faces), V)
        count = np.diff(ptr)
        rows = np.repeat(np.arange(V), count)
        before = after = 0.0
        corr = []
        for s in parsed.of_type(UnitType.ANIMATION_SEGMENT):
            L = np.asarray(s.levels, dtype=np.int64)                       # (N, V, 3)
            sums = np.stack([np.stack([np.bincount(rows, L[n, idx, c], minlength=V) for c in range(3)], -1)
                             for n in range(L.shape[0])])
            mean = np.where(count[None, :, None] > 0, sums / np.maximum(count, 1)[None, :, None], 0.0)
            before += entropy_bits(L)
            after += entropy_bits(L - np.rint(mean))
            used = (L != 0) | (mean != 0)
            if used.sum() > 10:
                corr.append(np.corrcoef(L[used], mean[used])[0, 1])
        print(f"{name} bound x {scale}: K {r.num_parts}, residuals "
              f"{r.block_bits['segment_residuals'] / frames[..., 0].size:.3f} bpvf, level entropy "
              f"{before / 8:.0f} B, minus the neighbours' mean {after / 8:.0f} B, correlation per segment "
              + " ".join(f"{c:.2f}" for c in corr), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
