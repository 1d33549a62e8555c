"""Cost of ``vertex_copies( )`` (docs/copies.md 8.1.5) on exporter-like variants of the test animations.

Each animation is cut into UV charts (``variants.grow_charts``), its seams split
(``variants.split_seams``) and the copies found again by
``encoder.welding.coincident_groups``; the grouping is priced by the walk itself
through the counting sink, from the mesh block's initial context states.  Per
variant: copies, bytes, bits per copy, escapes (copies whose source no seam
candidate gives) and the bits of each element.  With ``--order`` the faces are
also reordered by ``encoder.mesh_order.order_faces`` (what the encoder gives the
face coder): the grouping must still round-trip through the coder with the
reordered faces, and its cost is printed beside.

    python experiments/copies_cost.py [names] [--charts 100,300] [--order]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from famc.bitstream import copies as cp
from famc.bitstream import copies_kernels as ck
from famc.bitstream.cabac import sink
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.mesh import MESH_PRE_CTX_STATE
from famc.conformance.evaluation.variants import grow_charts, split_seams
from famc.encoder.formats import read_animation
from famc.encoder.mesh_order import order_faces
from famc.encoder.welding import coincident_groups

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
NAMES = ("chicken", "cow", "dance", "horse-gallop")


def price(faces: np.ndarray, first: np.ndarray) -> tuple[float, dict[str, float], dict[str, int]]:
    """(bits, bits per element name, count per element name) from the initial states."""
    trace = sink.new_trace(ck.MAX_VERTEX_ELEMENTS * first.size)
    ctx = np.array(CabacEncoder(MESH_PRE_CTX_STATE).ctx)
    bits = cp.count_copies(ctx, faces, first, trace)
    rows = trace[trace[:, sink.T_ELEMENT] > 0]
    per_bits = {name: rows[rows[:, sink.T_ELEMENT] == el, sink.T_COST].sum() / sink.ONE_BIT
                for el, name in ck.ELEMENT_NAMES.items()}
    per_count = {name: int((rows[:, sink.T_ELEMENT] == el).sum()) for el, name in ck.ELEMENT_NAMES.items()}
    return bits, per_bits, per_count


def round_trip(faces: np.ndarray, first: np.ndarray) -> int:
    """Bytes of the coded block (with its end); raises if the grouping does not come back."""
    enc = CabacEncoder(MESH_PRE_CTX_STATE)
    cp.encode_copies(enc, faces, first)
    data = enc.finish()
    dec = CabacDecoder(data, pre_ctx_state=MESH_PRE_CTX_STATE)
    got, _ = cp.decode_copies(dec, faces, first.size, num_coded=int(np.count_nonzero(first == np.arange(first.size))))
    dec.finish()
    if not np.array_equal(got, first):
        raise AssertionError("vertex_copies( ) did not round-trip")
    return len(data)


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="?", default=",".join(NAMES))
    ap.add_argument("--charts", default="100,300")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--order", action="store_true", help="also code the faces in order_faces' order")
    args = ap.parse_args(argv)
    print(f"{'variant':<18} {'Vout':>6} {'copies':>6} {'bytes':>6} {'coded':>6} {'bits/copy':>9} {'escapes':>7}"
          f"  bits: flag / cand / open_flag / open_idx / head_idx" + ("   ordered bytes" if args.order else ""))
    for name in args.names.split(","):
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        for charts in (int(c) for c in args.charts.split(",")):
            t = time.perf_counter()
            v = split_seams(a.frames, a.faces, grow_charts(a.faces, charts, seed=args.seed))
            first = coincident_groups(v.frames)
            copies = int(np.count_nonzero(first != np.arange(first.size)))
            bits, per_bits, per_count = price(v.faces, first)
            coded = round_trip(v.faces, first)
            escapes = per_count["copy_src_open_idx"] + per_count["copy_src_head_idx"]
            parts = " / ".join(f"{per_bits[n]:.0f}" for n in ck.ELEMENT_NAMES.values())
            line = (f"{name + '@' + str(charts):<18} {first.size:>6} {copies:>6} {bits / 8:>6.0f} {coded:>6} "
                    f"{bits / max(copies, 1):>9.2f} {escapes:>7}  {parts}")
            if args.order:
                ordered = order_faces(v.faces, first.size)
                line += f"   {price(ordered, first)[0] / 8:.0f} (round trip {round_trip(ordered, first)} B)"
            print(line + f"   [{time.perf_counter() - t:.1f} s]", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
