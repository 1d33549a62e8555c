"""The rules' error and bytes across a grid band, and the residual step's pull at its edges.

    python experiments/rc16_staircase.py NAME Q...
"""
import sys
from dataclasses import replace

from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.metrics import kg_error
from famc.encoder.pipeline import encode_animation
from famc.encoder.rc_landing import rule_at

name, qs = sys.argv[1], [float(q) for q in sys.argv[2:]]
a = read_animation(f"/work/shared/data/{name}.obj", f"/work/shared/data/{name}.pc2")
for q in qs:
    base = rule_at(EncoderConfig(jobs=1), q, a.frames[0])
    for label, cfg in [("rule", base), ("step x1.5", replace(base, residual_qstep=round(base.residual_qstep * 1.5))),
                       ("step x2", replace(base, residual_qstep=base.residual_qstep * 2))]:
        r = encode_animation(a.frames, a.faces, cfg)
        print(f"{name} q {q:5.2f} {label:<9} bits {cfg.position_bits} lb {cfg.linear_bits} qstep "
              f"{cfg.residual_qstep:4d} bytes {len(r.data):7d} KG {kg_error(a.frames, r.reconstruction):.4f}",
              flush=True)
