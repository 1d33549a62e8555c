"""Issue 14 (helper rate20): the share of the transforms in the whole stream, to turn the
transform-bit ratios of ``rate20_continuation.py`` and ``rate20_rigid.py`` into stream ratios.

    python experiments/rate20_share.py --qp 22 30 38 --sequences chicken cow dance horse-gallop

Encodes each sequence with the shipped encoder (``jobs=1``) and prints the stream's bits, the
bits of the ``segment_transforms`` blocks (``EncodeResult.block_bits``) and their share: a
saving of a fraction f of the transform bits at equal error is at most share · f of the stream.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from transfer import TUNING, sequences  # noqa: E402

from famc.encoder.config import EncoderConfig  # noqa: E402
from famc.encoder.pipeline import encode_animation  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--qp", type=int, nargs="+", default=[30])
    p.add_argument("--sequences", nargs="+", default=list(TUNING))
    a = p.parse_args()
    data = sequences("tuning")
    for name in a.sequences:
        frames, faces = data[name]
        for qp in a.qp:
            r = encode_animation(frames, faces, EncoderConfig(qp=qp, jobs=1))
            total = 8 * len(r.data)
            tr = r.block_bits.get("segment_transforms", 0)
            print(f"{name:<13} qp {qp}: stream {total / 8:9.0f} B, transforms {tr / 8:9.0f} B, "
                  f"share {tr / total:.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
