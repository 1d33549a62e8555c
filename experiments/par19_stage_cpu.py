"""CPU per stage of ``famc-encode --jobs N``, this tree against another, in the same run.

    python experiments/par19_stage_cpu.py dance [--other /work/wt-base10] [--jobs 1] [--rounds 2]

Runs ``experiments/par18_timeline.py`` (this tree's copy) once per round under
each tree's interpreter — the other tree's ``.venv`` imports the other tree's
famc — alternating the two, and prints per stage of the parent's main thread
the median CPU seconds (its threads included) of each and their ratio, and
the runnable threads on average (1 = serial, 2 = both cores wanted; with
``--jobs 2``).  CPU seconds, unlike wall seconds, say something on the shared
machine; they still grow a little with its load (caches, hyper-threads), so
the two trees are interleaved.
"""
from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

HERE = Path(__file__).resolve().parent
LINE = re.compile(r"^\s+(\S.*?)\s+[\d.]+ ->\s+[\d.]+\s+wall\s+([\d.]+)\s+cpu\s+([\d.]+)(?:\s+runnable\s+(\S+))?")
#: Stages printed (the timeline's labels), in encode order.
STAGES = ("imports", "cli.main", "_asset_layout", "build_model", "_segmentation", "canonical_motion",
          "decimate", "build_partition", "remove_parts", "fit_part_transforms", "_skinning",
          "prune_influences", "sparsify", "refit_for_skinning", "assemble_stream")


def one_run(python: str, seq: str, jobs: int) -> tuple[dict[str, tuple[float, float]], float]:
    """Per stage (CPU, runnable) of one timeline run, and the parent's whole CPU."""
    out = subprocess.run([python, str(HERE / "par18_timeline.py"), seq, "--jobs", str(jobs)],
                         check=True, capture_output=True, text=True).stdout
    stages: dict[str, tuple[float, float]] = {}
    for line in out.splitlines():
        m = LINE.match(line)
        if m and not line.lstrip().startswith("[thread]") and m.group(1) not in stages:
            runnable = float(m.group(4)) if m.group(4) not in (None, "n/a") else float("nan")
            stages[m.group(1)] = (float(m.group(3)), runnable)
    total = stages.get("imports", (0.0, 0.0))[0] + stages.get("cli.main", (0.0, 0.0))[0]
    return stages, total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sequence", help="chicken | dance | ... (../shared/data)")
    ap.add_argument("--other", type=Path, default=Path("/work/wt-base10"), help="a tree with its .venv")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    trees = {"other": str(args.other / ".venv" / "bin" / "python"), "this": sys.executable}
    got: dict[str, dict[str, list[tuple[float, float]]]] = {k: defaultdict(list) for k in trees}
    totals: dict[str, list[float]] = {k: [] for k in trees}
    for r in range(args.rounds):
        for name in (list(trees) if r % 2 == 0 else list(trees)[::-1]):
            stages, total = one_run(trees[name], args.sequence, args.jobs)
            for label, value in stages.items():
                got[name][label].append(value)
            totals[name].append(total)
            print(f"round {r + 1} {name}: parent CPU {total:.2f} s", flush=True)
    print(f"\n{args.sequence} --jobs {args.jobs}, median of {args.rounds} rounds: CPU s of the parent "
          f"(its threads included), other = {args.other}")
    print(f"{'stage':22s} {'other':>7s} {'this':>7s} {'other/this':>10s} {'runnable o/t':>13s}")
    for label in STAGES:
        if label not in got["other"] and label not in got["this"]:
            continue
        o = [c for c, _ in got["other"].get(label, [])]
        t = [c for c, _ in got["this"].get(label, [])]
        ro = [x for _, x in got["other"].get(label, [])]
        rt = [x for _, x in got["this"].get(label, [])]
        mo, mt = (statistics.median(o) if o else float("nan")), (statistics.median(t) if t else float("nan"))
        ratio = mo / mt if t and mt > 0 else float("nan")
        run = f"{statistics.median(ro) if ro else float('nan'):.2f}/{statistics.median(rt) if rt else float('nan'):.2f}"
        print(f"{label:22s} {mo:7.2f} {mt:7.2f} {ratio:10.3f} {run:>13s}")
    mo, mt = statistics.median(totals["other"]), statistics.median(totals["this"])
    print(f"{'parent total':22s} {mo:7.2f} {mt:7.2f} {mo / mt:10.3f}")


if __name__ == "__main__":
    main()
