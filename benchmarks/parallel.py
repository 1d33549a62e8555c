"""``--jobs``: whole-process encode time of this tree at --jobs 1 / 2 against an old tree.

    python benchmarks/parallel.py --old /tmp/ab6428b [--main /tmp/main] [--rounds 3] [--qp 30] [--only chicken] [--jobs 2]
    python benchmarks/parallel.py --stages [--only dance]    # where the serial CPU goes (Amdahl)

Old tree: ``git worktree add /tmp/ab6428b ab6428b`` and its own venv there
(``python3 -m venv .venv && .venv/bin/pip install -e .``); its ``famc-encode``
is run from ``OLD/.venv/bin``, this tree's from this interpreter's ``bin``.
Sequences: chicken, dance (``../shared/data`` or ``$FAMC_SHARED_DATA``) and
``tiled``: 16k vertices × 222 frames, five copies of chicken side by side,
each starting 40 frames later than the one before (so they move differently),
written once as OBJ + PC2 into a temporary folder.  ``--main DIR``: a second
old tree (e.g. the main branch) run in the same rounds and reported the same way,
so both comparisons share one set of new runs.

Every run is ``famc-encode -i OBJ --cache PC2 -b OUT -q --qp QP`` in a process
of its own (reading, encoding, writing: what a user waits for), after one
warm-up encode per tree so every numba kernel comes from the cache.  The
runs of a round alternate (old, new -j1, new -j2, rotated each round: the
shared machine's speed drifts), each printing wall and CPU seconds (its
own and its workers'), the cores it kept busy (CPU / wall) and the load
average before and after it; before each sequence of a round,
:func:`free_cores` measures how many cores the machine leaves this process
(2.00 on a quiet 2-core machine: only then do the wall ratios say what two
cores give).  Printed at the end per sequence: the median over the rounds of
each round's wall ratio old / new -j2, main / new -j2 and new -j1 / new -j2
(paired in the round, so a drift between rounds cancels), the ratios of the
median CPU, and whether the streams are byte-identical (new -j1 and -j2 must
be; old and new may differ where the coding changed since).

The quiet-machine check of issue 15 item 2 (3 rounds, about 6 min)::

    python benchmarks/parallel.py --old /work/wt-walk13b-base --main /work/wt-base9c --rounds 3 --no-stages

Before the runs (and alone with ``--stages``) a serial encode in this
process is timed by CPU seconds of the parts --jobs runs in parallel (the
part removal's error rows, the segment loop — its candidates are the tasks —,
the skinning fit's normal equations, their frames read ahead, and per-vertex
elimination, the reach check beside the segmentation) and the rest: the
parallel fraction p and the speed-up 1 / ((1 − p) + p / 2) it allows on two
free cores.

On a loaded machine the wall ratio says little (the run gets what the
others leave), so the summary prints beside it, per sequence: p in process
and of the whole process (the parallel CPU over new -j1's whole-process
CPU), their Amdahl bounds, the serial CPU of old and new -j1 (a serial
regression shows here), the wall ratio old / new -jN with the load averages
of the runs, and the CPU-based bound old CPU / (new -j1 CPU − (1 − 1/N) ·
parallel CPU): the ratio two free cores would give.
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


def free_cores(seconds: float = 0.3) -> float:
    """How many cores this process gets now: the same GIL-free work (hashing) on one thread,
    then on two, as ``2 · t1 / t2`` (2.0 on two free cores, about 1 when the machine's load
    leaves one core's worth; a wall ratio measured then says little about two cores)."""
    import hashlib
    import threading
    block = b"\0" * (4 << 20)

    def work(n: int) -> None:
        for _ in range(n):
            hashlib.sha256(block).digest()
    t = time.perf_counter()
    n = 1
    while time.perf_counter() - t < seconds / 4:      # calibrate n to about seconds / 2
        work(n)
        n *= 2
    t = time.perf_counter()
    work(n)
    one = time.perf_counter() - t
    t = time.perf_counter()
    helper = threading.Thread(target=work, args=(n,))
    helper.start()
    work(n)
    helper.join()
    return 2.0 * one / (time.perf_counter() - t)


def _variants(old: Path | None, jobs: int, main: Path | None = None) -> dict[str, tuple[Path, list[str]]]:
    new_bin = Path(sys.executable).parent
    variants = {"new-j1": (new_bin, ["--jobs", "1"]), f"new-j{jobs}": (new_bin, ["--jobs", str(jobs)])}
    if main is not None:
        variants = {"main": (main / ".venv" / "bin", []), **variants}
    if old is not None:
        variants = {"old": (old / ".venv" / "bin", []), **variants}
    return variants


def compare(inputs: dict[str, tuple[str, str]], variants: dict[str, tuple[Path, list[str]]],
            rounds: int, qp: int, folder: Path
            ) -> tuple[dict[str, dict[str, tuple[float, float]]], dict[str, list[float]]]:
    """Alternating whole-process runs; prints each run and the median ratios per sequence.

    Returns per sequence the median (wall, CPU) of each variant and the load averages seen.
    """
    for bin_dir, _ in variants.values():        # kernels into the numba cache, imports warm
        subprocess.run([str(bin_dir / "famc-encode"), "--sample", "articulated_chain", "-q",
                        "-b", str(folder / "warm.famc")], check=True)
    names = list(variants)
    times: dict[tuple[str, str], list[tuple[float, float]]] = {}
    loads: dict[str, list[float]] = {}
    streams: dict[tuple[str, str], set[bytes]] = {}
    frees: dict[str, list[float]] = {}
    for r in range(rounds):
        order = names[r % len(names):] + names[:r % len(names)]
        for seq, (obj, pc2) in inputs.items():
            free = free_cores()
            frees.setdefault(seq, []).append(free)
            print(f"round {r + 1} {seq}: free cores {free:.2f} (2.00 = both free)", flush=True)
            for v in order:
                bin_dir, extra = variants[v]
                out = folder / f"{seq}.{v}.famc"
                load = os.getloadavg()[0]
                wall, cpu = _run([str(bin_dir / "famc-encode"), "-i", obj, "--cache", pc2, "-b", str(out),
                                  "-q", "--qp", str(qp), *extra])
                after = os.getloadavg()[0]
                loads.setdefault(seq, []).extend((load, after))
                times.setdefault((seq, v), []).append((wall, cpu))
                streams.setdefault((seq, v), set()).add(out.read_bytes())
                print(f"round {r + 1} {seq:8s} {v:7s} wall {wall:7.2f} s  cpu {cpu:7.2f} s  "
                      f"cores busy {cpu / wall:4.2f}  load {load:5.2f} -> {after:5.2f}", flush=True)
    jn = names[-1]
    print(f"\nmedian over {rounds} rounds of the WALL ratios (and of CPU); > 1: {jn} faster")
    medians = {}
    for seq in inputs:
        med = {v: tuple(statistics.median(x[i] for x in times[seq, v]) for i in (0, 1)) for v in names}
        medians[seq] = med
        same = streams[seq, "new-j1"] == streams[seq, jn] and len(streams[seq, "new-j1"]) == 1
        line = f"{seq:8s}"
        for v in names[:-1]:
            wall = statistics.median(a[0] / b[0] for a, b in zip(times[seq, v], times[seq, jn]))
            line += (f"  {v}/{jn} wall {wall:.3f} "
                     f"cpu {med[v][1] / med[jn][1]:.3f}")
        line += f"  -j1 == -j2 streams: {same}"
        free = statistics.median(frees[seq])
        line += (f"; free cores {free:.2f}" + ("" if free >= 1.8 else
                 " (below 1.8: the machine was busy, the wall ratios do not show two cores)"))
        for base in ("old", "main"):
            if base in names:
                line += f"; {base} == new: {streams[seq, base] == streams[seq, 'new-j1']}"
        print(line)
    return medians, loads


def stages(inputs: dict[str, tuple[str, str]], qp: int) -> dict[str, tuple[float, float]]:
    """CPU seconds of a serial encode's parallel parts and the Amdahl bound of two cores.

    Returns per sequence (CPU seconds of the parts --jobs splits, of the whole encode).
    """
    from famc.encoder import pipeline, segment_coding, skinning
    from famc.encoder.config import EncoderConfig
    from famc.encoder.formats import read_animation
    from famc.encoder.segmentation import merging
    spent = {"error rows": 0.0, "segments": 0.0, "skinning fit": 0.0, "reach check": 0.0}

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
    segment_coding.best_segment = timed(segment_coding.best_segment, "segments")
    # The skinning fit's threaded parts: the normal equations and the per-vertex elimination.
    skinning.normal_equations = timed(skinning.normal_equations, "skinning fit")
    skinning._eliminate = timed(skinning._eliminate, "skinning fit")
    # Runs on a thread beside the segmentation (parallel.alongside).
    pipeline.check_reach = timed(pipeline.check_reach, "reach check")
    out = {}
    for seq, (obj, pc2) in inputs.items():
        a = read_animation(obj, pc2)
        pipeline.encode_animation(a.frames[:70], a.faces, EncoderConfig(qp=qp, jobs=1))   # warm
        for key in spent:
            spent[key] = 0.0
        t = time.process_time()
        pipeline.encode_animation(a.frames, a.faces, EncoderConfig(qp=qp, jobs=1))
        total = time.process_time() - t
        par = sum(spent.values())
        p = par / total
        parts = ", ".join(f"{k} {v:.2f} s" for k, v in spent.items())
        print(f"{seq:8s} serial CPU {total:.2f} s: {parts}, rest {total - par:.2f} s; "
              f"p = {p:.3f}, two free cores allow {amdahl(p, 2):.2f}x", flush=True)
        out[seq] = (par, total)
    return out


def amdahl(p: float, n: int) -> float:
    """The speed-up ``1 / ((1 − p) + p / n)`` of ``n`` free cores on a parallel fraction ``p``."""
    return 1.0 / ((1.0 - p) + p / n)


def summary(medians: dict[str, dict[str, tuple[float, float]]], loads: dict[str, list[float]],
            parallel: dict[str, tuple[float, float]], jobs: int) -> None:
    """Per sequence: p, its Amdahl bound, serial CPU new vs old, wall old / -jN, CPU-based bound.

    The CPU-based bound is what the new tree's -jN would gain on ``jobs``
    free cores: ``old CPU / (new -j1 CPU − (1 − 1/N) · parallel CPU)``, the
    parallel CPU from ``--stages`` (in-process, so p of the whole process is
    a little lower than the in-process one: start-up, reading, writing).
    """
    jn = f"new-j{jobs}"
    print(f"\nper sequence (medians; load average over the runs in brackets); > 1: new faster")
    for seq, med in medians.items():
        if seq not in parallel:         # --no-stages: the serial CPU and the wall ratio only
            for base in ("old", "main"):
                if base in med:
                    print(f"{seq:8s} {base}: serial CPU {base} {med[base][1]:.2f} s new -j1 "
                          f"{med['new-j1'][1]:.2f} s ({base}/new {med[base][1] / med['new-j1'][1]:.3f}); "
                          f"wall {base}/{jn} {med[base][0] / med[jn][0]:.3f} "
                          f"[load {min(loads[seq]):.1f}-{max(loads[seq]):.1f}]")
            continue
        par, total = parallel[seq]
        p_in, cpu1 = par / total, med["new-j1"][1]
        p_proc = par / cpu1
        line = (f"{seq:8s} p {p_in:.3f} (whole process {p_proc:.3f}), Amdahl {amdahl(p_in, jobs):.2f}x "
                f"(whole process {amdahl(p_proc, jobs):.2f}x)")
        for base in ("old", "main"):
            if base in med:
                old_cpu = med[base][1]
                bound = old_cpu / (cpu1 - (1.0 - 1.0 / jobs) * par)
                line += (f"\n    {base}: serial CPU {base} {old_cpu:.2f} s new -j1 {cpu1:.2f} s "
                         f"({base}/new {old_cpu / cpu1:.3f})"
                         f"; wall {base}/{jn} {med[base][0] / med[jn][0]:.3f} "
                         f"[load {min(loads[seq]):.1f}-{max(loads[seq]):.1f}]"
                         f"; CPU-based bound {base}/{jn} {bound:.2f}x")
        print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", type=Path, help="old tree with its .venv (e.g. /tmp/ab6428b)")
    ap.add_argument("--main", type=Path, help="a second old tree with its .venv, run in the same rounds")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--qp", type=int, default=30)
    ap.add_argument("--only", action="append", choices=SEQUENCES, help="a sequence (repeatable)")
    ap.add_argument("--jobs", type=int, default=2, help="N of the new tree's -jN runs (default 2)")
    ap.add_argument("--stages", action="store_true", help="only the serial CPU per stage (Amdahl)")
    ap.add_argument("--no-stages", action="store_true",
                    help="skip the in-process serial encode per stage (the CPU-based bound is then not printed)")
    args = ap.parse_args()
    if args.rounds < 3 and not args.stages:
        print(f"note: {args.rounds} round(s): a median of 3 or more is what the wall ratios need")
    print(f"load average {os.getloadavg()}, cores available {len(os.sched_getaffinity(0))}")
    with tempfile.TemporaryDirectory() as tmp:
        inputs = _inputs(args.only or list(SEQUENCES), Path(tmp))
        parallel = {} if args.no_stages else stages(inputs, args.qp)
        if not args.stages:
            medians, loads = compare(inputs, _variants(args.old, args.jobs, args.main), args.rounds, args.qp,
                                     Path(tmp))
            summary(medians, loads, parallel, args.jobs)
    print(f"load average at the end {os.getloadavg()}")


if __name__ == "__main__":
    main()
