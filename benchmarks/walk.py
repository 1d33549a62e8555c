"""Speed of the bulk syntax walks against an older famc in the same run (issue 13).

    python benchmarks/walk.py STREAM.famc ... [--base DIR] [--rounds 5]

``--base`` is a folder holding another famc's ``famc/`` package (for example a
``git worktree add /tmp/base ab6428b`` whose four folders are linked as
``/tmp/base_pkg/famc/{bitstream,encoder,decoder,conformance}``).  Each round
runs this tree and the base, alternately, in fresh processes that each time

* decode every stream in process (``famc.decoder.decode``, the best of 5), and
* re-encode every unit of it from the parsed payloads (``write_payload``, the
  best of 3): the residual, transform, skinning and mesh coders' encoders,

and prints the medians over the rounds with the ratio new / base (below 1 is
faster).  It also checks that both trees re-encode every stream to the same bytes.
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
from famc.decoder import decode
from famc.bitstream.stream import parse_stream, write_payload
out = {}
for path in sys.argv[1:]:
    data = open(path, "rb").read()
    decode(data)                                   # compile / load the caches
    best = min(_t for _t in [(lambda t0: (decode(data), time.perf_counter() - t0)[1])(time.perf_counter())
                             for _ in range(5)])
    parsed = parse_stream(data)
    units = [(u, p) for u, p in zip(parsed.units, parsed.payloads) if p is not None]
    def reencode():
        return b"".join(write_payload(u.unit_type, p) for u, p in units)
    body = reencode()
    enc = min((lambda t0: (reencode(), time.perf_counter() - t0)[1])(time.perf_counter()) for _ in range(3))
    out[path] = {"decode": best, "encode": enc, "md5": hashlib.md5(body).hexdigest()}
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
    args = p.parse_args()
    runs: dict[str, list[dict]] = {"new": [], "base": []}
    for _ in range(args.rounds):
        runs["new"].append(_run(None, args.streams))
        runs["base"].append(_run(args.base, args.streams))
    print(f"{'stream':<24} {'decode new':>11} {'base':>9} {'ratio':>6}   {'encode new':>11} {'base':>9} "
          f"{'ratio':>6}  same bytes")
    for s in args.streams:
        row = {}
        for what in ("decode", "encode"):
            new = statistics.median(r[s][what] for r in runs["new"])
            base = statistics.median(r[s][what] for r in runs["base"])
            row[what] = (new, base, new / base)
        same = runs["new"][0][s]["md5"] == runs["base"][0][s]["md5"]
        d, e = row["decode"], row["encode"]
        print(f"{Path(s).name:<24} {d[0] * 1e3:9.1f}ms {d[1] * 1e3:7.1f}ms {d[2]:6.3f}   "
              f"{e[0] * 1e3:9.1f}ms {e[1] * 1e3:7.1f}ms {e[2]:6.3f}  {same}")


if __name__ == "__main__":
    main()
