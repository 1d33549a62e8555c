"""Decimation outputs of one installation, to compare two of them bit for bit (issue 15 item 2/3).

    .venv/bin/python experiments/decimation_identity.py --out new.npz
    /work/wt-base2f/.venv/bin/python experiments/decimation_identity.py --out old.npz
    python experiments/decimation_identity.py --compare old.npz new.npz

Runs ``decimate`` as :func:`segment` does (canonical numbering, normalised
motion, the loose-piece edges) on the four test animations, the built-in
samples and variants that stress the graph: seams (a sheet cut into strips
with coincident vertices), soups (every triangle its own vertices), sheets
of ``experiments/long_capture.py``, a sheet with shuffled vertex numbering.
Each at the encoder's default bound and at ¼× and 4× of it, with both
criteria.  Saves labels, part count, part errors and collapse count of every
case and the decimation's CPU time (``time.process_time``); ``--compare``
says which cases differ and prints the CPU of both.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from long_capture import sheet_faces, sheet_frames  # noqa: E402

DATA = "/work/shared/data"


def _animations(quick: bool):
    from famc.encoder.formats import read_animation
    from famc.encoder.samples import SAMPLES, make_sample
    names = ["chicken", "dance"] if quick else ["chicken", "cow", "dance", "horse-gallop"]
    for name in names:
        anim = read_animation(os.path.join(DATA, name + ".obj"), os.path.join(DATA, name + ".pc2"))
        yield name, np.asarray(anim.frames, dtype=np.float64), anim.faces
    for name in sorted(SAMPLES):
        for seed in (0, 1):
            try:
                s = make_sample(name, seed=seed)
            except Exception:                           # a sample without a seed
                if seed:
                    continue
                s = make_sample(name)
            yield f"{name}/{seed}", s.frames, s.faces
    if quick:
        return
    for nx, ny, F in ((60, 40, 20), (120, 50, 3), (30, 30, 200)):
        yield f"sheet{nx}x{ny}x{F}", sheet_frames(nx, ny, 0, F, F).astype(np.float64), sheet_faces(nx, ny)
    frames, faces = sheet_frames(80, 40, 0, 12, 12).astype(np.float64), sheet_faces(80, 40)
    perm = np.random.default_rng(3).permutation(frames.shape[1])
    inv = np.empty_like(perm)
    inv[perm] = np.arange(perm.size)
    yield "shuffled80x40", frames[:, perm], inv[faces]
    yield "seams", *_seams(frames, faces, 40)
    for name in ("chicken", "articulated_chain/0"):
        fr, fa = next((f, t) for n, f, t in _animations(True) if n == name)
        yield f"soup-{name}", fr[:, fa.ravel()], np.arange(fa.size).reshape(-1, 3)


def _seams(frames: np.ndarray, faces: np.ndarray, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """The sheet cut into vertical strips of 10 columns: every strip has its own copy of the
    cut columns, so pieces touch at coincident vertices with no edge between them."""
    col = faces // ny
    strip = col.min(axis=1) // 10
    out, faces_out = [], []
    for k in np.unique(strip):
        f = faces[strip == k]
        used = np.unique(f)
        remap = np.full(frames.shape[1], -1)
        remap[used] = np.arange(used.size) + sum(o.shape[1] for o in out)
        out.append(frames[:, used])
        faces_out.append(remap[f])
    return np.concatenate(out, axis=1), np.concatenate(faces_out)


def run(quick: bool, pipeline_frames: bool = True) -> dict[str, np.ndarray]:
    from famc.encoder.config import EncoderConfig
    from famc.encoder.pipeline import segmentation_frames
    from famc.encoder.segmentation.api import canonical_motion
    from famc.encoder.segmentation.decimation import Criterion, decimate
    from famc.encoder.segmentation.loose import loose_edges
    from famc.encoder.segmentation.stats import singleton_stats
    bound = EncoderConfig().resolved().max_error
    out: dict[str, np.ndarray] = {}
    for name, frames, faces in _animations(quick):
        F, V = frames.shape[:2]
        frames = frames[segmentation_frames(F, V)] if pipeline_frames else frames
        F = frames.shape[0]
        rank, frames, faces, diag, scale, motion = canonical_motion(frames, np.asarray(faces, np.int64))
        extra = loose_edges(motion.y, faces)
        for crit in (Criterion.PAPER, Criterion.INCREASE):
            for mult in (0.25, 1.0, 4.0):
                budget = float(bound * mult) ** 2 * (diag / scale) ** 2 * V * F
                stats = singleton_stats(motion.x, motion.y)
                t0 = time.process_time()
                dec = decimate(stats, faces, budget, crit, extra)
                cpu = time.process_time() - t0
                key = f"{name}|{crit.value}|{mult}"
                out[key + "|labels"] = dec.labels
                out[key + "|errors"] = dec.part_errors
                out[key + "|meta"] = np.array([dec.num_parts, dec.collapses, dec.error, cpu])
                print(f"{key:40s} V={V:6d} F={F:4d} parts={dec.num_parts:6d} "
                      f"collapses={dec.collapses:6d} cpu={cpu:7.3f}s", flush=True)
    return out


def compare(old: str, new: str) -> int:
    a, b = np.load(old), np.load(new)
    bad = 0
    cases = sorted({k.rsplit("|", 1)[0] for k in a.files} & {k.rsplit("|", 1)[0] for k in b.files})
    print(f"{'case':40s} {'same':>5} {'old s':>8} {'new s':>8}")
    tot = np.zeros(2)
    for c in cases:
        same = all(a[c + s].shape == b[c + s].shape and
                   np.array_equal(a[c + s].view(np.uint8), b[c + s].view(np.uint8))
                   for s in ("|labels", "|errors")) and np.array_equal(a[c + "|meta"][:3], b[c + "|meta"][:3])
        bad += not same
        t = a[c + "|meta"][3], b[c + "|meta"][3]
        tot += t
        print(f"{c:40s} {str(same):>5} {t[0]:8.3f} {t[1]:8.3f}")
    print(f"{len(cases)} cases, {bad} differ; CPU old {tot[0]:.1f} s, new {tot[1]:.1f} s")
    return 1 if bad else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out")
    p.add_argument("--quick", action="store_true", help="chicken, dance and the samples only")
    p.add_argument("--compare", nargs=2, metavar=("OLD", "NEW"))
    args = p.parse_args()
    if args.compare:
        return compare(*args.compare)
    np.savez(args.out, **run(args.quick))
    return 0


if __name__ == "__main__":
    sys.exit(main())
