"""Benchmark of the motion-based segmentation (issue 3): parts, error, time, memory.

    /work/venv/bin/python benchmarks/segmentation.py [--data DIR] [--out DIR]
        [--levels 0.001 0.003 0.01] [--sequences chicken dance] [--no-growth]

For every sequence of ``../shared/data`` and every bound (relative RMS of
the diagonal) it runs both collapse criteria and prints parts K (after
decimation and final), the achieved error, wall time and peak memory
(tracemalloc peak of a second, traced run of the default criterion, plus the
process's peak RSS at the end).  It writes one PNG per sequence — the first
frame coloured by part at the middle bound — to ``--out``
(default ``benchmarks/out/``, git-ignored).  A growth table on synthetic
sheets of growing size shows how time scales against V log V · F.
"""
from __future__ import annotations

import argparse
import os
import resource
import time
import tracemalloc
from pathlib import Path

import numpy as np

from famc.encoder.samples import make_sample
from famc.encoder.segmentation import DEFAULT_CRITERION, Criterion, segment
from famc.encoder.segmentation.picture import render_segmentation

ROOT = Path(__file__).resolve().parent.parent
SEQUENCES = ("chicken", "cow", "dance", "horse-gallop")
TARGET_SECONDS = {"chicken": 5.0, "dance": 10.0, "horse-gallop": 5.0}


def _timed(frames, faces, level, criterion):
    start = time.perf_counter()
    seg = segment(frames, faces, level, criterion=criterion)
    return seg, time.perf_counter() - start


def _traced_peak(frames, faces, level, criterion) -> float:
    """Peak MiB allocated through Python/numpy during one segmentation."""
    tracemalloc.start()
    segment(frames, faces, level, criterion=criterion)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2 ** 20


def bench_sequences(data: Path, names: list[str], levels: list[float], out: Path) -> None:
    from famc.encoder.formats import read_animation
    print(f"{'sequence':<13}{'V':>6}{'F':>5}{'bound':>8} {'criterion':<9}{'K dec':>6}{'K':>5}"
          f"{'error':>9}{'time s':>8}{'peak MiB':>9}  target")
    totals = {c: 0 for c in Criterion}
    for name in names:
        obj, pc2 = data / f"{name}.obj", data / f"{name}.pc2"
        if not (obj.is_file() and pc2.is_file()):
            print(f"{name:<13} (not found in {data})")
            continue
        anim = read_animation(obj, cache=pc2)
        F, V, _ = anim.frames.shape
        segment(anim.frames[:2, :50], anim.faces[np.all(anim.faces < 50, axis=1)], 1e-2)  # warm the JIT cache
        for level in levels:
            for criterion in (DEFAULT_CRITERION, *[c for c in Criterion if c is not DEFAULT_CRITERION]):
                seg, seconds = _timed(anim.frames, anim.faces, level, criterion)
                totals[criterion] += seg.num_parts
                peak = ""
                target = ""
                if criterion is DEFAULT_CRITERION:
                    peak = f"{_traced_peak(anim.frames, anim.faces, level, criterion):.0f}"
                    if name in TARGET_SECONDS:
                        target = f"<= {TARGET_SECONDS[name]:.0f} s " + \
                            ("ok" if seconds <= TARGET_SECONDS[name] else "MISSED")
                    if level == levels[len(levels) // 2]:
                        png = out / f"segmentation-{name}.png"
                        render_segmentation(anim.frames[0], anim.faces, seg.labels, png,
                                            title=f"{name}: {seg.num_parts} parts at "
                                                  f"{level:.1%} RMS of the diagonal")
                if seg.error_sq > seg.bound_sq:
                    target += " BOUND VIOLATED"
                print(f"{name:<13}{V:>6}{F:>5}{level:>8.2%} {criterion.value:<9}{seg.decimated_parts:>6}"
                      f"{seg.num_parts:>5}{seg.error:>9.2e}{seconds:>8.2f}{peak:>9}  {target}")
    print("total parts over all sequences and bounds: "
          + ", ".join(f"{c.value} {n}" for c, n in totals.items()))


def bench_growth(level: float, frames: int) -> None:
    """Time on sheets of growing V at fixed F; the last column should stay flat
    (or fall) if time grows no faster than V log V · F."""
    print(f"\ngrowth: elastic_wave sheets, F={frames}, bound {level:.1%}")
    print(f"{'V':>7}{'K':>6}{'time s':>9}{'µs / (V log2 V · F)':>22}")
    for nx in (32, 64, 96, 128, 181):
        s = make_sample("elastic_wave", nx=nx, ny=nx // 2, frames=frames)
        V = s.frames.shape[1]
        seg, seconds = _timed(s.frames, s.faces, level, DEFAULT_CRITERION)
        print(f"{V:>7}{seg.num_parts:>6}{seconds:>9.2f}{1e6 * seconds / (V * np.log2(V) * frames):>22.4f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=Path(os.environ.get("FAMC_SHARED_DATA", ROOT.parent / "shared" / "data")))
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out")
    p.add_argument("--levels", type=float, nargs="+", default=[1e-3, 3e-3, 1e-2])
    p.add_argument("--sequences", nargs="+", default=list(SEQUENCES))
    p.add_argument("--no-growth", action="store_true")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    bench_sequences(args.data, args.sequences, args.levels, args.out)
    if not args.no_growth:
        bench_growth(3e-3, 50)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\npeak resident memory of the whole run: {rss:.0f} MiB; pictures in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
