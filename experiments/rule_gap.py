"""How far are the fixed qp rules from each sequence's own optimum, on the tuning set and on
held-out animations (issue 14)?

For each sequence and qp, the coordinate search of ``famc.encoder.rdsearch`` (bound, then
position_bits, then residual step) runs with a wider space than ``--effort`` uses, on a
sub-sequence of about ``SAMPLES`` vertex-frames, and prints every candidate's cost
R·D^γ relative to the rules' (γ: the rules' own measured slope, qp+3).  A cost ratio is
the rate ratio at equal error to first order, so it is the gain a perfect rule would have
on that axis.  Nothing is tuned on the held-out set here: it is measured to see whether
the gap is the same.

    python experiments/rule_gap.py --set heldout --qp 24 30
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.rdsearch import Candidate, Effort, search  # noqa: E402
from transfer import sequences  # noqa: E402

SAMPLES = 250_000
WIDE = Effort(bounds=(0.5, 0.7, 1.0, 1.4, 2.0), positions=(-1, 1), steps=(0.84, 1.19),
              samples=SAMPLES, slope_qps=(3,), early_stop=False)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--set", choices=("tuning", "heldout"), default="heldout")
    p.add_argument("--qp", type=int, nargs="+", default=[30])
    p.add_argument("--sequences", nargs="+")
    args = p.parse_args(argv)
    for name, (frames, faces) in sequences(args.set).items():
        if args.sequences and name not in args.sequences:
            continue
        for qp in args.qp:
            t0 = time.process_time()
            choice = search(frames, faces, EncoderConfig(qp=qp, effort=2, jobs=1), effort=WIDE)
            costs = choice.costs
            rule = costs[Candidate()]
            moved = "  ".join(f"{_name(c)} {v / rule:.3f}" for c, v in sorted(
                costs.items(), key=lambda kv: (kv[0].bound, kv[0].position, kv[0].step)) if c != Candidate())
            print(f"{name:<13} qp {qp}  slope {choice.slope:.2f}  best {_name(choice.candidate)} "
                  f"{costs[choice.candidate] / rule:.3f}  | {moved}  cpu {time.process_time() - t0:.0f} s",
                  flush=True)
    return 0


def _name(c: Candidate) -> str:
    out = []
    if c.bound != 1.0:
        out.append(f"b{c.bound:g}")
    if c.position:
        out.append(f"g{c.position:+d}")
    if c.step != 1.0:
        out.append(f"s{c.step:g}")
    return ",".join(out) or "rules"


if __name__ == "__main__":
    sys.exit(main())
