"""Issue 14, rate21: the encoder-only levers on the transforms, measured open loop at equal KG.

Each variant is a set of ``key=value`` config overrides, plus two derived ones:
``lb=N`` (``linear_bits`` = the rule's + N, explicit, so the per-segment search is centred
there) and ``skinfit=N|float`` (the skinning weights fitted against transforms rounded at
``linear_bits + N`` or unrounded; :func:`skin_fit_precision`), ``bound=X`` (``max_error`` = X × the rule's) and ``grid=N`` (``position_bits`` = the rule's + N,
``linear_bits`` following it by the rule).  Every encode runs with ``jobs=1`` so
that its CPU (process_time) is its own.  One JSON line per (sequence, qp, variant): bytes,
KG, parts, each segment's coded ``transform_linear_bits``, CPU.

    python experiments/rate21_levers.py --sequences cow --qp 22 28 34 40 --variant base \
        --variant lb=-1 --out /tmp/rate21/levers.jsonl
    python experiments/rate21_levers.py --compare /tmp/rate21/levers.jsonl

``--compare`` prints each variant's rate ratio to ``base`` at equal KG (famc's rate_ratio,
as benchmarks/rd.py) and its CPU ratio, per sequence.  ``--reverse`` codes the frames in
reverse order ``--every N`` keeps every N-th frame and ``--first N`` the first N frames (held-out variants of the four); the
names of :data:`SAMPLE_SIZES` are built-in samples at larger sizes.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np

from famc.bitstream.stream import parse_stream
from famc.bitstream.units import UnitType
from famc.conformance.evaluation.ratio import rate_ratio
from famc.conformance.metrics import kg_error
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"


@contextlib.contextmanager
def skin_fit_precision(offset: str | None):
    """The skinning weights fitted (pipeline.build_model) against the part transforms rounded
    at ``linear_bits + offset`` (an integer) or not rounded at all (``float``), instead of at
    ``linear_bits``; the segments are coded as always.  ``None``: the encoder as it is."""
    from famc.encoder import transforms
    if offset is None:
        yield
        return
    saved = transforms.quantise_transforms

    def patched(A, bl, bt):
        if offset == "float":
            scaled = np.asarray(A, dtype=np.float64).copy()
        else:
            n = int(offset)
            scaled = saved(A, max(0, bl + n), bt).astype(np.float64)
            scaled[..., :9] *= 2.0 ** (bl - max(0, bl + n))
            return scaled
        scaled[..., :9] *= float(1 << bl)
        scaled[..., 9:] *= float(1 << bt)
        return scaled
    transforms.quantise_transforms = patched
    try:
        yield
    finally:
        transforms.quantise_transforms = saved


def variant_config(qp: int, spec: str) -> tuple[EncoderConfig, str | None]:
    """The config of variant ``spec`` ("base" or comma-separated key=value) at ``qp``."""
    cfg = EncoderConfig(qp=qp, jobs=1)
    skin = None
    if spec == "base":
        return cfg, skin
    rule = cfg.resolved()
    for item in spec.split(","):
        key, value = item.split("=")
        if key == "skinfit":
            skin = value
        elif key == "lb":
            cfg = replace(cfg, linear_bits=max(0, rule.linear_bits + int(value)))
        elif key == "grid":
            cfg = replace(cfg, position_bits=rule.position_bits + int(value))
        elif key == "bound":
            cfg = replace(cfg, max_error=rule.max_error * float(value))
        else:
            kind = type(getattr(cfg, key)) if getattr(cfg, key) is not None else int
            cfg = replace(cfg, **{key: kind(value) if kind is not bool else value == "1"})
    return cfg, skin


#: Held-out built-in samples (encoder/samples.py), larger than their defaults: name -> kwargs.
SAMPLE_SIZES = {"articulated_chain": dict(segments=6, around=16, along=60, frames=200),
                "elastic_wave": dict(nx=60, ny=30, frames=200),
                "affine_parts": dict(parts=8, resolution=24, frames=200),
                "components": dict(pieces=27, groups=5, resolution=8, frames=200)}


def load(name: str, reverse: bool, every: int, first: int | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    if name in SAMPLE_SIZES:
        from famc.encoder.samples import make_sample
        a = make_sample(name, **SAMPLE_SIZES[name])
    else:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
    frames = np.asarray(a.frames)[:first][::every]
    label = name + (f"[:{first}]" if first else "") + (f"/{every}" if every > 1 else "")
    if reverse:
        frames, label = frames[::-1].copy(), label + "-rev"
    return np.ascontiguousarray(frames), a.faces, label


def measure(args: argparse.Namespace) -> None:
    with open(args.out, "a") as out:
        for name in args.sequences:
            frames, faces, label = load(name, args.reverse, args.every, args.first)
            for qp in args.qp:
                for spec in args.variant:
                    cfg, skin = variant_config(qp, spec)
                    t0 = time.process_time()
                    with skin_fit_precision(skin):
                        r = encode_animation(frames, faces, cfg)
                    cpu = time.process_time() - t0
                    segs = parse_stream(r.data).of_type(UnitType.ANIMATION_SEGMENT)
                    row = dict(sequence=label, qp=qp, variant=spec, bytes=len(r.data),
                               bpvf=8 * len(r.data) / frames[..., 0].size,
                               kg=kg_error(frames, r.reconstruction), parts=r.num_parts,
                               bl=[int(s.transform_linear_bits) for s in segs], cpu=cpu,
                               transform_bits=r.block_bits.get("segment_transforms", 0))
                    print(json.dumps(row), file=out, flush=True)
                    print(f"{label} qp {qp} {spec}: {row['bytes']} B KG {row['kg']:.4f} K {row['parts']} "
                          f"bl {row['bl']} cpu {cpu:.1f}", flush=True)


def compare(path: str) -> None:
    rows = [json.loads(line) for line in open(path)]
    by = defaultdict(list)
    for r in rows:
        by[(r["sequence"], r["variant"])].append(r)
    for seq in sorted({r["sequence"] for r in rows}):
        base = by.get((seq, "base"))
        if not base:
            continue
        base_cpu = sum(r["cpu"] for r in base)
        for (s, v), pts in sorted(by.items()):
            if s != seq or v == "base":
                continue
            qps = {r["qp"] for r in pts}
            b = [r for r in base if r["qp"] in qps]
            ratio = rate_ratio([(r["bpvf"], r["kg"]) for r in pts], [(r["bpvf"], r["kg"]) for r in base])
            cpu = sum(r["cpu"] for r in pts) / sum(r["cpu"] for r in b)
            bls = " ".join(f"{r['qp']}:{r['bl']}" for r in sorted(pts, key=lambda r: r["qp"]))
            text = "n/a" if ratio is None else f"{ratio:.4f}"
            print(f"{seq:<16} {v:<28} ratio {text}  cpu {cpu:.2f}  bl {bls}")
        print(f"{seq:<16} {'base':<28} cpu {base_cpu:.1f} s  bl "
              + " ".join(f"{r['qp']}:{r['bl']}" for r in sorted(base, key=lambda r: r["qp"])))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--qp", type=int, nargs="+", default=[22, 28, 34, 40])
    p.add_argument("--variant", action="append", default=[])
    p.add_argument("--reverse", action="store_true")
    p.add_argument("--every", type=int, default=1)
    p.add_argument("--first", type=int, help="keep the first N frames only")
    p.add_argument("--out", default="/tmp/rate21/levers.jsonl")
    p.add_argument("--compare")
    args = p.parse_args(argv)
    if args.compare:
        compare(args.compare)
    else:
        measure(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
