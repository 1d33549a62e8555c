"""Where the seam bytes go (issue 11): per-structure bits of the welded original against the seams variant (qp 30).

    python experiments/seams_split.py dance 100
"""

import sys
from pathlib import Path
from famc.conformance.evaluation.variants import grow_charts, split_seams
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation
DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
name, charts = sys.argv[1], int(sys.argv[2])
a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
r0 = encode_animation(a.frames, a.faces, EncoderConfig(qp=30))
v = split_seams(a.frames, a.faces, grow_charts(a.faces, charts, seed=charts))
r = encode_animation(v.frames, v.faces, EncoderConfig(qp=30))
print(name, charts, "total bytes", len(r0.data), len(r.data))
for k in sorted(set(r0.block_bits) | set(r.block_bits)):
    b0, b1 = r0.block_bits.get(k, 0), r.block_bits.get(k, 0)
    print(f"  {k:<24} {b0/8:>9.0f} B {b1/8:>9.0f} B  diff {(b1-b0)/8:>+8.0f} B")
