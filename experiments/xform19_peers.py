"""Issue 14 (helper xform19): the ratio table against the MPEG reference (LD) and Draco per frame,
from benchmarks/transfer.py JSON runs (before and after), over KG 0.04–0.6 % as the issue's targets.

    python experiments/xform19_peers.py before.json after.json
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from rd import PEERS  # noqa: E402
from transfer import _clipped_ratio, _curve  # noqa: E402


def main() -> int:
    runs = [json.loads(Path(p).read_text()) for p in sys.argv[1:3]]
    fmt = lambda v: "n/a" if v is None else f"{v:.3f}"      # noqa: E731
    print(f"{'sequence':<13} {'LD before':>10} {'LD after':>10} {'Draco before':>13} {'Draco after':>12}")
    for name in dict.fromkeys(r["sequence"] for r in runs[0]):
        cells = []
        for peer in ("MPEG LD", "Draco"):
            ref = PEERS[peer].get(name)
            cells += [fmt(ref and _clipped_ratio(_curve(run, name), ref)) for run in runs]
        print(f"{name:<13} {cells[0]:>10} {cells[1]:>10} {cells[2]:>13} {cells[3]:>12}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
