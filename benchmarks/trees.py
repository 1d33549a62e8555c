"""Rate at equal KG error and encode time of this famc against another tree (same command for both).

    python benchmarks/trees.py --base DIR [--new DIR] [--sequences chicken cow dance horse-gallop]
        [--qps 24 30 36] [--json OUT.json] [--base-json OUT.json] [--set MODULE.NAME=VALUE]

``--base`` / ``--new`` are folders holding a famc package (``famc/{bitstream,
encoder,decoder,conformance}``, see benchmarks/walk.py); without ``--new`` the
installed one.  Each tree encodes every sequence at each qp with the default
settings in a fresh process; the table gives per sequence the rate ratio new /
base at equal KG error (log-log interpolation over the qps, as famc-eval and
benchmarks/ablation.py), the residual bits' ratio and the encode CPU time's
ratio (summed over the qps), and whether the streams are byte-identical.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"

_CHILD = r"""
import hashlib, json, sys, time
from dataclasses import replace
from famc.conformance.metrics import kg_error
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation
import importlib
data, qps, sets, seqs = sys.argv[1], [int(q) for q in sys.argv[2].split(",")], sys.argv[3], sys.argv[4:]
for item in filter(None, sets.split(";")):
    name, value = item.split("=")
    module, attr = name.rsplit(".", 1)
    setattr(importlib.import_module(module), attr, float(value))
out = {}
for seq in seqs:
    a = read_animation(f"{data}/{seq}.obj", f"{data}/{seq}.pc2")
    encode_animation(a.frames[:4], a.faces, EncoderConfig(qp=qps[0]))   # compile / load the caches
    rows = []
    for qp in qps:
        t0 = time.process_time()
        r = encode_animation(a.frames, a.faces, EncoderConfig(qp=qp))
        cpu = time.process_time() - t0
        rows.append({"qp": qp, "bpvf": 8 * len(r.data) / a.frames[..., 0].size,
                     "kg": kg_error(a.frames, r.reconstruction), "cpu": cpu,
                     "residual_bits": int(r.block_bits.get("segment_residuals", 0)),
                     "md5": hashlib.md5(r.data).hexdigest()})
    out[seq] = rows
print(json.dumps(out))
"""


def run_tree(tree: Path | None, seqs: list[str], qps: list[int], sets: list[str] = ()) -> dict:
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    res = subprocess.run([sys.executable, "-c", _CHILD, str(DATA), ",".join(map(str, qps)), ";".join(sets), *seqs],
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", type=Path, required=True)
    p.add_argument("--new", type=Path, default=None)
    p.add_argument("--sequences", nargs="+", default=["chicken", "cow", "dance", "horse-gallop"])
    p.add_argument("--qps", nargs="+", type=int, default=[24, 30, 36])
    p.add_argument("--json", type=Path, help="also write both trees' measurements here")
    p.add_argument("--base-json", type=Path, help="the base's measurements from an earlier --json "
                   "instead of running it again")
    p.add_argument("--set", action="append", default=[], metavar="MODULE.NAME=VALUE",
                   help="set a module constant (a float) in the new tree's encoder, e.g. "
                   "famc.encoder.rdoq.LAMBDA_SCALE=0.2")
    args = p.parse_args()
    from famc.conformance.evaluation.ratio import rate_ratio
    new = run_tree(args.new, args.sequences, args.qps, args.set)
    base = (json.loads(args.base_json.read_text())["base"] if args.base_json
            else run_tree(args.base, args.sequences, args.qps))
    if args.json:
        args.json.write_text(json.dumps({"new": new, "base": base}, indent=1))
    print(f"{'sequence':<14} {'rate@KG':>8} {'resid bits':>10} {'enc CPU':>8}  same bytes")
    for seq in args.sequences:
        a, b = new[seq], base[seq]
        rr = rate_ratio([(r["bpvf"], r["kg"]) for r in a], [(r["bpvf"], r["kg"]) for r in b])
        res = sum(r["residual_bits"] for r in a) / max(1, sum(r["residual_bits"] for r in b))
        cpu = sum(r["cpu"] for r in a) / sum(r["cpu"] for r in b)
        same = all(x["md5"] == y["md5"] for x, y in zip(a, b))
        print(f"{seq:<14} {'n/a' if rr is None else f'{rr:.4f}':>8} {res:10.4f} {cpu:8.3f}  {same}")


if __name__ == "__main__":
    main()
