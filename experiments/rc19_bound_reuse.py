"""What a partition reused from a neighbouring qp costs (rc19, issue 15 item 1).

For each animation and qp: bytes and error of the plain rules, and of the same qp with
the segmentation bound of qp+k (max_error explicit; everything else the rules').
A rate control that builds its first model at q1 and ends at q2 with q1's partition
pays this.

    python experiments/rc19_bound_reuse.py chicken:27 cow:32 dance:31 horse-gallop:32
"""
from __future__ import annotations

import sys
import time
from dataclasses import replace

from famc.encoder.config import EncoderConfig, residual_step_rel, segmentation_bound
from famc.encoder.formats import read_animation
from famc.encoder.metrics import kg_error
from famc.encoder.pipeline import encode_animation

OFFSETS = (0, -3, -2, -1, 1, 2)


def main(argv: list[str]) -> None:
    for spec in argv:
        name, qp = spec.split(":")
        qp = int(qp)
        a = read_animation(f"/work/shared/data/{name}.obj", f"/work/shared/data/{name}.pc2")
        base = None
        for k in OFFSETS:
            cfg = EncoderConfig(jobs=1, qp=qp)
            if k:
                cfg = replace(cfg, max_error=segmentation_bound(residual_step_rel(qp + k)))
            t = time.process_time()
            r = encode_animation(a.frames, a.faces, cfg)
            kg = kg_error(a.frames, r.reconstruction)
            if base is None:
                base = (len(r.data), kg)
            # bytes at equal error along rate ∝ KG^-0.8 (docs/codec.md)
            eq = len(r.data) / base[0] * (kg / base[1]) ** 0.8
            print(f"{name:<13} qp {qp} bound of qp {qp + k:>2}: parts {r.num_parts:>4} bytes {len(r.data):>7} "
                  f"kg {kg:.4f} bytes/rule {len(r.data) / base[0]:.4f} at equal KG {eq:.4f} "
                  f"cpu {time.process_time() - t:.1f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
