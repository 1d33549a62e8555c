"""Where the bytes of the asset variants go (issue 11, quad18): bytes per CABAC structure.

    python experiments/quad18_breakdown.py dance [--charts 100 300] [--qp 30] [--numbering chart|vertex] [--seed N]

Encodes the welded original and the seams / quads variants of
benchmarks/assets.py (same charts and seeds) and prints every structure's
bytes (EncodeResult.block_bits) and its difference to the original, plus the
stream bytes over the original's.

Measured (dance, qp 30, main 9c3c237 = this branch; bytes, structure minus
the original's):

    structure          original  seams100  quads100  seams300  quads300
    mesh_faces             6530     +2360     +2902     +2872     +3504
    mesh_first_frame      11417       -38      +632      -175      +672
    polygon_diagonals         0         0     +1091         0     +1116
    segment_residuals     13192      -133      +809      +204      +772
    vertex_copies             0      +469      +469     +1288     +1288
    vertex_influences     10670       -39       -95        +4      +318
    stream bytes          82753     85192     88575     86823     90424  (x 1.029 1.070 1.049 1.093)

1.05 x is 86890 B: quads100 must lose 1685 B, quads300 3534 B, and seams300
alone is already at 86823 (67 B below it).

Session 12, horse-gallop ``--numbering vertex`` (the welded form with diagonals coded), after
the welded diagonals took the split form's triangulation rule: over the original's 65392 B,
quads 300 spend +1335 B corner_copies, +1344 B welded_vertex_copies, +1386 B
polygon_diagonals and +404 B mesh_faces (+1035 B with the shorter diagonals): 1.058 x.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from assets import DATA, _variants  # noqa: E402

from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("sequence")
    p.add_argument("--charts", type=int, nargs="+", default=[100, 300])
    p.add_argument("--qp", type=int, default=30)
    p.add_argument("--cases", nargs="+", default=["seams", "quads"])
    p.add_argument("--numbering", choices=["chart", "vertex"], default="chart")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    anim = read_animation(DATA / f"{a.sequence}.obj", DATA / f"{a.sequence}.pc2")
    cfg = EncoderConfig(qp=a.qp, jobs=1)
    r0 = encode_animation(anim.frames, anim.faces, cfg)
    rows = {"original": r0}
    for charts in a.charts:
        v, _, cases, _ = _variants(anim.frames, anim.faces, charts, a.seed, a.numbering)
        for label, faces, surface in cases:
            if label in a.cases:
                rows[f"{label}{charts}"] = encode_animation(v.frames, faces, cfg, surface=surface)
    keys = sorted({k for r in rows.values() for k in r.block_bits})
    print(f"{'structure':<22}" + "".join(f"{n:>12}" for n in rows))
    for k in keys:
        b0 = r0.block_bits.get(k, 0) / 8
        cells = [f"{b0:>12.0f}"] + [f"{r.block_bits.get(k, 0) / 8 - b0:>+12.0f}" for n, r in rows.items()
                                    if n != "original"]
        print(f"{k:<22}" + "".join(cells))
    print(f"{'stream bytes':<22}" + "".join(f"{len(r.data):>12}" for r in rows.values()))
    print(f"{'x original':<22}" + "".join(f"{len(r.data) / len(r0.data):>12.4f}" for r in rows.values()))
    print(f"{'parts':<22}" + "".join(f"{r.num_parts:>12}" for r in rows.values()))


if __name__ == "__main__":
    main()
