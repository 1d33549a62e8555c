"""Bytes, KG error and encoder CPU time of the welded originals (issue 11, canonical segmentation).

    python experiments/canonical_rd.py out.json [--qp 24 30 36] [--sequences chicken cow dance horse-gallop]

Run once per branch (each in its own venv) and compare the JSON files with
``--compare base.json new.json``: rate ratio at equal KG per sequence
(``rate_ratio``, log-log over the overlapping range) and the CPU-time ratio.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from famc.conformance.evaluation.ratio import rate_ratio
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.metrics import kg_error
from famc.encoder.pipeline import encode_animation
from famc.decoder import decode

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def measure(names: list[str], qps: list[int]) -> dict:
    out = {}
    for name in names:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        rows = []
        for qp in qps:
            t = time.process_time()
            r = encode_animation(a.frames, a.faces, EncoderConfig(qp=qp))
            cpu = time.process_time() - t
            kg = kg_error(a.frames, decode(r.data).frames)
            rows.append({"qp": qp, "bytes": len(r.data), "kg": kg, "cpu": cpu})
            print(f"{name:<13} qp {qp} bytes {len(r.data):>8} KG {kg:.5f} cpu {cpu:.1f}", flush=True)
        out[name] = rows
    return out


def compare(base: dict, new: dict) -> None:
    for name in base:
        b, n = base[name], new[name]
        ratio = rate_ratio([(r["bytes"], r["kg"]) for r in n], [(r["bytes"], r["kg"]) for r in b])
        cpu = sum(r["cpu"] for r in n) / sum(r["cpu"] for r in b)
        per = "  ".join(f"qp{x['qp']} {x['bytes']}->{y['bytes']} ({y['bytes'] / x['bytes'] - 1:+.2%})"
                        for x, y in zip(b, n))
        print(f"{name:<13} rate at equal KG {ratio:.4f}  cpu {cpu:.3f}  {per}")


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("out", nargs="?")
    p.add_argument("--qp", type=int, nargs="+", default=[24, 30, 36])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--compare", nargs=2)
    args = p.parse_args()
    if args.compare:
        compare(*(json.loads(Path(f).read_text()) for f in args.compare))
    else:
        res = measure(args.sequences, args.qp)
        tmp = Path(args.out + ".tmp")
        tmp.write_text(json.dumps(res))
        tmp.replace(args.out)
