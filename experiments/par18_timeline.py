"""Where the wall time of ``famc-encode --jobs N`` goes: a timeline of the parent and its workers.

    python experiments/par18_timeline.py dance [--jobs 2] [--qp 30] [--png /tmp/dance.png]
    python experiments/par18_timeline.py /path/x.obj /path/x.pc2 --jobs 2

Runs the command line's ``main`` in this process with the encoder's stages
wrapped (monkeypatched here, so the encoder pays nothing when not traced):
each wrapped call appends ``pid, label, depth, wall start, wall end, CPU
start, CPU end`` to a trace file (one ``os.write`` per event, so forked
workers terminated by the parent lose nothing; ``time.perf_counter`` is
CLOCK_MONOTONIC, shared by every process).  Printed: per process, every
top-level span and the idle gaps between them, the time each worker was
busy, the parent's serial stretches (no worker alive) and, with ``--png``,
a plot of the timeline.
"""
from __future__ import annotations

import argparse
import functools
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

T0 = time.perf_counter()
DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
_FD: int | None = None
_DEPTH = defaultdict(int)           # per pid and thread: nesting


def _emit(*fields: object) -> None:
    os.write(_FD, ("\t".join(str(f) for f in fields) + "\n").encode())


def demand() -> float:
    """Seconds this process's threads have been on a CPU or waiting on the run queue
    (/proc/self/task/*/schedstat): runnable time, which the machine's load does not change,
    unlike their CPU time — a thread blocked on the GIL or on I/O is neither."""
    total = 0
    ended = _ENDED.setdefault(os.getpid(), {})
    for tid in os.listdir("/proc/self/task"):
        if int(tid) in ended:
            continue
        try:
            run, wait, _ = open(f"/proc/self/task/{tid}/schedstat").read().split()
        except OSError:                 # the thread ended meanwhile
            continue
        total += int(run) + int(wait)
    return total / 1e9 + sum(ended.values())


#: Per process, the runnable seconds of its threads that ended (gone from /proc), by thread id.
_ENDED: dict[int, dict[int, float]] = {}


def _count_ended_threads() -> None:
    """Every thread adds its runnable time to :data:`_ENDED` as it ends (the pools of
    --jobs start and end threads within a stage)."""
    import threading
    real = threading.Thread.run

    def run(self):
        try:
            real(self)
        finally:
            tid = threading.get_native_id()
            r, w, _ = open(f"/proc/self/task/{tid}/schedstat").read().split()
            _ENDED.setdefault(os.getpid(), {})[tid] = (int(r) + int(w)) / 1e9
    threading.Thread.run = run


def traced(fn, label: str):
    """``fn`` recording its wall and CPU span (nested spans get a greater depth)."""
    import threading

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        key = (os.getpid(), threading.get_ident())
        depth = _DEPTH[key]
        _DEPTH[key] += 1
        w, c, d = time.perf_counter(), time.process_time(), demand()
        try:
            return fn(*args, **kwargs)
        finally:
            _DEPTH[key] -= 1
            thread = "main" if threading.current_thread() is threading.main_thread() else "thread"
            _emit(os.getpid(), label, depth, thread, w, time.perf_counter(), c, time.process_time(),
                  demand() - d)
    return wrapper


def patch(module, name: str, label: str | None = None) -> None:
    setattr(module, name, traced(getattr(module, name), label or name))


def install() -> None:
    """Wrap the stages of an encode (names patched where they are looked up)."""
    t = time.perf_counter()
    from famc.encoder import cli, formats, parallel, pipeline, segment_coding, skinning, transforms, workers
    from famc.encoder.segmentation import api, merging, removal
    _emit(os.getpid(), "imports", 0, "main", T0, time.perf_counter(), 0.0, time.process_time(), 0.0)
    del t
    _count_ended_threads()
    patch(formats, "read_animation", "read input")
    for name in ("validate_animation", "_asset_layout", "order_faces", "quantise_first_frame",
                 "check_reach", "_segmentation", "_skinning", "assemble_stream", "verified",
                 "release_freed_memory", "build_model"):
        patch(pipeline, name)
    for name in ("segment_candidate", "chosen_segment"):
        patch(segment_coding, name)
    pipeline.transforms = type(sys)("transforms_traced")
    for name in dir(transforms):
        if not name.startswith("__"):
            setattr(pipeline.transforms, name, getattr(transforms, name))
    for name in ("fit_part_transforms", "quantise_transforms", "refit_for_skinning", "choose_modes"):
        patch(pipeline.transforms, name)
    segment_coding.transforms = pipeline.transforms
    for name in ("canonical_motion", "decimate", "build_partition", "remove_parts", "canonical_order",
                 "_components", "loose_vertices", "affine_transforms"):
        patch(api, name)
    for name in ("influence_sets", "prune_influences", "sparsify"):
        patch(skinning, name)
    patch(merging, "few_error_rows", "error rows")
    removal.few_error_rows = merging.few_error_rows
    workers._Workers.__init__ = traced(workers._Workers.__init__, "fork workers")
    workers._Workers.collect = traced(workers._Workers.collect, "wait+recv results")
    workers._Workers.close = traced(workers._Workers.close, "close workers")
    workers._Workers.submit = traced(workers._Workers.submit, "submit")
    workers._run = traced(workers._run, "task")

    def serve(token, conn):                 # workers._serve, the send timed
        workers._worker_signals()
        _emit(os.getpid(), "worker up", 0, "main", time.perf_counter(), time.perf_counter(), 0, 0, 0)
        while True:
            try:
                index = conn.recv()
            except EOFError:
                return
            result = workers._run(token, index)
            w, c, d = time.perf_counter(), time.process_time(), demand()
            conn.send(result)
            _emit(os.getpid(), "send (pickle)", 0, "main", w, time.perf_counter(), c, time.process_time(),
                  demand() - d)
    workers._serve = serve
    cli.main = traced(cli.main, "cli.main")


def load(path: str) -> list[tuple]:
    rows = []
    for line in Path(path).read_text().splitlines():
        pid, label, depth, thread, w0, w1, c0, c1, d = line.split("\t")
        rows.append((int(pid), label, int(depth), thread, float(w0) - T0, float(w1) - T0,
                     float(c1) - float(c0), float(d)))
    return rows


def union(spans: list[tuple[float, float]]) -> float:
    total, end = 0.0, -1e9
    for a, b in sorted(spans):
        if b > end:
            total += b - max(a, end)
            end = b
    return total


def report(rows: list[tuple], parent: int, png: str | None) -> None:
    end = max(r[5] for r in rows)
    print(f"\nwall from script start to the end of cli.main: {end:.2f} s")
    workers = sorted({r[0] for r in rows if r[0] != parent})
    print("\nparent (main thread), spans of depth <= 3: wall, CPU (every thread), runnable threads"
          " on average (on a CPU or waiting for one: 1 = serial, 2 = both cores wanted)")
    for pid, label, depth, thread, a, b, cpu, run in sorted(rows, key=lambda r: r[4]):
        if pid == parent and thread == "main" and depth <= 3 and b - a > 0.02 and label not in (
                "release_freed_memory",):
            # n/a: threads that were not Python's ended within the span (OpenBLAS's pool,
            # shut down by its fork handler), so their time left the count.
            shown = f"{run / (b - a):4.2f}" if run >= 0 else " n/a"
            print(f"  {'  ' * depth}{label:28s} {a:7.2f} -> {b:7.2f}  wall {b - a:6.2f}  cpu {cpu:6.2f}"
                  f"  runnable {shown}")
    for pid, label, depth, thread, a, b, cpu, run in sorted(rows, key=lambda r: r[4]):
        if pid == parent and thread != "main" and b - a > 0.02:
            print(f"  [thread] {label:21s} {a:7.2f} -> {b:7.2f}  wall {b - a:6.2f}  cpu {cpu:6.2f}")
    pool = [(r[4], r[5]) for r in rows if r[1] == "fork workers" and r[0] == parent]
    close = [r[5] for r in rows if r[1] == "close workers" and r[0] == parent]
    for w in workers:
        tasks = [(r[4], r[5]) for r in rows if r[0] == w and r[1] == "task"]
        sends = [(r[4], r[5]) for r in rows if r[0] == w and r[1] == "send (pickle)"]
        up = min(r[4] for r in rows if r[0] == w)
        last = max(r[5] for r in rows if r[0] == w)
        busy = union(tasks) + union(sends)
        gaps = []
        spans = sorted(tasks + sends)
        for (a0, b0), (a1, b1) in zip(spans, spans[1:]):
            if a1 - b0 > 0.01:
                gaps.append((b0, a1))
        print(f"\nworker {w}: up at {up:.2f}, last event {last:.2f}; {len(tasks)} tasks "
              f"{union(tasks):.2f} s, sends {union(sends):.2f} s, busy {busy:.2f} of {last - up:.2f} s; "
              f"idle gaps > 10 ms: {len(gaps)} totalling {sum(b - a for a, b in gaps):.2f} s")
        for a, b in gaps[:8]:
            print(f"    idle {a:7.2f} -> {b:7.2f} ({b - a:.2f} s)")
        for r in sorted(rows, key=lambda r: r[4]):
            if r[0] == w and r[1] in ("task", "send (pickle)"):
                print(f"    {r[1]:14s} {r[4]:7.2f} -> {r[5]:7.2f}  wall {r[5] - r[4]:5.2f}  cpu {r[6]:5.2f}"
                      f"  runnable {r[7] / max(r[5] - r[4], 1e-9):4.2f}")
    if pool:
        start, stop = pool[0][0], (close[-1] if close else end)
        print(f"\npool alive {start:.2f} -> {stop:.2f} ({stop - start:.2f} s of {end:.2f} s wall); "
              f"serial before {start:.2f} s, after {end - stop:.2f} s")
    if png:
        _plot(rows, parent, workers, png)


def _plot(rows, parent, workers, png: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    lanes = [(parent, "main"), (parent, "thread"), *((w, "main") for w in workers)]
    fig, ax = plt.subplots(figsize=(16, 1.2 + 1.1 * len(lanes)))
    colours = {}
    cmap = plt.get_cmap("tab20")
    for pid, label, depth, thread, a, b, cpu, _ in rows:
        if label in ("release_freed_memory", "submit", "cli.main") or b - a < 0.005:
            continue
        lane = lanes.index((pid, thread)) if (pid, thread) in lanes else None
        if lane is None:
            continue
        colour = colours.setdefault(label, cmap(len(colours) % 20))
        y = lane + depth * 0.15
        ax.barh(y, b - a, left=a, height=0.14, color=colour, edgecolor="black", linewidth=0.3)
        if b - a > 0.25 and label not in ("task", "send (pickle)"):
            ax.text(a, y, label, fontsize=6, va="center")
    ax.set_yticks(range(len(lanes)))
    ax.set_yticklabels([f"parent {t}" if p == parent else f"worker {p}" for p, t in lanes])
    ax.set_xlabel("wall seconds since the script started")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colours.values()]
    ax.legend(handles, list(colours), fontsize=6, ncol=6, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    print(f"timeline plot: {png}")


def main() -> None:
    global _FD
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("inputs", nargs="+", help="chicken | dance | OBJ PC2")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--qp", type=int, default=30)
    ap.add_argument("--png")
    args = ap.parse_args()
    obj, pc2 = ((str(DATA / f"{args.inputs[0]}.obj"), str(DATA / f"{args.inputs[0]}.pc2"))
                if len(args.inputs) == 1 else args.inputs)
    with tempfile.TemporaryDirectory() as tmp:
        trace = os.path.join(tmp, "trace.tsv")
        _FD = os.open(trace, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
        print(f"load average before {os.getloadavg()}", flush=True)
        install()
        from famc.encoder import cli
        cli.main(["-i", obj, "--cache", pc2, "-b", os.path.join(tmp, "out.famc"), "-q",
                  "--qp", str(args.qp), "--jobs", str(args.jobs)])
        print(f"load average after {os.getloadavg()}")
        report(load(trace), os.getpid(), args.png)


if __name__ == "__main__":
    main()
