"""Where the seam and quad bytes go (issue 11): per-structure bits of the welded original against the seams
variant and its quads (benchmarks/assets.py's variants: charts seed = charts, quads seed 0; qp 30).

    python experiments/seams_split.py dance 100
"""

import sys
from pathlib import Path
from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation
DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
name, charts = sys.argv[1], int(sys.argv[2])
a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
cfg = EncoderConfig(qp=30, jobs=1)
r0 = encode_animation(a.frames, a.faces, cfg)
v = split_seams(a.frames, a.faces, grow_charts(a.faces, charts, seed=charts))
r = encode_animation(v.frames, v.faces, cfg)
P = Polygons.from_lists(merge_quads(v.faces, seed=0))
rq = encode_animation(v.frames, P.fans()[0], cfg, surface=Surface(P))
print(name, charts, "total bytes: welded", len(r0.data), "seams", len(r.data), f"x{len(r.data) / len(r0.data):.3f}",
      "quads", len(rq.data), f"x{len(rq.data) / len(r0.data):.3f}")
print(f"  {'structure':<24} {'welded':>9} {'seams':>9} {'diff':>8} {'quads':>9} {'diff':>8}")
for k in sorted(set(r0.block_bits) | set(r.block_bits) | set(rq.block_bits)):
    b0, b1, b2 = (x.block_bits.get(k, 0) / 8 for x in (r0, r, rq))
    print(f"  {k:<24} {b0:>9.0f} {b1:>9.0f} {b1 - b0:>+8.0f} {b2:>9.0f} {b2 - b0:>+8.0f}")
rest = [len(x.data) - sum(x.block_bits.values()) / 8 for x in (r0, r, rq)]
print(f"  {'(headers, transforms' + chr(39) + ' rest)':<24} {rest[0]:>9.0f} {rest[1]:>9.0f} {rest[1] - rest[0]:>+8.0f} "
      f"{rest[2]:>9.0f} {rest[2] - rest[0]:>+8.0f}")
