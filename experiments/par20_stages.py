"""Stage by stage CPU, wall and runnable threads of ``famc-encode``, and its 2-core critical path.

    python experiments/par20_stages.py [--sequences chicken dance] [--jobs 1 2] [--rounds 1] [--python PY]

Each run is ``experiments/par18_timeline.py SEQ --jobs N`` (the encoder's
stages wrapped, in a process of its own; ``--python`` runs it under another
tree's interpreter, which imports that tree's famc).  Printed per run: the
parent's stages (CPU seconds of all its threads, wall, runnable threads on
average — on a CPU or waiting for one, which the machine's load does not
change), the segment workers' CPU, and the *critical path on two free cores*:
each stage's CPU divided by its runnable threads (clamped to 1..2), the
stretches of the parent not inside a listed stage counted serial, and the
segment pool as its busiest worker's CPU.  CPU seconds still grow a little
with the load (caches, hyper-threads); the wall figures are the shared
machine's and say nothing here.

Measured 2026-12-21 10:33-10:37 UTC, load 8-10 (free cores ~1), one round each, qp 30;
CPU seconds (``python experiments/par20_stages.py [--python /work/wt-base11/.venv/bin/python]``)::

                               whole CPU  critical path  CPU/path  imports  decimate  remove_parts (runnable)  skinning (runnable)  pool: busiest worker
    dance   -j1 par20 (313e916)    13.30        12.40       1.07      1.15     0.53     3.41 (1.01)             2.85 (1.00)          -
    dance   -j2 par20 (313e916)    14.80         9.23       1.60      1.17     0.86     3.79 (1.55)             2.78 (1.86)          1.86
    dance   -j2 main 6bcd114       13.92         8.69       1.60      1.30     0.71     3.71 (1.56)             2.23 (1.76)          1.80
    chicken -j2 main 6bcd114       12.95/14.20   8.27/9.10  1.57      1.26-1.30 0.26-0.48 2.65-3.27 (1.40-1.42)  1.86-1.94 (1.85-1.98) 1.96-1.99
    chicken -j2 6e4799b (surface   13.80/13.89   8.48/8.59  1.63      0.98-1.01 0.58-0.61 3.09-3.24 (1.41-1.43)  1.33-1.54 (1.92)    1.99-2.06
                in a fork; reverted)

Round to round the same tree moves 5-15 % (decimate 0.26-0.77 s), so one-round
differences between trees below that are noise.  What the path is made of on
dance -j2: imports 1.2 s and decimate 0.7-0.9 s serial; remove_parts at 1.55
runnable threads (its error rows, 74 % of it by cProfile, are already split in
two; the rest is the greedy loop's numpy glue); skinning at 1.8-1.9; the pool's
busiest worker 1.8-2.1 s.  CPU / path 1.6 is the most two free cores could give
over this tree's own -j2 CPU — and -j2 spends 10-20 % more CPU than -j1.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SPAN = re.compile(r"^(\s+)(\S.*?)\s+([\d.]+) ->\s+([\d.]+)\s+wall\s+([\d.]+)\s+cpu\s+([\d.]+)"
                  r"(?:\s+runnable\s+(\S+))?")
WORKER = re.compile(r"^worker (\d+):")
TASK = re.compile(r"^\s+(task|send \(pickle\))\s+[\d.]+ ->\s+[\d.]+\s+wall\s+[\d.]+\s+cpu\s+([\d.]+)")
#: The parent's stages that partition an encode (children of cli.main / build_model / _segmentation).
LEAVES = ("imports", "_asset_layout", "order_faces", "check_reach", "canonical_motion", "decimate",
          "build_partition", "remove_parts", "fit_part_transforms", "_skinning", "refit_for_skinning",
          "assemble_stream")


def run(python: str, seq: str, jobs: int) -> tuple[dict[str, list[float]], dict[str, float], float]:
    """(stage -> [cpu, wall, runnable]) of the parent's main thread, worker pid -> CPU, cli.main CPU."""
    out = subprocess.run([python, str(HERE / "par18_timeline.py"), seq, "--jobs", str(jobs)],
                         check=True, capture_output=True, text=True).stdout
    stages: dict[str, list[float]] = {}
    workers: dict[str, float] = {}
    worker = None
    for line in out.splitlines():
        w = WORKER.match(line)
        if w:
            worker = w.group(1)
            workers[worker] = 0.0
            continue
        t = TASK.match(line)
        if worker is not None and t:
            workers[worker] += float(t.group(2))
            continue
        m = SPAN.match(line)
        if worker is None and m and not m.group(2).startswith("[thread]"):
            label = m.group(2)
            runnable = float(m.group(7)) if m.group(7) not in (None, "n/a") else 1.0
            cpu, wall = float(m.group(6)), float(m.group(5))
            if label in ("imports", "cli.main") or label in LEAVES:
                got = stages.setdefault(label, [0.0, 0.0, 0.0])
                # the runnable threads of repeated spans, weighted by their wall
                got[2] = (got[2] * got[1] + runnable * wall) / max(got[1] + wall, 1e-9)
                got[0] += cpu
                got[1] += wall
    return stages, workers, stages.get("cli.main", [0.0])[0]


def critical_path(stages: dict[str, list[float]], workers: dict[str, float], jobs: int) -> tuple[float, float, float]:
    """(2-core critical path, whole CPU, the parent's CPU outside the listed stages) in CPU
    seconds (module docstring)."""
    total = stages.get("imports", [0.0])[0] + stages.get("cli.main", [0.0])[0] + sum(workers.values())
    path, listed = 0.0, 0.0
    for label in LEAVES:
        if label not in stages:
            continue
        cpu, _, runnable = stages[label]
        listed += cpu
        if label == "assemble_stream" and workers:
            path += max(max(workers.values()), cpu)
        else:
            path += cpu / min(2.0, max(1.0, runnable))
    rest = stages.get("imports", [0.0])[0] + stages.get("cli.main", [0.0])[0] - listed
    return path + max(rest, 0.0), total, max(rest, 0.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sequences", nargs="+", default=["chicken", "dance"])
    ap.add_argument("--jobs", nargs="+", type=int, default=[1, 2])
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--python", default=sys.executable, help="another tree's .venv/bin/python")
    args = ap.parse_args()
    for seq in args.sequences:
        for jobs in args.jobs:
            for r in range(args.rounds):
                stages, workers, _ = run(args.python, seq, jobs)
                path, total, rest = critical_path(stages, workers, jobs)
                print(f"\n{seq} --jobs {jobs} round {r + 1}: whole CPU {total:.2f} s, "
                      f"2-core critical path {path:.2f} s (CPU / path {total / path:.2f})")
                print(f"  {'stage':22s} {'cpu':>6s} {'wall':>6s} {'runnable':>8s}")
                for label in LEAVES:
                    if label in stages:
                        cpu, wall, runnable = stages[label]
                        print(f"  {label:22s} {cpu:6.2f} {wall:6.2f} {runnable:8.2f}")
                print(f"  {'(rest of the parent)':22s} {rest:6.2f}")
                for pid, cpu in workers.items():
                    print(f"  worker {pid:15s} {cpu:6.2f}")


if __name__ == "__main__":
    main()
