"""Which quad diagonal recovers the source triangulation of merged quads? (issue 11; measured, not adopted)

    python experiments/asset19_diagonal_rules.py dance chicken cow horse-gallop

variants.merge_quads pairs triangles of the source mesh into quads; the source
diagonal is the shared edge.  Prints the share of quads where the shorter
first-frame diagonal (encoder/triangulate.py today), the Delaunay one (opposite
angles summing below pi) and the shorter mean-over-frames diagonal are the
source's.  Measured: dance 0.903 / 0.909 / 0.903, chicken 0.800 / 0.826 /
0.795, cow 0.871 / 0.900 / 0.866, horse-gallop 0.764 / 0.879 / 0.770.  Coding
with the Delaunay rule moved benchmarks/assets.py's quad rows by -2.7 to +2.3 %
and left dance at 1.070 / 1.093, so it was not adopted.
"""
import sys, numpy as np
from pathlib import Path
from famc.encoder.formats import read_animation
from famc.conformance.evaluation.variants import merge_quads
D = Path('/work/shared/data')
for name in sys.argv[1:]:
    anim = read_animation(D / f'{name}.obj', D / f'{name}.pc2') if (D / f'{name}.pc2').exists() else None
    frames, faces = anim.frames, anim.faces
    x = frames[0].astype(np.float64)
    src = {tuple(sorted(f)) for f in faces.tolist()}
    polys = merge_quads(faces, 0)
    quads = np.array([p for p in polys if len(p) == 4])
    a, b, d, c = (x[quads[:, i]] for i in range(4))   # quad (a, b, d, c) from (a,b,c)+(c,b,d): source diagonal b-c
    # source diagonal: corners 1-3 (b, c)
    short = np.linalg.norm(b - c, axis=1) <= np.linalg.norm(a - d, axis=1)
    def ang(p, q, r):  # angle at p of triangle p q r
        u, v = q - p, r - p
        return np.arccos(np.clip((u * v).sum(1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1), -1, 1))
    # diagonal b-c: opposite angles at a and d; Delaunay keeps it when sum < pi
    dela = ang(a, b, c) + ang(d, c, b) <= ang(b, d, a) + ang(c, a, d)
    # all frames: mean over frames of shorter
    mean_short = (np.linalg.norm(frames[:, quads[:, 1]] - frames[:, quads[:, 3]], axis=2).mean(0)
                  <= np.linalg.norm(frames[:, quads[:, 0]] - frames[:, quads[:, 2]], axis=2).mean(0))
    print(f'{name}: quads {len(quads)}  shorter-first-frame {short.mean():.3f}  delaunay {dela.mean():.3f}  shorter-mean-over-frames {mean_short.mean():.3f}')
