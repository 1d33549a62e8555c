"""CPU cost of the rate control's bound ladder (encoder/rc_segments.py) against one direct
segmentation, and the parts it gives.

    python experiments/rc16_ladder.py NAME...
"""
import sys
import time

from famc.encoder.config import residual_step_rel, segmentation_bound
from famc.encoder.formats import read_animation
from famc.encoder.rc_segments import BoundLadder
from famc.encoder.segmentation import segment


def bound(qp):
    return segmentation_bound(residual_step_rel(qp))


for name in sys.argv[1:]:
    a = read_animation(f"/work/shared/data/{name}.obj", f"/work/shared/data/{name}.pc2")
    segment(a.frames[:8], a.faces, bound(30))           # warm the kernels
    t = time.process_time()
    s = segment(a.frames, a.faces, bound(30))
    direct = time.process_time() - t
    print(f"{name}: direct qp 30: {direct:.2f} s, {s.num_parts} parts", flush=True)
    for top in (38, 34):
        t = time.process_time()
        ladder = BoundLadder(a.frames, a.faces, bound(top))
        line = f"  ladder from qp {top}: decimation {time.process_time() - t:.2f} s"
        for qp in (top, 30, 33, 27, 24):
            t = time.process_time()
            k = ladder.partition_at(bound(qp)).max() + 1
            line += f"; qp {qp}: +{time.process_time() - t:.2f} s {k} parts"
        print(line, flush=True)
