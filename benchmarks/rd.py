"""Rate-distortion of famc on the test animations, against the MPEG reference software and Draco.

For each sequence of ``../shared/data`` and each ``--qp``: bytes, bpvf with and
without the first frame and connectivity, KG error, RMSE/diagonal, encode and
decode time, and that the decoder's MD5 equals the encoder's.  Then the rate
ratio against the reference software's DCT and LD modes and Draco at equal KG
error (BRIEF §5: log-log interpolation, averaged over the overlapping KG range
on a log scale).  Our rate counts the first frame and connectivity; the
reference's does not.

    python benchmarks/rd.py [--qp 24 30 36] [--sequences chicken dance]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from famc.bitstream.headers import decoded_md5
from famc.conformance.evaluation.ratio import rate_ratio
from famc.conformance.metrics import kg_error, rmse_rel
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
SEQUENCES = ("chicken", "cow", "dance", "horse-gallop")

#: BRIEF §5: (bpvf, KG %) points of the MPEG-4 FAMC reference software and of Draco.
PEERS = {
    "MPEG DCT": {"chicken": [(2.41, 0.683), (5.06, 0.194), (9.15, 0.050)],
                 "cow": [(6.23, 0.389), (11.19, 0.099), (16.73, 0.025)],
                 "dance": [(3.10, 0.372), (6.17, 0.110), (10.43, 0.028)],
                 "horse-gallop": [(3.51, 0.463), (6.60, 0.117), (10.55, 0.029)]},
    "MPEG LD": {"chicken": [(1.94, 0.650), (3.60, 0.170), (6.19, 0.044)],
                "cow": [(3.47, 0.534), (6.82, 0.139), (11.74, 0.035)],
                "dance": [(2.07, 0.681), (3.85, 0.175), (7.14, 0.045)],
                "horse-gallop": [(2.30, 0.643), (5.13, 0.170), (9.52, 0.044)]},
    "Draco": {"chicken": [(14.4, 0.59), (20.5, 0.146), (26.5, 0.037)],
              "cow": [(10.9, 0.53), (16.6, 0.133), (23.1, 0.033)],
              "dance": [(6.3, 0.63), (9.1, 0.157), (14.4, 0.039)],
              "horse-gallop": [(8.1, 0.58), (11.6, 0.145), (16.8, 0.036)]},
}


def run(name: str, qps: list[int], segment_frames: int) -> list[dict]:
    anim = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
    F, V, _ = anim.frames.shape
    rows = []
    for qp in qps:
        t0 = time.perf_counter()
        result = encode_animation(anim.frames, anim.faces, EncoderConfig(qp=qp, segment_frames=segment_frames))
        t1 = time.perf_counter()
        decoded = decode(result.data)
        t2 = time.perf_counter()
        same = decoded_md5(decoded.frames) == decoded_md5(result.reconstruction)
        nbytes = len(result.data)
        rows.append(dict(sequence=name, qp=qp, parts=result.num_parts, bytes=nbytes,
                         bpvf=8 * nbytes / (V * F), bpvf_no_mesh=8 * (nbytes - result.mesh_bytes) / (V * F),
                         kg=kg_error(anim.frames, decoded.frames), rmse_rel=rmse_rel(anim.frames, decoded.frames),
                         encode_s=t1 - t0, decode_s=t2 - t1, md5_match=same,
                         blocks={k: v / (V * F) for k, v in result.block_bits.items()}))
        r = rows[-1]
        print(f"{name:<13} qp {qp:>2}  K {r['parts']:>3}  {nbytes:>9} B  {r['bpvf']:6.3f} bpvf "
              f"({r['bpvf_no_mesh']:6.3f} w/o mesh)  KG {r['kg']:.4f} %  RMSE/diag {r['rmse_rel']:.2e}  "
              f"enc {r['encode_s']:6.2f} s  dec {r['decode_s']:5.2f} s  md5 {'ok' if same else 'MISMATCH'}",
              flush=True)
        print("              bpvf by component: " + ", ".join(f"{k} {v:.3f}" for k, v in r["blocks"].items()))
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--qp", type=int, nargs="+", default=[22, 28, 34, 40])
    p.add_argument("--sequences", nargs="+", default=list(SEQUENCES))
    p.add_argument("--segment-frames", type=int, default=64)
    args = p.parse_args(argv)
    if not DATA.is_dir():
        print(f"no test data at {DATA}", file=sys.stderr)
        return 1
    table = []
    for name in args.sequences:
        rows = run(name, args.qp, args.segment_frames)
        ours = [(r["bpvf"], r["kg"]) for r in rows]
        ratios = {peer: rate_ratio(ours, curves[name]) for peer, curves in PEERS.items()}
        table.append((name, ratios))
    print("\nrate ratio famc / peer at equal KG (first frame + connectivity counted in ours):")
    print(f"{'sequence':<13} " + " ".join(f"{peer:>10}" for peer in PEERS))
    for name, ratios in table:
        print(f"{name:<13} " + " ".join(f"{'n/a' if v is None else f'{v:.3f}':>10}" for v in ratios.values()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
