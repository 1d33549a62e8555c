"""Benchmark of animations made of thousands of components (issue 11, part 4).

    python benchmarks/assets_components.py [--triangles 5000] [--frames 5] [--isolated 2000]
        [--profile]

Two assets a production pipeline exports and the test animations lack:

- a *soup* of disjoint moving triangles (hair cards, leaves, debris): every
  triangle its own component, half of them moving with their own smooth
  random affine motion, the other half in groups of ~40 that share one
  motion (so that the part removal has real merging to do);
- the built-in ``articulated_chain`` plus isolated vertices (referenced by no
  face, which :func:`famc.encoder.formats.validate_animation` accepts), each
  riding rigidly on the bone it lies next to, with a little noise.

It prints the CPU time of the soup's encode alone (target: under 10 s for
5000 triangles × 5 frames; the segmentation alone is timed in a separate
run) and, measured in the same run, the encode CPU time of the
chain, of the chain with the isolated vertices (target: within 1.5× of the
chain) and of a welded chain with as many vertices (the isolated vertices
are 7× the chain's, and every vertex costs its residual coding) — in process
and as a whole ``famc-encode`` run on OBJ + PC2 files, the way the issue
measured it (the child process's CPU).  The machine is shared: CPU times,
not wall times, and the load average is printed.
``--profile`` prints the top of a cProfile of each in-process encode.
"""
from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from famc.encoder.config import EncoderConfig
from famc.encoder.pipeline import encode_animation
from famc.encoder.samples import _random_motion, make_sample
from famc.encoder.segmentation import segment


def triangle_soup(triangles: int = 5000, frames: int = 5, shared: float = 0.5, group: int = 40,
                  seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(frames (F, 3T, 3), faces (T, 3), motion id per triangle)`` of disjoint triangles.

    Triangles of side ~0.02 lie at random in the unit cube; a fraction
    ``shared`` of them is dealt into groups of ``group`` that move by one
    affine motion about the group's centroid, every other one moves alone.
    """
    rng = np.random.default_rng(seed)
    centre = rng.uniform(0.0, 1.0, size=(triangles, 1, 3))
    verts = (centre + rng.normal(scale=0.01, size=(triangles, 3, 3))).reshape(-1, 3)
    faces = np.arange(3 * triangles, dtype=np.int64).reshape(-1, 3)
    n_shared = int(round(shared * triangles))
    groups = max(1, n_shared // group)
    motion = np.concatenate([rng.integers(0, groups, n_shared),
                             groups + np.arange(triangles - n_shared)])
    rng.shuffle(motion)
    out = np.empty((frames, 3 * triangles, 3))
    order = np.argsort(motion, kind="stable")
    bounds = np.flatnonzero(np.diff(motion[order])) + 1
    for tris in np.split(order, bounds):
        sel = (3 * tris[:, None] + np.arange(3)).ravel()
        A = _random_motion(rng, frames, angle=0.4, shift=0.05, strain=0.1)
        pts = verts[sel]
        c = pts.mean(axis=0)
        out[:, sel] = np.einsum("fij,nj->fni", A[:, :, :3], pts - c) + c + A[:, None, :, 3]
        out[0, sel] = pts
    return out, faces, motion


def chain_with_isolated(isolated: int = 2000, noise: float = 1e-4,
                        seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(chain frames, chain faces, frames with isolated vertices, their faces)``.

    The isolated vertices are appended after the chain's and no face refers
    to them; each follows the (least-squares) motion of the chain bone
    nearest to it, plus ``noise`` (relative to the diagonal) per frame.
    """
    s = make_sample("articulated_chain")
    frames, faces, bone = s.frames, s.faces, s.labels
    rng = np.random.default_rng(seed)
    x0 = frames[0]
    lo, hi = x0.min(axis=0), x0.max(axis=0)
    pts = rng.uniform(lo, hi, size=(isolated, 3))
    near = bone[np.argmin(((pts[:, None] - x0[None]) ** 2).sum(axis=2), axis=1)]
    extra = np.empty((frames.shape[0], isolated, 3))
    for j in np.unique(near):
        src = np.concatenate([x0[bone == j], np.ones(((bone == j).sum(), 1))], axis=1)
        A = np.linalg.lstsq(src, frames[:, bone == j].transpose(1, 0, 2).reshape(src.shape[0], -1),
                            rcond=None)[0]                        # (4, 3F)
        sel = near == j
        moved = np.concatenate([pts[sel], np.ones((sel.sum(), 1))], axis=1) @ A
        extra[:, sel] = moved.reshape(sel.sum(), -1, 3).transpose(1, 0, 2)
    extra += rng.normal(scale=noise * np.linalg.norm(hi - lo), size=extra.shape)
    extra[0] = pts
    return frames, faces, np.concatenate([frames, extra], axis=1), faces


def _encode(frames: np.ndarray, faces: np.ndarray, profile: bool = False) -> tuple[float, float, int]:
    """(encode CPU seconds, segmentation-alone CPU seconds, parts) of one default encode, in
    process: each timed on its own (process_time: the shared machine's load makes wall time noise)."""
    bound = EncoderConfig().resolved().max_error          # the bound encode_animation uses
    start = time.process_time()
    segment(frames, faces, bound)
    seg_seconds = time.process_time() - start
    prof = cProfile.Profile() if profile else None
    start = time.process_time()
    if prof:
        prof.enable()
    result = encode_animation(frames, faces)
    seconds = time.process_time() - start
    if prof:
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)
    return seconds, seg_seconds, result.num_parts


def _child_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _process(frames: np.ndarray, faces: np.ndarray, folder: Path, name: str) -> float:
    """CPU seconds of ``famc-encode`` on the animation written as OBJ + PC2 (what a user runs),
    its whole process (start-up, reading, encode, writing)."""
    from famc.decoder.formats.obj import write_obj
    from famc.decoder.formats.pc2 import write_pc2
    obj, pc2 = folder / f"{name}.obj", folder / f"{name}.pc2"
    write_obj(obj, frames[0], faces)
    write_pc2(pc2, frames)
    start = _child_cpu()
    subprocess.run([sys.executable, "-c", "from famc.encoder.cli import main; raise SystemExit(main())",
                    "-i", str(obj), "--cache", str(pc2), "-b", str(folder / f"{name}.famc")],
                   check=True, capture_output=True)
    return _child_cpu() - start


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--triangles", type=int, default=5000)
    p.add_argument("--frames", type=int, default=5)
    p.add_argument("--isolated", type=int, default=2000)
    p.add_argument("--profile", action="store_true")
    args = p.parse_args(argv)
    warm = make_sample("articulated_chain", frames=4)
    encode_animation(warm.frames, warm.faces)                       # numba caches, imports
    frames, faces, motion = triangle_soup(args.triangles, args.frames)
    seconds, seg_seconds, K = _encode(frames, faces, args.profile)
    print(f"soup: {args.triangles} triangles x {args.frames} frames "
          f"({np.unique(motion).size} distinct motions): encode alone {seconds:.2f} s CPU "
          f"(target < 10 s {'ok' if seconds < 10 else 'MISSED'}), "
          f"segmentation alone {seg_seconds:.2f} s CPU (a separate run), {K} parts; "
          f"load average {os.getloadavg()[0]:.1f}")
    chain, chain_faces, more, more_faces = chain_with_isolated(args.isolated)
    along = 33 + (more.shape[1] - chain.shape[1] + 5) // 10        # same V, welded
    welded = make_sample("articulated_chain", along=along)
    rows = [("chain", chain, chain_faces), (f"chain + {args.isolated} isolated", more, more_faces),
            (f"welded chain, {welded.frames.shape[1]} vertices", welded.frames, welded.faces)]
    print(f"\n{'animation':<32}{'V':>6}{'parts':>6}{'encode CPU s':>13}{'segment CPU s':>14}{'famc-encode CPU s':>18}")
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for j, (name, f, fa) in enumerate(rows):
            sec, seg, K = _encode(f, fa, args.profile)
            whole = _process(f, fa, Path(tmp), f"a{j}")
            times[j] = sec, whole
            print(f"{name:<32}{f.shape[1]:>6}{K:>6}{sec:>13.2f}{seg:>14.2f}{whole:>18.2f}")
    for label, ref in (("the chain alone", 0), ("the welded chain of equal V", 2)):
        r_in, r_whole = times[1][0] / times[ref][0], times[1][1] / times[ref][1]
        print(f"chain + isolated against {label}: {r_in:.2f}x in process, {r_whole:.2f}x famc-encode "
              f"(target <= 1.5: {'ok' if r_whole <= 1.5 else 'MISSED'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
