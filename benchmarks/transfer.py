"""Does the rate carry over?  famc's RD curve on the four test animations (the tuning set)
and on held-out procedural animations nobody tuned the encoder's rules on (issue 14).

Each run encodes every sequence of a set at several ``--qp`` (``jobs=1``, so the CPU
time of the process is the encoder's) and writes a JSON of (bpvf, KG %, CPU s) rows;
``--compare A.json B.json`` prints B's rate ratio to A's at equal KG (BRIEF §5,
:func:`famc.conformance.evaluation.ratio.rate_ratio`, restricted to KG 0.04–0.6 %),
B's CPU time over A's, and, for the four, each run's ratio to the MPEG reference's LD
mode.  The held-out set (:data:`HELDOUT`) has no reference figures: its ratios are
famc against famc.  Run it with another checkout's interpreter to get that checkout's
curve (the script imports whichever ``famc`` is installed)::

    python benchmarks/transfer.py --set heldout --linear-bits-walk 3 --json after.json
    ../base/.venv/bin/python benchmarks/transfer.py --set heldout --json before.json
    python benchmarks/transfer.py --compare before.json after.json
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

KG_RANGE = (0.04, 0.6)
DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
TUNING = ("chicken", "cow", "dance", "horse-gallop")
MPEG_LD = {"chicken": [(1.94, 0.650), (3.60, 0.170), (6.19, 0.044)],
           "cow": [(3.47, 0.534), (6.82, 0.139), (11.74, 0.035)],
           "dance": [(2.07, 0.681), (3.85, 0.175), (7.14, 0.045)],
           "horse-gallop": [(2.30, 0.643), (5.13, 0.170), (9.52, 0.044)]}


def _smooth_skinned_arm(seed: int = 11) -> tuple[np.ndarray, np.ndarray]:
    """A tube of three bones with *smooth* (sigmoid) linear-blend-skinning weights, a breathing
    bulge and small capture noise: the kind of deformation no procedural sample has."""
    from famc.encoder.samples import _rotation, _smooth, tube
    rng = np.random.default_rng(seed)
    verts, faces = tube(32, 120, 3.0, radius=0.25)
    x = verts[:, 0]
    joints = (1.0, 2.0)
    s = [1.0 / (1.0 + np.exp(-(x - j) / 0.08)) for j in joints]
    w = np.stack([1 - s[0], s[0] * (1 - s[1]), s[0] * s[1]], axis=1)     # (V, 3) partition of unity
    F = 150
    pose = np.tile(np.eye(4), (3, F, 1, 1))
    for b, j in enumerate(joints, start=1):
        R = _rotation(np.array([0.0, 0.2, 1.0]) + 0.3 * rng.normal(size=3), _smooth(rng, F, 1.1))
        local = np.tile(np.eye(4), (F, 1, 1))
        local[:, :3, :3] = R
        local[:, :3, 3] = np.array([j, 0, 0]) - R @ np.array([j, 0, 0])
        pose[b] = pose[b - 1] @ local
    Xh = np.concatenate([verts, np.ones((len(verts), 1))], axis=1)
    moved = np.einsum("bfij,vj->bfvi", pose[:, :, :3, :], Xh)              # (3, F, V, 3)
    out = np.einsum("vb,bfvi->fvi", w, moved)
    t = np.arange(F)[:, None] / (F - 1)
    bulge = 0.03 * np.sin(2 * np.pi * 2 * t) * np.exp(-((x[None] - 1.5) / 0.4) ** 2)
    radial = verts.copy()
    radial[:, 0] = 0
    out += bulge[..., None] * radial[None] / 0.25
    out[1:] += rng.normal(scale=2e-4, size=out[1:].shape)
    out[0] = verts
    return out, faces


def heldout() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The held-out animations: built-in generators at sizes and seeds the tests never use, and
    one smooth-skinned deformation.  Never tune on these."""
    from famc.encoder.samples import affine_parts, articulated_chain, components, elastic_wave
    out = {}
    for name, s in (("chain8", articulated_chain(segments=8, around=24, along=97, frames=160, seed=3)),
                    ("wave", elastic_wave(nx=60, ny=30, frames=120, amplitude=0.2, seed=5)),
                    ("affine6", affine_parts(parts=6, resolution=30, frames=100, seed=2)),
                    ("pieces64", components(pieces=64, groups=8, resolution=6, frames=120, seed=4))):
        out[name] = (s.frames, s.faces)
    out["lbs_arm"] = _smooth_skinned_arm()
    return out


def sequences(which: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``(frames, faces)`` of every sequence of the set ``which`` ('tuning' or 'heldout')."""
    if which == "heldout":
        return heldout()
    from famc.encoder.formats import read_animation
    out = {}
    for name in TUNING:
        anim = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        out[name] = (anim.frames, anim.faces)
    return out


def run(which: str, qps: list[int], options: dict, only: list[str] | None) -> list[dict]:
    """One row per (sequence, qp): bpvf (everything counted), KG %, parts, encoder CPU seconds."""
    from famc.conformance.metrics import kg_error
    from famc.encoder.config import EncoderConfig
    from famc.encoder.pipeline import encode_animation
    rows = []
    for name, (frames, faces) in sequences(which).items():
        if only and name not in only:
            continue
        F, V, _ = frames.shape
        for qp in qps:
            t0 = time.process_time()
            r = encode_animation(frames, faces, EncoderConfig(qp=qp, jobs=1, **options))
            cpu = time.process_time() - t0
            row = dict(sequence=name, qp=qp, parts=r.num_parts, bpvf=8 * len(r.data) / (V * F),
                       kg=kg_error(frames, r.reconstruction), cpu_s=cpu, max_error=r.config.max_error,
                       position_bits=r.config.position_bits, residual_qstep=r.config.residual_qstep)
            rows.append(row)
            print(f"{name:<13} qp {qp:>2}  K {row['parts']:>3}  {row['bpvf']:7.3f} bpvf  "
                  f"KG {row['kg']:.4f} %  cpu {cpu:6.1f} s", flush=True)
    return rows


def _curve(rows: list[dict], name: str) -> list[tuple[float, float]]:
    return [(r["bpvf"], r["kg"]) for r in rows if r["sequence"] == name]


def _clipped_ratio(ours: list, theirs: list) -> float | None:
    """rate_ratio over the overlap of both curves and :data:`KG_RANGE` (log-interpolated)."""
    from famc.conformance.evaluation.ratio import rate_ratio
    return rate_ratio(ours, theirs, distortion_range=KG_RANGE)


def _cpu(rows: list[dict], keys: set) -> dict[str, float]:
    """CPU seconds per sequence over the (sequence, qp) ``keys``."""
    out: dict[str, float] = {}
    for r in rows:
        if (r["sequence"], r["qp"]) in keys:
            out[r["sequence"]] = out.get(r["sequence"], 0.0) + r["cpu_s"]
    return out


def compare(before: Path, after: Path) -> None:
    """Per sequence: after/before rate at equal KG, CPU ratio, and each's ratio to MPEG LD.

    The CPU ratio sums the (sequence, qp) points both runs coded, leaving out each
    run's first point (it carries the numba compilation of a cold cache).
    """
    a, b = json.loads(before.read_text()), json.loads(after.read_text())
    keys = ({(r["sequence"], r["qp"]) for r in a[1:]} & {(r["sequence"], r["qp"]) for r in b[1:]}
            - {(a[0]["sequence"], a[0]["qp"]), (b[0]["sequence"], b[0]["qp"])})
    cpu_a, cpu_b = _cpu(a, keys), _cpu(b, keys)
    names = list(dict.fromkeys(r["sequence"] for r in a))
    fmt = lambda v: "n/a" if v is None else f"{v:.3f}"         # noqa: E731
    print(f"{'sequence':<13} {'after/before':>12} {'cpu ratio':>10} {'before/LD':>10} {'after/LD':>10}")
    logs = []
    for n in names:
        ca, cb = _curve(a, n), _curve(b, n)
        ratio = _clipped_ratio(cb, ca)
        if ratio is not None:
            logs.append(np.log(ratio))
        cpu = cpu_b.get(n, 0.0) / cpu_a[n] if cpu_a.get(n) else None
        ld = MPEG_LD.get(n)
        print(f"{n:<13} {fmt(ratio):>12} {fmt(cpu):>10} {fmt(ld and _clipped_ratio(ca, ld)):>10} "
              f"{fmt(ld and _clipped_ratio(cb, ld)):>10}")
    total = sum(cpu_b.values()) / sum(cpu_a.values())
    print(f"{'geo. mean':<13} {fmt(float(np.exp(np.mean(logs))) if logs else None):>12} {total:10.3f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--set", choices=("tuning", "heldout"), default="heldout")
    p.add_argument("--qp", type=int, nargs="+", default=[22, 28, 34, 40])
    p.add_argument("--sequences", nargs="+")
    p.add_argument("--effort", type=int, default=0)
    p.add_argument("--linear-bits-walk", type=int, default=0)
    p.add_argument("--grid-trial", action="store_true",
                   help="choose position_bits/linear_bits per animation (encoder/grid_rule.py)")
    p.add_argument("--json", type=Path)
    p.add_argument("--compare", type=Path, nargs=2, metavar=("BEFORE", "AFTER"))
    args = p.parse_args(argv)
    if args.compare:
        compare(*args.compare)
        return 0
    options = {"effort": args.effort, "linear_bits_walk": args.linear_bits_walk}
    if args.grid_trial:                 # only then: an older checkout has no such option
        options["grid_trial"] = True
    rows = run(args.set, args.qp, options, args.sequences)
    if args.json:
        tmp = args.json.with_suffix(".tmp")
        tmp.write_text(json.dumps(rows, indent=1))
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
