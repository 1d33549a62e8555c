"""Held-out variant (issue 11): chicken/cow at 200 charts, seed 7, quads plus pentagons (a quad merged with a neighbouring triangle).

    python experiments/polygon_holdout.py chicken cow [--split]

--split also codes the variant with vertex_order_flag 0 (output order) and
prints both streams' bytes per structure.
"""

import sys, time
import numpy as np
from pathlib import Path
from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation
DATA = Path(__file__).resolve().parents[2] / "shared" / "data"

def pentagons(polys):
    """Merge triangles into an adjacent quad across an edge of opposite direction (once per quad)."""
    edge = {}
    for i, p in enumerate(polys):
        for k in range(len(p)):
            edge[(p[k], p[(k + 1) % len(p)])] = i
    out = [list(p) for p in polys]; dead = set(); grown = set()
    for i, p in enumerate(polys):
        if len(p) != 3 or i in dead:
            continue
        for k in range(3):
            a, b = p[k], p[(k + 1) % 3]
            j = edge.get((b, a))
            if j is None or j in dead or j in grown or len(out[j]) != 4:
                continue
            q = out[j]; c = p[(k + 2) % 3]
            if c in q:
                continue
            m = q.index(b)            # q has b -> a; insert c between b and a
            out[j] = q[:m + 1] + [c] + q[m + 1:]
            dead.add(i); grown.add(j)
            break
    return [p for i, p in enumerate(out) if i not in dead]

def cyc(p):
    i = p.index(min(p)); return tuple(p[i:] + p[:i])

def main():
    split = "--split" in sys.argv
    for name in [n for n in sys.argv[1:] if not n.startswith("--")]:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        r0 = encode_animation(a.frames, a.faces, EncoderConfig(qp=30))
        v = split_seams(a.frames, a.faces, grow_charts(a.faces, 200, seed=7))
        polys = pentagons(merge_quads(v.faces, seed=7))
        P = Polygons.from_lists(polys)
        deg = np.bincount(P.degrees)
        t = time.perf_counter()
        r = encode_animation(v.frames, P.fans()[0], EncoderConfig(qp=30), surface=Surface(P))
        t = time.perf_counter() - t
        d = decode(r.data)
        same = sorted(map(cyc, d.surface.polygons.to_lists())) == sorted(map(cyc, polys))
        print(f"{name} 200 charts seed 7: degrees {dict((k, int(c)) for k, c in enumerate(deg) if c)} "
              f"bytes orig {len(r0.data)} variant {len(r.data)} x{len(r.data)/len(r0.data):.3f} polygons {'same' if same else 'DIFF'} "
              f"mesh bits {r.block_bits.get('mesh_faces')} {r.block_bits.get('polygon_diagonals')} encode {t:.1f}s", flush=True)
        if split:
            r1 = encode_animation(v.frames, P.fans()[0], EncoderConfig(qp=30, vertex_order=False), surface=Surface(P))
            print(f"  output order: variant {len(r1.data)} x{len(r1.data)/len(r0.data):.3f}")
            for k in sorted(set(r.block_bits) | set(r1.block_bits) | set(r0.block_bits)):
                print(f"  {k:<22} orig {r0.block_bits.get(k, 0)/8:>8.0f}  traversal {r.block_bits.get(k, 0)/8:>8.0f}"
                      f"  output order {r1.block_bits.get(k, 0)/8:>8.0f}", flush=True)


if __name__ == "__main__":       # pentagons( ) is imported by quad_diagonals.py
    main()
