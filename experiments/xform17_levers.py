"""Issue 14 (helper xform17): RD of encoder variants on one sequence, against the default.

    python experiments/xform17_levers.py cow --qp 24 30 36 --variant transform_lambda=0.03 --variant max_error_scale=0.5

Each variant is an EncoderConfig option (``key=value``), or ``max_error_scale=F`` (the
rule's segmentation bound × F).  Prints per qp: parts, bpvf, KG, bits per component,
CPU; then the variant's rate ratio to the default at equal KG (KG 0.04–0.6 %) and each
curve's ratio to the MPEG LD reference.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from transfer import KG_RANGE, MPEG_LD, sequences  # noqa: E402

from famc.conformance.evaluation.ratio import rate_ratio  # noqa: E402
from famc.conformance.metrics import kg_error  # noqa: E402
from famc.encoder.config import EncoderConfig, residual_step_rel, segmentation_bound  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def parse(text: str) -> dict:
    out = {}
    for item in filter(None, text.split(",")):
        k, v = item.split("=")
        out[k] = (v == "true") if v in ("true", "false") else (int(v) if v.lstrip("-").isdigit() else float(v))
    return out


def _smoothed(mu: float):
    """segment_coding.quantised_transforms with each segment's fitted trajectories low-passed first:
    A <- (I + mu D2'D2)^-1 A along time (D2 the second difference), the least-squares
    trade of fit against acceleration (what the temporal predictor pays for)."""
    from famc.encoder import segment_coding
    original = segment_coding.quantised_transforms

    def patched(model, A, bl, cfg):
        N = A.shape[0]
        if N >= 3 and mu > 0:
            D = np.diff(np.eye(N), n=2, axis=0)
            M = np.eye(N) + mu * D.T @ D
            A = np.linalg.solve(M, A.reshape(N, -1)).reshape(A.shape)
        return original(model, A, bl, cfg)
    return patched


def point(frames, faces, qp: int, opts: dict) -> dict:
    opts = dict(opts)
    scale = opts.pop("max_error_scale", None)
    mu = opts.pop("smooth", None)
    from famc.encoder import segment_coding
    if not hasattr(segment_coding, "_xf_original"):
        segment_coding._xf_original = segment_coding.quantised_transforms
    segment_coding.quantised_transforms = segment_coding._xf_original if mu is None else _smoothed(mu)
    cfg = EncoderConfig(qp=qp, jobs=opts.pop("jobs", 2), **opts)
    if scale is not None:
        cfg = replace(cfg, max_error=segmentation_bound(residual_step_rel(qp)) * scale)
    t0 = time.process_time()
    r = encode_animation(frames, faces, cfg)
    cpu = time.process_time() - t0
    F, V, _ = frames.shape
    return dict(qp=qp, parts=r.num_parts, bpvf=8 * len(r.data) / (V * F), kg=kg_error(frames, r.reconstruction),
                cpu=cpu, blocks={k: v / (V * F) for k, v in r.block_bits.items()})


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("sequence")
    p.add_argument("--set", default=None)
    p.add_argument("--qp", type=int, nargs="+", default=[24, 30, 36])
    p.add_argument("--variant", action="append", default=[])
    p.add_argument("--no-base", action="store_true")
    p.add_argument("--json", type=Path)
    a = p.parse_args()
    which = a.set or ("tuning" if a.sequence in MPEG_LD else "heldout")
    frames, faces = sequences(which)[a.sequence]
    runs = ([] if a.no_base else [("default", {})]) + [(v, parse(v)) for v in a.variant]
    curves = {}
    for name, opts in runs:
        rows = []
        for qp in a.qp:
            r = point(frames, faces, qp, opts)
            rows.append(r)
            print(f"{a.sequence} {name:<40} qp {qp} K {r['parts']:>4} {r['bpvf']:.4f} bpvf KG {r['kg']:.4f} "
                  f"cpu {r['cpu']:.1f}  " + " ".join(f"{k} {v:.3f}" for k, v in r["blocks"].items()), flush=True)
        curves[name] = rows
    base = curves.get("default")
    for name, rows in curves.items():
        c = [(r["bpvf"], r["kg"]) for r in rows]
        vs = rate_ratio(c, [(r["bpvf"], r["kg"]) for r in base], distortion_range=KG_RANGE) if base else None
        ld = rate_ratio(c, MPEG_LD[a.sequence], distortion_range=KG_RANGE) if a.sequence in MPEG_LD else None
        print(f"{a.sequence} {name:<40} vs default {vs if vs is None else round(vs, 4)}  vs LD "
              f"{ld if ld is None else round(ld, 4)}", flush=True)
    if a.json:
        a.json.write_text(json.dumps(curves, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
