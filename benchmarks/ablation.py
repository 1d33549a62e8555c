"""What each tool buys: famc against itself with one tool changed, at equal KG error.

    python benchmarks/ablation.py [--sequences chicken cow dance horse-gallop] [--variants N ...]

Each variant is encoded at qp 24, 30 and 36; the table gives its rate ratio to
the default encoder at equal KG error (log-log interpolation, as famc-eval),
so 1.10 means the variant needs 10 % more bits for the same quality.
"""
from __future__ import annotations

import argparse
import contextlib
import sys
from dataclasses import replace
from pathlib import Path

from famc.conformance.evaluation.ratio import rate_ratio
from famc.conformance.metrics import kg_error
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder import transform_rdo
from famc.encoder.pipeline import encode_animation

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
QPS = (24, 30, 36)
VARIANTS = {
    "RD search of the bound (effort 1)": dict(effort=1),
    "dead-zone quantiser instead of RDOQ": dict(rdoq=False),
    "plain rounding of the transforms": dict(transform_lambda=0.0),
    "no joint refit of the transforms": dict(refit_transforms=False),
    "faces in input order": dict(keep_face_order=True),
    "no skinning weights (partition only)": dict(weight_bits=0),
    "3 influences instead of 4": dict(max_influences=3),
    "2 influences instead of 4": dict(max_influences=2),
    "plain rounding (no dead zone, no RDOQ)": dict(deadzone=0.5, rdoq=False),
    "segments of 16 frames": dict(segment_frames=16),
    "criterion 'increase'": dict(criterion="increase"),
    "grid and transform precision by trial (grid_rule)": dict(grid_trial=True),
    # An encoder choice without a config key: the encoder only ever tries the weight 0, so every
    # segment codes parent_innovation_weight 0 0 0 (one process: the patch must reach the quantiser).
    "parent innovation weights forced to 0": dict(jobs=1),
}


@contextlib.contextmanager
def _weights_zero():
    saved = transform_rdo.WEIGHT_CANDIDATES
    transform_rdo.WEIGHT_CANDIDATES = (0,)
    try:
        yield
    finally:
        transform_rdo.WEIGHT_CANDIDATES = saved


#: Variants that change the encoder beyond its options.
PATCHES = {"parent innovation weights forced to 0": _weights_zero}


def curve(frames, faces, **options):
    points = []
    for qp in QPS:
        r = encode_animation(frames, faces, replace(EncoderConfig(qp=qp), **options))
        points.append((8 * len(r.data) / frames[..., 0].size, kg_error(frames, r.reconstruction)))
    return points


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--variants", nargs="+", type=int, help="indices of the variants to run (default all)")
    args = p.parse_args(argv)
    names = list(VARIANTS)
    chosen = [names[i] for i in args.variants] if args.variants else names
    print(f"{'variant':<44} " + " ".join(f"{n:>13}" for n in args.sequences), flush=True)
    rows = {name: [] for name in chosen}
    for seq in args.sequences:
        a = read_animation(DATA / f"{seq}.obj", DATA / f"{seq}.pc2")
        base = curve(a.frames, a.faces)
        for name in chosen:
            with PATCHES.get(name, contextlib.nullcontext)():
                rows[name].append(rate_ratio(curve(a.frames, a.faces, **VARIANTS[name]), base))
    for name, ratios in rows.items():
        print(f"{name:<44} " + " ".join(f"{'n/a' if r is None else f'{r:.3f}':>13}" for r in ratios))
    return 0


if __name__ == "__main__":
    sys.exit(main())
