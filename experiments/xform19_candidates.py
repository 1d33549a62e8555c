"""Encode CPU and bytes of the encoder's parent_innovation_weight candidates (issue 14; xform19 follow-up).

    python experiments/xform19_candidates.py chicken cow

Whole encodes at qp 30, jobs=1, with transform_rdo.WEIGHT_CANDIDATES set to
(0,), (0, 2) and (0, 1, 2), two interleaved rounds in one process; prints the
CPU of each round, the faster round over the weights-0 one, and the bytes over
the weights-0 stream.  Measured on the merge of session 10 (load about 8):
chicken (0, 2) 0.96x CPU / 0.9206x bytes, (0, 1, 2) 1.18x / 0.9206x; cow
1.26x / 0.9736x and 1.26x / 0.9723x (docs/transforms.md).
"""
import sys, time
import numpy as np
from pathlib import Path
from famc.encoder.formats import read_animation
from famc.encoder.config import EncoderConfig
from famc.encoder.pipeline import encode_animation
from famc.encoder import transform_rdo
D = Path('/work/shared/data')
for name in sys.argv[1:]:
    a = read_animation(D / f'{name}.obj', D / f'{name}.pc2')
    encode_animation(a.frames[:8], a.faces, EncoderConfig(qp=30, jobs=1))  # warm
    res = {}
    for rnd in range(2):
        for cands in [(0,), (0, 2), (0, 1, 2)]:
            transform_rdo.WEIGHT_CANDIDATES = cands
            t = time.process_time()
            r = encode_animation(a.frames, a.faces, EncoderConfig(qp=30, jobs=1))
            res.setdefault(cands, []).append((time.process_time() - t, len(r.data)))
    base = min(x[0] for x in res[(0,)])
    for c, v in res.items():
        print(name, c, 'cpu', ' '.join(f'{x[0]:.1f}' for x in v), 'ratio %.2f' % (min(x[0] for x in v) / base), 'bytes', v[0][1], '%.4f' % (v[0][1] / res[(0,)][0][1]), flush=True)
