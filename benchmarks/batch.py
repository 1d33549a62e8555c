"""famc-batch: N clips encoded serially in one process vs on a LocalCluster, in the same run.

    python benchmarks/batch.py [--clips 8] [--workers 2] [--qp 30] [--samples] [--no-cold]

The clips are the test animations of ``../shared/data`` (or ``$FAMC_SHARED_DATA``:
chicken, cow, dance, horse-gallop) taken in turn until there are ``--clips`` of them (each written
to its own stream), or with ``--samples`` (or without the shared data) larger
versions of the built-in procedural samples.  Printed:

* start-up: numba's kernels compiled on a cold cache (a fresh process with an
  empty ``NUMBA_CACHE_DIR``, skipped by ``--no-cold``) and loaded from a warm
  one, both for famc-batch's warm-up encode; the LocalCluster's start; the
  first task on each worker (import famc, load the cached kernels);
* serial: every clip encoded by the task function in this process, one
  after the other (warm cache, no process start-up: the best serial case);
* cluster: the same clips as famc-batch runs them — warm-up while the
  cluster starts, the tasks, shutdown — and the tasks alone;
* the speed-up, serial / cluster, and a check that both wrote the same bytes;
  with ``--rounds R`` the two alternate R times (the median speed-up is
  printed), since other work on the machine changes its speed from minute
  to minute; each run prints the load average before it and its CPU seconds,
  and the round the speed-up its CPU seconds allow (serial CPU / (cluster
  CPU / workers): what the run would reach with the cores to itself);
* with ``--long F`` (e.g. 2000), one long animation first: ``--long-input``
  (default chicken) tiled in time to F frames (played forth and back, so it
  stays continuous) as OBJ + PC2 in a temporary folder, encoded as whole
  processes by ``famc-encode --jobs 1``, ``famc-encode --jobs 2``,
  ``famc-batch --split-segments never`` (one task) and ``always`` (split), both
  ``--workers 2`` (LocalCluster start and
  warm-up included; its encode alone from the results CSV), each with its wall
  and CPU seconds (the process and its reaped children: forks, nanny, workers)
  and the load average before it, the speed-ups against --jobs 1, the share
  of the model in --jobs 1's CPU (measured in this process: it is built in one
  process whatever the split) and the bound each run's CPU seconds allow on 2
  free cores (cpu of --jobs 1 / (model + (cpu - model) / 2)), and a check that
  the four streams are the same bytes.  ``--no-clips`` skips the many-clips part.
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

DATA = Path(os.environ.get("FAMC_SHARED_DATA", Path(__file__).resolve().parent.parent.parent / "shared" / "data"))
SEQUENCES = ("chicken", "cow", "dance", "horse-gallop")
_WARM = "from famc.encoder.batch.cli import warm_up; from famc.encoder.config import EncoderConfig; " \
        "print(warm_up(EncoderConfig()))"


def _sample_clips(folder: Path, n: int) -> list[tuple[str, str]]:
    """``n`` procedural clips (a few seconds each) written as OBJ + PC2 into ``folder``."""
    from famc.decoder.formats import write_animation
    from famc.decoder.formats.obj import write_obj
    from famc.encoder.samples import make_sample
    kinds = [("articulated_chain", dict(around=24, along=80, frames=160)),
             ("elastic_wave", dict(nx=60, ny=40, frames=160)),
             ("rigid_parts", dict(resolution=30, frames=160))]
    clips = []
    for i in range(n):
        name, params = kinds[i % len(kinds)]
        s = make_sample(name, seed=i, **params) if name != "elastic_wave" else make_sample(name, **params)
        obj, pc2 = folder / f"{name}{i}.obj", folder / f"{name}{i}.pc2"
        write_obj(obj, s.frames[0], s.faces)
        write_animation(pc2, s.frames, s.faces)
        clips.append((str(obj), str(pc2)))
    return clips


def _shared_clips(n: int) -> list[tuple[str, str]]:
    return [(str(DATA / f"{s}.obj"), str(DATA / f"{s}.pc2")) for s in
            (SEQUENCES[i % len(SEQUENCES)] for i in range(n))]


def _fresh_warm_up(cache_dir: str | None) -> float:
    """famc-batch's warm-up in a fresh process: (seconds of the encode, from its own report)."""
    env = dict(os.environ, **({"NUMBA_CACHE_DIR": cache_dir} if cache_dir else {}))
    out = subprocess.run([sys.executable, "-c", _WARM], check=True, capture_output=True, text=True, env=env)
    return float(out.stdout.split()[-1])


def _tasks(clips: list[tuple[str, str]], out: Path, qp: int) -> dict:
    from famc.encoder.batch.task import Task
    from famc.encoder.config import from_options
    config = from_options(None, qp=qp)
    return {i: Task(obj, pc2, str(out / f"clip{i:03d}.famc"), config) for i, (obj, pc2) in enumerate(clips)}


def _serial(tasks: dict) -> float:
    from famc.encoder.batch.task import encode_task
    start = time.perf_counter()
    for task in tasks.values():
        assert encode_task(task).ok
    return time.perf_counter() - start


def _worker_start(workers: int) -> tuple[float, list[float], float]:
    """LocalCluster start, each worker's first task (import famc, load the kernels), shutdown."""
    from famc.encoder.batch.cli import dask_client, warm_up
    from famc.encoder.config import EncoderConfig
    start = time.perf_counter()
    with dask_client(None, workers) as client:
        up = time.perf_counter() - start
        firsts = []
        for w in client.scheduler_info()["workers"]:
            t = time.perf_counter()
            client.submit(warm_up, EncoderConfig(), workers=[w], pure=False).result()
            firsts.append(time.perf_counter() - t)
        t = time.perf_counter()
    return up, firsts, time.perf_counter() - t


def _cluster(tasks: dict, workers: int) -> dict[str, float]:
    """famc-batch's run (encode_all's steps) on a LocalCluster of ``workers``: stage end times."""
    from famc.encoder.batch.cli import _Background, dask_client, run_tasks, warm_up
    t = {"begin": time.perf_counter()}
    warm = _Background(warm_up, next(iter(tasks.values())).config)
    with dask_client(None, workers) as client:
        t["up"] = time.perf_counter()
        warm.result()
        t["warm"] = time.perf_counter()
        outcomes = run_tasks(client, tasks)
        t["tasks"] = time.perf_counter()
        assert all(o.ok for o in outcomes.values()), [o.error for o in outcomes.values()]
    t["end"] = time.perf_counter()
    return t


def _same_streams(a: Path, b: Path) -> bool:
    names = sorted(p.name for p in a.glob("*.famc"))
    return names == sorted(p.name for p in b.glob("*.famc")) and \
        all((a / n).read_bytes() == (b / n).read_bytes() for n in names)


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the cluster's workers, once closed)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _round(clips: list, tmp: Path, args: argparse.Namespace, k: int) -> tuple[float, float]:
    """One serial run and one cluster run, printed; (whole, tasks-alone) speed-ups."""
    serial_dir, cluster_dir = tmp / f"serial{k}", tmp / f"cluster{k}"
    serial_dir.mkdir()
    cluster_dir.mkdir()
    load, cpu = os.getloadavg()[0], _cpu()
    serial = _serial(_tasks(clips, serial_dir, args.qp))
    serial_cpu = _cpu() - cpu
    print(f"round {k}: serial, one process: {serial:7.2f} s ({serial / len(clips):.2f} s per clip; "
          f"cpu {serial_cpu:.1f} s; load before {load:.1f})")
    load, cpu = os.getloadavg()[0], _cpu()
    t = _cluster(_tasks(clips, cluster_dir, args.qp), args.workers)
    whole, tasks, cluster_cpu = t["end"] - t["begin"], t["tasks"] - t["warm"], _cpu() - cpu
    print(f"round {k}: cluster, whole:      {whole:7.2f} s (start + warm-up {t['warm'] - t['begin']:.2f}, "
          f"tasks {tasks:.2f}, shutdown {t['end'] - t['tasks']:.2f}; cpu {cluster_cpu:.1f} s; "
          f"load before {load:.1f})")
    print(f"round {k}: speed-up serial / cluster {serial / whole:.2f}x whole, {serial / tasks:.2f}x "
          f"tasks alone; streams identical: {_same_streams(serial_dir, cluster_dir)}")
    # On a machine busy with other work the wall times say little; the CPU seconds
    # bound what the same run could reach with its cores to itself.
    print(f"round {k}: bound from the CPU seconds, serial cpu / (cluster cpu / {args.workers}): "
          f"{serial_cpu / (cluster_cpu / args.workers):.2f}x")
    return serial / whole, serial / tasks


def _long_animation(folder: Path, name: str, frames: int) -> tuple[str, str]:
    """``name`` of the shared data tiled forth and back in time to ``frames`` frames (OBJ + PC2)."""
    import numpy as np
    from famc.decoder.formats import write_animation
    from famc.encoder.formats import read_animation
    anim = read_animation(str(DATA / f"{name}.obj"), str(DATA / f"{name}.pc2"))
    forth_back = np.concatenate([anim.frames, anim.frames[::-1]])
    reps = -(-frames // len(forth_back))
    tiled = np.ascontiguousarray(np.concatenate([forth_back] * reps)[:frames], dtype=np.float32)
    obj, pc2 = folder / f"long-{name}.obj", folder / f"long-{name}.pc2"
    (folder / obj.name).write_bytes((DATA / f"{name}.obj").read_bytes())
    write_animation(pc2, tiled, anim.faces)
    return str(obj), str(pc2)


def _timed(cmd: list[str]) -> tuple[float, float, float]:
    """``cmd`` as a process: (wall s, CPU s of it and its reaped children, load average before)."""
    load, before = os.getloadavg()[0], resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, load


def _model_share(obj: str, pc2: str, qp: int) -> tuple[float, float]:
    """CPU seconds of famc-encode --jobs 1's steps in this process: (model build, all of it).

    The model (mesh, segmentation, transforms, weights) is built before any segment,
    in one process whatever the split; the rest is the segments and their assembly.
    """
    from famc.encoder.config import from_options
    from famc.encoder.formats import open_animation
    from famc.encoder.pipeline import encode_animation
    from famc.encoder.segment_coding import local_segments
    marks = {}

    def segments(model, cfg):
        marks["model"] = time.process_time()
        yield from local_segments(model, cfg)
    start = time.process_time()
    anim = open_animation(obj, pc2, check_timing=True)
    encode_animation(anim.frames, anim.faces, from_options(None, qp=qp, jobs=1), fps=anim.fps,
                     segment_coder=segments)
    end = time.process_time()
    return marks["model"] - start, end - start


def _long(tmp: Path, args: argparse.Namespace) -> None:
    """One long animation: famc-encode --jobs 1 and 2, famc-batch split on 2 workers (whole processes)."""
    import csv
    obj, pc2 = _long_animation(tmp, args.long_input, args.long)
    bindir = Path(sys.executable).parent
    options = ["--qp", str(args.qp)]
    out = tmp / "long"
    out.mkdir()
    runs = {f"famc-encode --jobs {j}": ([str(bindir / "famc-encode"), "-i", obj, "--cache", pc2, "-b",
                                          str(out / f"jobs{j}.famc"), "-q", "--jobs", str(j), *options], None)
            for j in (1, 2)}
    for mode, label in (("never", "one task"), ("always", "split")):   # one worker, then both
        runs[f"famc-batch {label}, 2 workers"] = ([str(bindir / "famc-batch"), pc2, "--out", str(out / mode),
                                                   "--workers", "2", "--split-segments", mode, "-q",
                                                   *options], out / mode)
    print(f"long animation: {args.long_input} tiled to {args.long} frames ({os.path.getsize(pc2) // 12 // args.long} "
          f"vertices), qp {args.qp}, whole processes:")
    times = {}
    for name, (cmd, results) in runs.items():
        times[name] = wall, cpu, load = _timed(cmd)
        extra = ""
        if results is not None:
            with open(results / "famc-batch.csv", newline="") as f:
                row = next(csv.DictReader(f))
            extra = f"; encode alone {float(row['encode_s']):.2f} s on {row['worker']}"
        print(f"  {name:<28} wall {wall:7.2f} s  cpu {cpu:7.2f} s  load before {load:5.1f}{extra}")
    base_wall, base_cpu, _ = times["famc-encode --jobs 1"]
    model, whole = _model_share(obj, pc2, args.qp)
    print(f"  in this process, --jobs 1: model {model:.2f} s of {whole:.2f} s CPU ({100 * model / whole:.0f} %); "
          f"the rest (segments, assembly) is what 2 workers share: Amdahl's bound "
          f"{whole / (model + (whole - model) / 2):.2f}x")
    for name, (wall, cpu, _) in times.items():
        if "jobs 1" not in name:
            # The model is built in one process: with it on one core, 2 free cores would run
            # the rest in (its CPU - model) / 2 at best, whatever the load now.  (Its part
            # removal's error rows run in --jobs threads, so this bound is on the low side.)
            print(f"  {name:<28} speed-up over --jobs 1: {base_wall / wall:.2f}x wall; CPU {cpu / base_cpu:.2f}x "
                  f"--jobs 1's; bound its CPU seconds allow on 2 free cores, the model on one, "
                  f"cpu(--jobs 1) / (model + (cpu - model) / 2): {base_cpu / (model + (cpu - model) / 2):.2f}x")
    streams = [(out / "jobs1.famc").read_bytes(), (out / "jobs2.famc").read_bytes(),
               *((out / mode / Path(pc2).with_suffix(".famc").name).read_bytes() for mode in ("never", "always"))]
    print(f"  streams identical: {all(s == streams[0] for s in streams)} ({len(streams[0])} bytes)")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--clips", type=int, default=8)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--qp", type=int, default=30)
    p.add_argument("--rounds", type=int, default=1, help="serial and cluster runs, alternated")
    p.add_argument("--samples", action="store_true", help="procedural clips, not ../shared/data")
    p.add_argument("--no-cold", action="store_true", help="skip the cold-cache compile (30-50 s)")
    p.add_argument("--long", type=int, metavar="F", help="also one long animation of F frames, split")
    p.add_argument("--long-input", default="chicken", choices=SEQUENCES)
    p.add_argument("--no-clips", action="store_true", help="skip the many-clips part")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if args.long:
            _long(tmp, args)
        if args.no_clips:
            return 0
        shared = not args.samples and all((DATA / f"{s}.pc2").is_file() for s in SEQUENCES)
        clips = _shared_clips(args.clips) if shared else _sample_clips(tmp, args.clips)
        print(f"{len(clips)} clips ({'shared data' if shared else 'procedural samples'}), qp {args.qp}, "
              f"{args.workers} workers, {os.cpu_count()} cores")
        print("start-up:")
        if not args.no_cold:
            print(f"  warm-up encode, cold numba cache (compiles): {_fresh_warm_up(str(tmp / 'numba')):6.2f} s")
        print(f"  warm-up encode, warm cache (loads):          {_fresh_warm_up(None):6.2f} s")
        up, firsts, down = _worker_start(args.workers)
        print(f"  LocalCluster start {up:.2f} s, first task per worker "
              f"{', '.join(f'{f:.2f}' for f in firsts)} s, shutdown {down:.2f} s")
        ratios = [_round(clips, tmp, args, k) for k in range(1, args.rounds + 1)]
    whole, tasks = zip(*ratios)
    print(f"speed-up serial / cluster, median of {len(ratios)} round(s): "
          f"{statistics.median(whole):.2f}x whole, {statistics.median(tasks):.2f}x tasks alone")
    return 0


if __name__ == "__main__":
    sys.exit(main())
