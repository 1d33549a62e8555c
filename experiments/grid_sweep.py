"""The separate effects of the first-frame grid, the transform precision and the translation
precision, per sequence (issue 14).

Today ``linear_bits = position_bits − 5`` and translations are in grid steps, so ``position_bits``
+1 also refines the transforms.  Each candidate (g, l, t) codes the rules of qp with
``position_bits`` + g, ``linear_bits`` + l and ``translation_bits`` + t explicit; its cost
R·D^γ (γ: the rules' own slope between qp and qp + 3, measured on the same sequence) is
printed relative to the rules', with the bytes per unit and the bits per CABAC block, so
one sees which structure's bits move.  Full sequences, ``jobs=1``.

    python experiments/grid_sweep.py --set tuning --qp 30
    python experiments/grid_sweep.py --set heldout --qp 30 --cands 0,0,0 1,1,0 1,0,0 0,1,0
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from famc.conformance.metrics import kg_error  # noqa: E402
from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402
from transfer import sequences  # noqa: E402

CANDS = ("1,1,0", "1,0,0", "0,1,0", "0,-1,0", "0,0,1", "1,-1,0", "-1,-1,0", "-1,0,0", "2,1,0")


def _encode(frames, faces, cfg):
    t0 = time.process_time()
    r = encode_animation(frames, faces, cfg)
    sse = float(np.square(r.reconstruction.astype(np.float64) - frames).sum())
    return r, 8.0 * len(r.data), sse, time.process_time() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--set", choices=("tuning", "heldout"), default="heldout")
    p.add_argument("--qp", type=int, nargs="+", default=[30])
    p.add_argument("--sequences", nargs="+")
    p.add_argument("--cands", nargs="+", default=list(CANDS))
    args = p.parse_args(argv)
    cands = [tuple(int(x) for x in c.split(",")) for c in args.cands]
    for name, (frames, faces) in sequences(args.set).items():
        if args.sequences and name not in args.sequences:
            continue
        F, V, _ = frames.shape
        for qp in args.qp:
            rule = EncoderConfig(qp=qp, jobs=1)
            r0, b0, d0, c0 = _encode(frames, faces, rule)
            _, b1, d1, _ = _encode(frames, faces, replace(rule, qp=qp + 3))
            gamma = float(np.clip(-math.log(b0 / b1) / math.log(d0 / d1), 0.1, 1.0))
            cfg0 = r0.config
            units = " ".join(f"{k[:4]} {8 * v / (V * F):.3f}" for k, v in r0.unit_bytes.items() if v > 16)
            blocks = " ".join(f"{k} {v / (V * F):.3f}" for k, v in r0.block_bits.items())
            print(f"{name:<13} qp {qp} gamma {gamma:.2f} pos {cfg0.position_bits} lin {cfg0.linear_bits} "
                  f"K {r0.num_parts} {b0 / (V * F):.3f} bpvf KG {kg_error(frames, r0.reconstruction):.4f} "
                  f"cpu {c0:.0f} s\n    units: {units}\n    blocks: {blocks}", flush=True)
            for g, l, t in cands:
                cfg = replace(rule, position_bits=cfg0.position_bits + g, linear_bits=cfg0.linear_bits + l,
                              translation_bits=cfg0.translation_bits + t)
                try:
                    r, b, d, c = _encode(frames, faces, cfg)
                except Exception as e:          # noqa: BLE001 (a sweep reports and goes on)
                    print(f"    g{g:+d} l{l:+d} t{t:+d}: {type(e).__name__}: {e}", flush=True)
                    continue
                cost = (b / b0) * (d / d0) ** gamma
                diff = " ".join(f"{k[:4]} {8 * (r.unit_bytes.get(k, 0) - v) / (V * F):+.3f}"
                                for k, v in r0.unit_bytes.items() if v > 16)
                print(f"    g{g:+d} l{l:+d} t{t:+d}: cost {cost:.3f}  R {b / b0:.3f} D {d / d0:.3f}  "
                      f"Δunits {diff}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
