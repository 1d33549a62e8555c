"""Speed of the bulk syntax walks against an older famc in the same run (issue 13).

    python benchmarks/walk.py STREAM.famc ... --base DIR [--rounds 5]
    python benchmarks/walk.py --encode chicken horse-gallop --base-python OLD/.venv/bin/python \
        --new-python NEW/.venv/bin/python [--data /work/shared/data] [--rounds 3]

``--base`` is a folder holding another famc's ``famc/`` package (for example a
``git archive`` of an older commit whose four folders are linked as
``/tmp/base_pkg/famc/{bitstream,encoder,decoder,conformance}``).  Each round
runs this tree and the base on each stream, back to back in fresh processes, which

* decode every stream in process (``famc.decoder.decode``, the best of 5), and
* re-encode every unit of it from the parsed payloads (``write_payload``, the
  best of 3): the residual, transform, skinning and mesh coders' encoders,

timing besides the whole calls each bulk structure's block codec on its own
(its ``decode`` / ``encode``, summed over the stream's blocks, the best of the
repetitions): the untraced walks and the Python around them.  It prints the
median over the rounds of each pair's ratio new / base (below 1 is faster) and
checks that both trees re-encode every stream to the same bytes.  Times are the
process's CPU time (``time.process_time``): on a shared machine the wall time
follows the other work.

With ``--encode NAME ...`` each tree (an interpreter whose environment has that famc
installed, ``--base-python`` / ``--new-python``) first encodes ``DATA/NAME.obj`` +
``NAME.pc2`` with its own ``famc-encode`` (``--no-weld`` where the tree welds) in a subprocess (whole-process CPU time,
user + system of the child and its children, ``resource.getrusage``; ``--jobs 1`` where the
tree has the option, so both run on one core) and then runs the timings above on the stream
it wrote: the two trees' streams differ where the syntax changed, so each decodes its own.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

_CHILD = r"""
import hashlib, json, sys, time
from collections import defaultdict
from famc.decoder import decode
from famc.bitstream.stream import parse_stream, write_payload
import famc.bitstream.mesh as mesh, famc.bitstream.residual_coding as rc
import famc.bitstream.skinning_model as sm, famc.bitstream.transform_coding as tc

CODECS = {"faces": (mesh, "FacesCodec"), "first_frame": (mesh, "FirstFrameCodec"),
          "labels": (sm, "PartLabelsCodec"), "influences": (sm, "VertexInfluencesCodec"),
          "transforms": (tc, "TransformCodec"), "residuals": (rc, "ResidualCodec")}
spent = defaultdict(float)

def timed(name, f):
    def run(*a, **k):
        t0 = time.process_time()
        try:
            return f(*a, **k)
        finally:
            spent[name] += time.process_time() - t0
    return run

for name, (mod, cls) in CODECS.items():
    c = getattr(mod, cls, None)
    if c is not None:
        for op in ("decode", "encode"):
            setattr(c, op, timed(f"{op} {name}", getattr(c, op)))

def best(f, n):
    # (least seconds of f, per-codec least seconds over the n runs)
    total, parts = float("inf"), {}
    for _ in range(n):
        spent.clear()
        t0 = time.process_time()
        f()
        total = min(total, time.process_time() - t0)
        for k, v in spent.items():
            parts[k] = min(parts.get(k, float("inf")), v)
    return total, parts

out = {}
for path in sys.argv[1:]:
    data = open(path, "rb").read()
    decode(data)                                   # compile / load the caches
    dec, dparts = best(lambda: decode(data), 5)
    parsed = parse_stream(data)
    units = [(u, p) for u, p in zip(parsed.units, parsed.payloads) if p is not None]
    def reencode():
        return b"".join(write_payload(u.unit_type, p) for u, p in units)
    body = reencode()
    enc, eparts = best(reencode, 3)
    out[path] = {"decode": dec, "encode": enc, **dparts, **eparts,
                 "md5": hashlib.md5(body).hexdigest()}
print(json.dumps(out))
"""


def _run(tree: Path | None, streams: list[str], python: str | None = None) -> dict:
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    res = subprocess.run([python or sys.executable, "-c", _CHILD, *streams], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def _encode(python: str, data: Path, name: str, out: Path) -> float:
    """CPU seconds of one whole ``famc-encode --no-weld`` process of ``python``'s environment."""
    exe = str(Path(python).parent / "famc-encode")
    usage = subprocess.run([exe, "--help"], capture_output=True, text=True).stdout
    # Options the older tree lacks (it welds nothing and runs on one core anyway).
    extra = [o for o, present in ((["--jobs", "1"], "--jobs" in usage), (["--no-weld"], "--no-weld" in usage))
             if present]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run([exe, "-i", str(data / f"{name}.obj"), "--cache", str(data / f"{name}.pc2"),
                           "-q", *[a for o in extra for a in o], "-b", str(out)], capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{exe} failed on {name}: {done.stderr.strip()}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _encode_and_run(python: str, data: Path, name: str, tmp: Path, which: str) -> dict:
    out = tmp / f"{which}_{name}.famc"
    cpu = _encode(python, data, name, out)
    got = _run(None, [str(out)], python)[str(out)]
    return {"famc-encode (process)": cpu, **got, "bytes": out.stat().st_size}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("streams", nargs="*")
    p.add_argument("--base", type=Path, help="folder holding the base famc package")
    p.add_argument("--encode", nargs="+", metavar="NAME",
                   help="encode DATA/NAME.obj + .pc2 with each tree first, then time its own stream")
    p.add_argument("--data", type=Path, default=Path("/work/shared/data"))
    p.add_argument("--base-python", help="interpreter with the base famc installed (with --encode)")
    p.add_argument("--new-python", default=sys.executable, help="... with the new one (with --encode)")
    p.add_argument("--warm-up", nargs="*", choices=("base", "new"), default=["base", "new"],
                   help="trees to run once untimed first, on the first input (default both)")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--new", type=Path, default=None,
                   help="folder holding the new famc package (default: the installed one)")
    args = p.parse_args()
    if args.encode:
        if not args.base_python:
            p.error("--encode needs --base-python")
        return _main_encode(args)
    if not args.streams or args.base is None:
        p.error("give streams and --base (or --encode)")
    # One fresh process per tree and stream, the two trees back to back (alternating which goes
    # first): the load of the shared machine drifts over minutes, so each ratio is taken within
    # a pair and the table gives the median ratio of the pairs.
    ratios: dict[str, dict[str, list[float]]] = {s: {} for s in args.streams}
    times: dict[str, dict[str, list[float]]] = {s: {} for s in args.streams}
    same: dict[str, bool] = {}
    for i in range(args.rounds):
        for j, s in enumerate(args.streams):
            order = ("new", "base") if (i + j) % 2 == 0 else ("base", "new")
            got = {w: _run(args.new if w == "new" else args.base, [s])[s] for w in order}
            same[s] = got["new"]["md5"] == got["base"]["md5"]
            for what in got["new"]:
                if what != "md5" and what in got["base"]:
                    ratios[s].setdefault(what, []).append(got["new"][what] / got["base"][what])
                    times[s].setdefault(what, []).append(got["new"][what])
    print(f"{'stream':<18} {'timed':<22} {'new':>9} {'ratio':>6}  (median of {args.rounds} pairs)")
    overall: dict[str, list[float]] = {}
    for s in args.streams:
        for what, r in ratios[s].items():
            med = statistics.median(r)
            overall.setdefault(what, []).append(med)
            print(f"{Path(s).stem:<18} {what:<22} {statistics.median(times[s][what]) * 1e3:7.1f}ms {med:6.3f}")
        print(f"{Path(s).stem:<18} same bytes: {same[s]}")
    print("geometric mean of the ratios over the streams:")
    for what, r in overall.items():
        print(f"  {what:<22} {statistics.geometric_mean(r):6.3f}")



def _main_encode(args: argparse.Namespace) -> None:
    """--encode: each tree encodes, then decodes and re-encodes its own stream, pairs alternated."""
    ratios: dict[str, dict[str, list[float]]] = {n: {} for n in args.encode}
    times: dict[str, dict[str, list[float]]] = {n: {} for n in args.encode}
    sizes: dict[str, dict[str, int]] = {n: {} for n in args.encode}
    python = {"new": args.new_python, "base": args.base_python}
    with tempfile.TemporaryDirectory() as tmp:
        for w in args.warm_up:      # untimed: fill the tree's numba cache (compilation is not encoding)
            _encode_and_run(python[w], args.data, args.encode[0], Path(tmp), w)
        for i in range(args.rounds):
            for j, name in enumerate(args.encode):
                order = ("new", "base") if (i + j) % 2 == 0 else ("base", "new")
                got = {w: _encode_and_run(python[w], args.data, name, Path(tmp), w) for w in order}
                sizes[name] = {w: got[w]["bytes"] for w in got}
                print(f"round {i + 1} {name}: " + ", ".join(   # as it goes: a long run on a loaded machine
                    f"{k} {got['new'][k] / got['base'][k]:.3f}" for k in got["new"]
                    if k not in ("md5", "bytes") and got["base"].get(k)), flush=True)
                for what, v in got["new"].items():
                    if what not in ("md5", "bytes") and what in got["base"] and got["base"][what] > 0:
                        ratios[name].setdefault(what, []).append(v / got["base"][what])
                        times[name].setdefault(what, []).append(v)
    print(f"{'input':<14} {'timed':<24} {'new':>10} {'ratio':>6}  (median of {args.rounds} pairs, CPU time)")
    overall: dict[str, list[float]] = {}
    for name in args.encode:
        for what, r in ratios[name].items():
            med = statistics.median(r)
            overall.setdefault(what, []).append(med)
            print(f"{name:<14} {what:<24} {statistics.median(times[name][what]) * 1e3:8.1f}ms {med:6.3f}")
        print(f"{name:<14} stream bytes: new {sizes[name]['new']}, base {sizes[name]['base']}")
    print("geometric mean of the ratios over the inputs:")
    for what, r in overall.items():
        print(f"  {what:<24} {statistics.geometric_mean(r):6.3f}")


if __name__ == "__main__":
    main()
