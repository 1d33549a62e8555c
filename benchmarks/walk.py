"""Speed of the bulk syntax walks against an older famc in the same run (issue 13).

    python benchmarks/walk.py STREAM.famc ... --base DIR [--rounds 5]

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
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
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


def _run(tree: Path | None, streams: list[str]) -> dict:
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    res = subprocess.run([sys.executable, "-c", _CHILD, *streams], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("streams", nargs="+")
    p.add_argument("--base", type=Path, required=True, help="folder holding the base famc package")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--new", type=Path, default=None,
                   help="folder holding the new famc package (default: the installed one)")
    args = p.parse_args()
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


if __name__ == "__main__":
    main()
