"""The rate control's cost against one encode, its accuracy, and its bytes against main's.

    python benchmarks/ratecontrol.py [--sequences chicken cow ...] [--held-out]
                                     [--targets kg:0.15 rmse:1e-3 ...]
                                     [--landing | --one-model] [--old-cache FILE]
                                     [--old-python OLD/.venv/bin/python]

For every animation and target (KG 0.05 / 0.15 / 0.5 %, RMSE 2e-4 and 1e-3 of the
diagonal) prints PASS (within 5 %, at most 1.5x one encode), SLOW, or MISSED
(TargetMissed: its closest encode is measured); the rate control's CPU time over
that of one plain ``encode_animation`` of the setting it ends on
(``result.config``, same process, right after); error/target; what it cost
(:class:`famc.encoder.ratecontrol.Stats`: patch trials, ladders segmented, models
built, probed segments, full passes and of those the residual-step passes that coded only
the segments on a model already built); and its bytes against the old rate control's on the same
input (the tree of ``--old-python``, a subprocess, CPU time of the child), raw
and corrected to equal error along rate ∝ error^-0.8 (docs/codec.md's slope;
below 1.01 is no RD loss).  ``--held-out`` runs animations the rate control was
not tuned on: built-in samples at larger sizes and dance subsampled in time.
``--landing`` measures the opt-in fractional-qp landing (``rate_landing``)
instead of the default qp secant, ``--one-model`` the opt-in one-model landing
(``encode_to_target(one_model=True)``); ``--old-cache FILE`` keeps the old tree's results between runs.  Everything runs on one core (``jobs=1``); the machine is shared, so only CPU
time is compared.  The last line counts the rows meeting each of issue 15 item 1's
conditions (at most 1.5x one encode, within 5 %, bytes at most 1.01x the old tree's) and
all three at once.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from famc.encoder.config import EncoderConfig
from famc.encoder.pipeline import encode_animation
from famc.encoder.ratecontrol import Stats, TargetMissed, encode_to_target

CONFIG = EncoderConfig(jobs=1)
#: --one-model: encode_to_target(one_model=True), the opt-in one-model landing.
ONE_MODEL = False
DATA = Path(os.environ.get("FAMC_SHARED_DATA", Path(__file__).resolve().parent.parent.parent / "shared" / "data"))
SEQUENCES = ["chicken", "cow", "dance", "horse-gallop"]
TARGETS = [("kg", 0.05), ("kg", 0.15), ("kg", 0.5), ("rmse", 2e-4), ("rmse", 1e-3)]
#: Held out (not tuned on): (sample name, keyword arguments), or a capture subsampled in time.
HELD_OUT = {"wave-large": ("elastic_wave", dict(nx=80, ny=40, frames=120)),
            "chain-large": ("articulated_chain", dict(segments=6, around=24, along=120, frames=150)),
            "dance-sub2": ("dance", dict(step=2))}
#: Held out as well: benchmarks/transfer.py's held-out set (--transfer-held-out).
TRANSFER = ("chain8", "wave", "affine6", "pieces64", "lbs_arm")
#: rate ∝ error^-RD_SLOPE near a point (docs/codec.md: rate ∝ KG^-0.8).
RD_SLOPE = 0.8

# The old tree's rate control on the same input: [bytes, error, cpu seconds, qp] as JSON.
_OLD = """
import json, sys, time
from famc.encoder.config import EncoderConfig
from famc.encoder.ratecontrol import encode_to_target
name, kind, target, data, extra = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4], json.loads(sys.argv[5])
from famc.encoder.formats import read_animation
if name.startswith("transfer:"):
    sys.path.insert(0, extra["benchmarks"])
    import transfer
    frames, faces = transfer.heldout()[name[9:]]
elif name.startswith("sample:"):
    from famc.encoder.samples import make_sample
    s = make_sample(name[7:], **extra); frames, faces = s.frames, s.faces
else:
    a = read_animation(f"{data}/{name}.obj", f"{data}/{name}.pc2")
    frames, faces = a.frames[::extra.get("step", 1)], a.faces
start = time.process_time()
try:
    r, e = encode_to_target(frames, faces, EncoderConfig(jobs=1), kind=kind, target=target)
except Exception as exc:
    r, e = getattr(exc, "result", None), getattr(exc, "reached", None)
print(json.dumps([len(r.data), e, time.process_time() - start, r.config.qp]))
"""


def load(name: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Frames, faces and the old tree's arguments for ``name``."""
    from famc.encoder.formats import read_animation
    if name in TRANSFER:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import transfer
        frames, faces = transfer.heldout()[name]
        return frames, faces, [f"transfer:{name}", json.dumps({"benchmarks": str(Path(__file__).resolve().parent)})]
    if name in HELD_OUT:
        base, kwargs = HELD_OUT[name]
        if base in SEQUENCES:
            a = read_animation(DATA / f"{base}.obj", DATA / f"{base}.pc2")
            return a.frames[::kwargs["step"]], a.faces, [base, json.dumps(kwargs)]
        from famc.encoder.samples import make_sample
        s = make_sample(base, **kwargs)
        return s.frames, s.faces, [f"sample:{base}", json.dumps(kwargs)]
    a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
    return a.frames, a.faces, [name, "{}"]


#: --old-cache: a JSON file of the old tree's results by "args kind target" (its bytes and
#: errors are deterministic; its CPU is that of the run that filled the entry).
OLD_CACHE: Path | None = None


def old_rate_control(python: str, args: list[str], kind: str, target: float) -> list | None:
    """[bytes, error, cpu seconds, qp] of the old tree's rate control, or None when it failed."""
    key = f"{args[0]} {args[1]} {kind} {target!r}"
    cache = json.loads(OLD_CACHE.read_text()) if OLD_CACHE is not None and OLD_CACHE.exists() else {}
    if key in cache:
        return cache[key]
    result = _run_old(python, args, kind, target)
    if OLD_CACHE is not None and result is not None:
        cache = json.loads(OLD_CACHE.read_text()) if OLD_CACHE.exists() else {}
        cache[key] = result
        tmp = OLD_CACHE.with_suffix(".tmp")
        tmp.write_text(json.dumps(cache, indent=0))
        tmp.replace(OLD_CACHE)
    return result


def _run_old(python: str, args: list[str], kind: str, target: float) -> list | None:
    run = subprocess.run([python, "-c", _OLD, args[0], kind, repr(target), str(DATA), args[1]],
                         capture_output=True, text=True)
    if run.returncode != 0:
        print(f"  old rate control failed: {run.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
        return None
    return json.loads(run.stdout.strip().splitlines()[-1])


#: Rows measured: (time x one encode, error/target, bytes / the old tree's or None).
ROWS: list[tuple[float, float, float | None]] = []


def measure(name: str, kind: str, target: float, old_python: str | None) -> str:
    frames, faces, args = load(name)
    stats = Stats()
    cpu = time.process_time()
    try:
        result, reached = encode_to_target(frames, faces, CONFIG, kind=kind, target=target, stats=stats,
                                           one_model=ONE_MODEL)
        met = True
    except TargetMissed as missed:
        result, reached, met = missed.result, missed.reached, False
    rc_cpu = time.process_time() - cpu
    cpu = time.process_time()
    encode_animation(frames, faces, result.config)
    one_cpu = time.process_time() - cpu
    ratio = rc_cpu / one_cpu
    verdict = "MISSED" if not met else "PASS" if ratio <= 1.5 else "SLOW"
    line = (f"{name:<12} {kind:>4} {target:<6g} {verdict:<6} cpu x{ratio:4.2f} (one {one_cpu:5.1f} s) "
            f"error/target {reached / target:5.3f} qp {result.config.qp} (prior {stats.predicted_qp:4.1f}) "
            f"qstep {result.config.residual_qstep} trials {stats.trials} ladders {stats.segmentations} "
            f"models {stats.model_builds} probed {stats.probed_segments} full {stats.full_encodes} "
            f"(segments only {stats.recodes}) bytes {len(result.data)}")
    old = old_rate_control(old_python, args, kind, target) if old_python else None
    ROWS.append((ratio, reached / target, None if old is None else len(result.data) / old[0]))
    if old is not None:
        raw = len(result.data) / old[0]
        corrected = raw * (reached / old[1]) ** RD_SLOPE
        line += (f" | main: bytes {old[0]} error/target {old[1] / target:5.3f} qp {old[3]} cpu "
                 f"{old[2]:5.1f} s (x{old[2] / one_cpu:4.2f}) | bytes/main {raw:5.3f}, at equal error {corrected:5.3f}")
    if stats.cpu:
        line += " | cpu by phase x one: " + " ".join(f"{k} {v / one_cpu:.2f}" for k, v in stats.cpu.items())
    trail = " ".join(f"{q:.2f}/{s}:{e / target:.3f}{'' if exact else '~'}" for q, s, e, exact in stats.points)
    return line + f"\n    tried (qp/qstep:error/target, ~ estimated) {trail}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequences", nargs="+", default=SEQUENCES)
    parser.add_argument("--held-out", action="store_true", help="the held-out animations instead")
    parser.add_argument("--transfer-held-out", action="store_true",
                        help="benchmarks/transfer.py's held-out animations (chain8, wave, affine6, pieces64, lbs_arm)")
    parser.add_argument("--targets", nargs="+", help="kind:value, e.g. kg:0.15 rmse:1e-3")
    parser.add_argument("--old-python", default=os.environ.get("FAMC_OLD_PYTHON", ""),
                        help="python of a tree with the old rate control, e.g. OLD/.venv/bin/python "
                             "(default $FAMC_OLD_PYTHON; none: the old one is not run)")
    parser.add_argument("--landing", action="store_true",
                        help="the fractional-qp landing (rate_landing) instead of the default qp search")
    parser.add_argument("--one-model", action="store_true",
                        help="the one-model landing (encode_to_target(one_model=True)) instead of the default qp search")
    parser.add_argument("--old-only", action="store_true",
                        help="only the old rate control (bytes, error, CPU), to run beside a new-only pass")
    parser.add_argument("--old-cache", type=Path,
                        help="JSON file keeping the old rate control's results: read when present, filled when not")
    args = parser.parse_args(argv)
    global CONFIG, OLD_CACHE, ONE_MODEL
    OLD_CACHE = args.old_cache
    CONFIG = EncoderConfig(jobs=1, rate_landing=args.landing)
    ONE_MODEL = args.one_model
    names = list(HELD_OUT) if args.held_out else list(TRANSFER) if args.transfer_held_out else args.sequences
    targets = ([(t.split(":")[0], float(t.split(":")[1])) for t in args.targets] if args.targets else TARGETS)
    from famc.encoder.samples import make_sample
    warm = make_sample("articulated_chain", frames=24)      # compile the numba kernels first
    try:
        if not args.old_only:
            encode_to_target(warm.frames, warm.faces, CONFIG, kind="kg", target=0.3, one_model=ONE_MODEL)
    except TargetMissed:
        pass
    for name in names:
        for kind, target in targets:
            if args.old_only:
                old = old_rate_control(args.old_python, load(name)[2], kind, target)
                print(f"{name:<12} {kind:>4} {target:<6g} main: " + ("failed" if old is None else
                      f"bytes {old[0]} error/target {old[1] / target:5.3f} qp {old[3]} cpu {old[2]:5.1f} s"),
                      flush=True)
                continue
            print(measure(name, kind, target, args.old_python or None), flush=True)
    if ROWS:
        print(summary(ROWS))
    return 0


def summary(rows: list[tuple[float, float, float | None]]) -> str:
    """How many rows meet each of issue 15 item 1's conditions, and all of them at once:
    at most 1.5x one encode, within 5 % of the target, bytes at most 1.01x the old tree's."""
    fast = [r <= 1.5 for r, _, _ in rows]
    near = [abs(e - 1.0) <= 0.05 for _, e, _ in rows]
    lean = [b is not None and b <= 1.01 for _, _, b in rows]
    both = sum(f and n for f, n in zip(fast, near))
    every = sum(f and n and b for f, n, b in zip(fast, near, lean))
    return (f"{len(rows)} rows: <= 1.5x one encode {sum(fast)}, within 5 % {sum(near)}, "
            f"bytes <= 1.01x the old tree's {sum(lean)}; time and error {both}; all three {every}")


if __name__ == "__main__":
    sys.exit(main())
