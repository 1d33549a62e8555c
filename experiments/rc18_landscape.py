"""The rules' error and bytes at integer qps, and the residual step's pull on each qp's model
(issue 15 item 1: where along qp and step the cheapest stream for a target lies).

    python experiments/rc18_landscape.py NAME QMIN QMAX [--steps 0.6 0.8 1.25 1.6]

Prints per qp: position_bits, linear_bits, rule residual_qstep, bytes, KG, relative RMSE,
CPU of the encode (model build + segments) and of each residual-step re-code on the cached
model (rc_models.ModelCache), with its bytes and errors.
"""
import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from ratecontrol import load  # noqa: E402

from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.metrics import kg_error, rmse_rel  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402
from famc.encoder.rc_models import ModelCache  # noqa: E402

p = argparse.ArgumentParser()
p.add_argument("name")
p.add_argument("qmin", type=int)
p.add_argument("qmax", type=int)
p.add_argument("--steps", nargs="*", type=float, default=[0.7, 1.4])
a = p.parse_args()
frames, faces, _ = load(a.name)
for qp in range(a.qmin, a.qmax + 1):
    cache = ModelCache()
    t = time.process_time()
    r = encode_animation(frames, faces, EncoderConfig(jobs=1, qp=qp), model_builder=cache)
    full = time.process_time() - t
    c = r.config
    line = (f"{a.name} qp {qp} pb {c.position_bits} lb {c.linear_bits} qstep {c.residual_qstep} "
            f"bytes {len(r.data)} kg {kg_error(frames, r.reconstruction):.5f} "
            f"rmse {rmse_rel(frames, r.reconstruction):.4e} cpu {full:.2f}")
    for m in a.steps:
        s = max(1, round(c.residual_qstep * m))
        t = time.process_time()
        rr = encode_animation(frames, faces, replace(c, residual_qstep=s), model_builder=cache)
        line += (f" | x{m}: qstep {s} bytes {len(rr.data)} kg {kg_error(frames, rr.reconstruction):.5f} "
                 f"cpu {time.process_time() - t:.2f}")
    print(line, flush=True)
