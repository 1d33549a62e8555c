"""``--jobs``: whole-process encode time of this tree at --jobs 1 / 2 against an old tree.

    python benchmarks/parallel.py --old /tmp/ab6428b [--rounds 3] [--qp 30] [--only chicken]
    python benchmarks/parallel.py --stages [--only dance]    # where the serial CPU goes (Amdahl)

Old tree: ``git worktree add /tmp/ab6428b ab6428b`` and its own venv there
(``python3 -m venv .venv && .venv/bin/pip install -e .``); its ``famc-encode``
is run from ``OLD/.venv/bin``, this tree's from this interpreter's ``bin``.
Sequences: chicken, dance (``../shared/data`` or ``$FAMC_SHARED_DATA``) and
``tiled``: 16k vertices × 222 frames, five copies of chicken side by side,
each starting 40 frames later than the one before (so they move differently),
written once as OBJ + PC2 into a temporary folder.

Every run is ``famc-encode -i OBJ --cache PC2 -b OUT -q --qp QP`` in a process
of its own (reading, encoding, writing: what a user waits for), after one
warm-up encode per tree so every numba kernel comes from the cache.  The
runs of a round alternate (old, new -j1, new -j2, rotated each round: the
shared machine's speed drifts), each printing wall and CPU seconds (its
own and its workers') and the load average before it.  Printed at the end per
sequence: the median wall ratios old / new -j2 and new -j1 / new -j2, the
same ratios of CPU, and whether the streams are byte-identical (new -j1 and
-j2 must be; old and new may differ where the coding changed since).

On a loaded machine the wall ratio says little (the run gets what the
others leave).  ``--stages`` times a serial encode in this process by CPU
seconds of the parts --jobs runs in parallel (the part removal's error
rows, the segment loop) and the rest, and prints the parallel fraction p
and the speed-up 1 / ((1 − p) + p / 2) it allows on two free cores.
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DATA = Path(os.environ.get("FAMC_SHARED_DATA",
                           Path(__file__).resolve().parent.parent.parent / "shared" / "data"))
SEQUENCES = ("chicken", "dance", "tiled")
TILES, TILE_FRAMES, TILE_SHIFT = 5, 222, 40


def _tiled(folder: Path) -> tuple[str, str]:
    """Five chickens side by side, 222 frames each from a different start: 15150 × 222."""
    import numpy as np
    from famc.decoder.formats.obj import write_obj
    from famc.decoder.formats.pc2 import write_pc2
    from famc.encoder.formats import read_animation
    a = read_animation(str(DATA / "chicken.obj"), str(DATA / "chicken.pc2"))
    width = float(np.ptp(a.frames[:, :, 0])) * 1.2
    V = a.frames.shape[1]
    frames = np.concatenate([a.frames[k * TILE_SHIFT:k * TILE_SHIFT + TILE_FRAMES] + [k * width, 0, 0]
                             for k in range(TILES)], axis=1).astype(np.float32)
    faces = np.concatenate([a.faces + k * V for k in range(TILES)])
    obj, pc2 = folder / "tiled.obj", folder / "tiled.pc2"
    write_obj(obj, frames[0], faces)
    write_pc2(pc2, frames)
    return str(obj), str(pc2)


def _inputs(names: list[str], folder: Path) -> dict[str, tuple[str, str]]:
    out = {}
    for name in names:
        out[name] = _tiled(folder) if name == "tiled" else (str(DATA / f"{name}.obj"),
                                                            str(DATA / f"{name}.pc2"))
    return out


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(cmd: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of ``cmd``, its workers' CPU included (they are its waited children)."""
    c, t = _cpu_children(), time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t, _cpu_children() - c


def _variants(old: Path | None) -> dict[str, tuple[Path, list[str]]]:
    new_bin = Path(sys.executable).parent
    variants = {"new-j1": (new_bin, ["--jobs", "1"]), "new-j2": (new_bin, ["--jobs", "2"])}
    if old is not None:
        variants = {"old": (old / ".venv" / "bin", []), **variants}
    return variants


def compare(inputs: dict[str, tuple[str, str]], variants: dict[str, tuple[Path, list[str]]],
            rounds: int, qp: int, folder: Path) -> None:
    """Alternating whole-process runs; prints each run and the median ratios per sequence."""
    for bin_dir, _ in variants.values():        # kernels into the numba cache, imports warm
        subprocess.run([str(bin_dir / "famc-encode"), "--sample", "articulated_chain", "-q",
                        "-b", str(folder / "warm.famc")], check=True)
    names = list(variants)
    times: dict[tuple[str, str], list[tuple[float, float]]] = {}
    streams: dict[tuple[str, str], set[bytes]] = {}
    for r in range(rounds):
        order = names[r % len(names):] + names[:r % len(names)]
        for seq, (obj, pc2) in inputs.items():
            for v in order:
                bin_dir, extra = variants[v]
                out = folder / f"{seq}.{v}.famc"
                load = os.getloadavg()[0]
                wall, cpu = _run([str(bin_dir / "famc-encode"), "-i", obj, "--cache", pc2, "-b", str(out),
                                  "-q", "--qp", str(qp), *extra])
                times.setdefault((seq, v), []).append((wall, cpu))
                streams.setdefault((seq, v), set()).add(out.read_bytes())
                print(f"round {r + 1} {seq:8s} {v:7s} wall {wall:7.2f} s  cpu {cpu:7.2f} s  "
                      f"load {load:5.2f}", flush=True)
    print("\nmedian ratios (wall | cpu); > 1: new -j2 faster")
    for seq in inputs:
        med = {v: [statistics.median(x[i] for x in times[seq, v]) for i in (0, 1)] for v in names}
        same = streams[seq, "new-j1"] == streams[seq, "new-j2"] and len(streams[seq, "new-j1"]) == 1
        line = f"{seq:8s}"
        for v in names[:-1]:
            line += (f"  {v}/new-j2 wall {med[v][0] / med['new-j2'][0]:.3f} "
                     f"cpu {med[v][1] / med['new-j2'][1]:.3f}")
        line += f"  -j1 == -j2 streams: {same}"
        if "old" in names:
            line += f"; old == new: {streams[seq, 'old'] == streams[seq, 'new-j1']}"
        print(line)


def stages(inputs: dict[str, tuple[str, str]], qp: int) -> None:
    """CPU seconds of a serial encode's parallel parts and the Amdahl bound of two cores."""
    from famc.encoder import pipeline
    from famc.encoder.config import EncoderConfig
    from famc.encoder.formats import read_animation
    from famc.encoder.segmentation import merging
    spent = {"error rows": 0.0, "segments": 0.0}

    def timed(fn, key):
        def wrapper(*args, **kwargs):
            t = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[key] += time.process_time() - t
        return wrapper

    merging.few_error_rows = timed(merging.few_error_rows, "error rows")
    from famc.encoder.segmentation import removal
    removal.few_error_rows = merging.few_error_rows
    pipeline.best_segment = timed(pipeline.best_segment, "segments")
    for seq, (obj, pc2) in inputs.items():
        a = read_animation(obj, pc2)
        pipeline.encode_animation(a.frames[:70], a.faces, EncoderConfig(qp=qp, jobs=1))   # warm
        for key in spent:
            spent[key] = 0.0
        t = time.process_time()
        pipeline.encode_animation(a.frames, a.faces, EncoderConfig(qp=qp, jobs=1))
        total = time.process_time() - t
        p = sum(spent.values()) / total
        parts = ", ".join(f"{k} {v:.2f} s" for k, v in spent.items())
        print(f"{seq:8s} serial CPU {total:.2f} s: {parts}, rest {total - sum(spent.values()):.2f} s; "
              f"p = {p:.3f}, two free cores allow {1.0 / ((1.0 - p) + p / 2.0):.2f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", type=Path, help="old tree with its .venv (e.g. /tmp/ab6428b)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--qp", type=int, default=30)
    ap.add_argument("--only", action="append", choices=SEQUENCES, help="a sequence (repeatable)")
    ap.add_argument("--stages", action="store_true", help="serial CPU per stage (Amdahl) instead")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()}, cores available {len(os.sched_getaffinity(0))}")
    with tempfile.TemporaryDirectory() as tmp:
        inputs = _inputs(args.only or list(SEQUENCES), Path(tmp))
        if args.stages:
            stages(inputs, args.qp)
        else:
            compare(inputs, _variants(args.old), args.rounds, args.qp, Path(tmp))


if __name__ == "__main__":
    main()
