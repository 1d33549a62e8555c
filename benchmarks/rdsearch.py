"""What choosing the encoder's parameters per sequence buys, and what the search gets.

    python benchmarks/rdsearch.py grid   [--sequences ...]   # the fixed rules, one factor at a time
    python benchmarks/rdsearch.py effort [--sequences ...] [--efforts 1 2]   # --effort 0 / 1 / 2

``grid`` encodes every sequence at qp 24, 30 and 36 with the segmentation
bound, the residual step or the first-frame grid moved away from the
fixed rules of ``EncoderConfig.resolved`` (bound ×0.35..2.8, step ×0.7..1.4,
position_bits ±1), one factor at a time and then the best of each combined,
and prints each curve's rate ratio to the fixed rules at equal KG error
(famc.conformance.evaluation.ratio; below 1 = fewer bits).  "per-qp oracle"
picks, at every qp, the evaluated setting of least R·D^0.4 — what a perfect
search over this grid with the encoder's criterion would reach.

``effort`` encodes the same qps at ``effort`` 0, 1 and 2 and prints the rate
ratios of 1 and 2 to 0, the encode-time ratios (same process) and the
parameters the search chose at qp 30.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from functools import cached_property
from pathlib import Path

import numpy as np

from famc.conformance.evaluation.ratio import rate_ratio
from famc.conformance.metrics import kg_error
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation
from famc.encoder.segmentation import segment

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
SEQUENCES = ["chicken", "cow", "dance", "horse-gallop"]
QPS = (24, 30, 36)
BOUNDS = (0.35, 0.5, 0.7, 1.4, 2.0, 2.8)
STEPS = (0.7, 1.4)
POSITIONS = (-1, 1)
RD_EXPONENT = 0.4      # the encoder's criterion R·D^0.4 (segment_coding.RD_EXPONENT)


class Sequence:
    """One test animation, its fixed-rule configurations and a cache of segmentations."""

    def __init__(self, name: str) -> None:
        a = read_animation(DATA / f"{name}.obj", DATA / f"{name}.pc2")
        self.name, self.frames, self.faces = name, a.frames, a.faces
        self._labels: dict[float, np.ndarray] = {}

    @cached_property
    def base(self) -> dict[int, EncoderConfig]:
        """The fixed rules' resolved configuration at each qp."""
        return {qp: encode_animation(self.frames, self.faces, EncoderConfig(qp=qp, effort=0)).config
                for qp in QPS}

    def labels(self, max_error: float) -> np.ndarray:
        if max_error not in self._labels:
            self._labels[max_error] = segment(self.frames, self.faces, max_error).labels
        return self._labels[max_error]

    def point(self, qp: int, bound: float = 1.0, step: float = 1.0, pos: int = 0
              ) -> tuple[float, float, float, int]:
        """(bpvf, KG %, R·D^0.4, parts) of qp's fixed rules with the three factors applied."""
        base = self.base[qp]
        cfg = EncoderConfig(qp=qp, effort=0, max_error=base.max_error * bound)
        if pos:
            cfg = replace(cfg, position_bits=base.position_bits + pos)
        if step != 1.0:
            cfg = replace(cfg, residual_qstep=max(1, round(base.residual_qstep * step)))
        r = encode_animation(self.frames, self.faces, cfg, labels=self.labels(cfg.max_error))
        sse = float(np.square(r.reconstruction.astype(np.float64) - self.frames).sum())
        bits = 8 * len(r.data)
        return (bits / self.frames[..., 0].size, kg_error(self.frames, r.reconstruction),
                bits * max(sse, 1e-30) ** RD_EXPONENT, r.num_parts)

    def curve(self, **factors: float) -> list[tuple[float, float, float, int]]:
        return [self.point(qp, **factors) for qp in QPS]


def _ratio(points: list, base: list) -> float | None:
    return rate_ratio([p[:2] for p in points], [p[:2] for p in base])


def _fmt(r: float | None) -> str:
    return "n/a" if r is None else f"{r:.3f}"


def grid(seq: Sequence) -> list[tuple[str, float | None, int]]:
    """Rows (variant, rate ratio to the fixed rules, parts at qp 30) for one sequence."""
    base = seq.curve()
    curves: dict[str, tuple[dict, list]] = {"fixed rules": ({}, base)}
    for m in BOUNDS:
        curves[f"bound x{m}"] = (dict(bound=m), seq.curve(bound=m))
    for m in STEPS:
        curves[f"step x{m}"] = (dict(step=m), seq.curve(step=m))
    for d in POSITIONS:
        curves[f"position_bits {d:+d}"] = (dict(pos=d), seq.curve(pos=d))

    def best(prefix: str) -> dict:
        options = [(v, _ratio(c, base)) for k, (v, c) in curves.items() if k.startswith(prefix)]
        options = [(v, r) for v, r in options if r is not None] + [({}, 1.0)]
        return min(options, key=lambda o: o[1])[0]
    b, s, p = best("bound"), best("step"), best("position")
    for name, combo in (("best bound + best step", {**b, **s}), ("best bound + best position", {**b, **p}),
                        ("best of all three", {**b, **s, **p})):
        label = f"{name} {combo}"
        if len(combo) > 1 and label not in curves:
            curves[label] = (combo, seq.curve(**combo))
    oracle = [min((c[i] for _, c in curves.values()), key=lambda q: q[2]) for i in range(len(QPS))]
    curves["per-qp oracle (least R·D^0.4)"] = ({}, oracle)
    return [(k, _ratio(c, base), c[1][3]) for k, (_, c) in curves.items()]


def efforts(seq: Sequence, levels: tuple[int, ...] = (1, 2)) -> list[str]:
    """Rate and time ratios of the effort ``levels`` to effort 0, and what they chose at qp 30."""
    lines, curves, times = [], {}, {}
    for effort in (0, *levels):
        points, clock = [], 0.0
        for qp in QPS:
            start = time.perf_counter()
            r = encode_animation(seq.frames, seq.faces, EncoderConfig(qp=qp, effort=effort))
            seconds = time.perf_counter() - start
            points.append((8 * len(r.data) / seq.frames[..., 0].size, kg_error(seq.frames, r.reconstruction)))
            if qp == 30:
                clock, c = seconds, r.config
                lines.append(f"  effort {effort} qp 30: {points[-1][0]:.3f} bpvf, KG {points[-1][1]:.4f} %, "
                             f"{r.num_parts} parts, max_error {c.max_error:.3g}, position_bits "
                             f"{c.position_bits}, residual_qstep {c.residual_qstep}, {seconds:.1f} s")
        curves[effort], times[effort] = points, clock
    for effort in levels:
        lines.append(f"  effort {effort} / 0: rate ratio at equal KG {_fmt(rate_ratio(curves[effort], curves[0]))}"
                     f", encode time ratio at qp 30 {times[effort] / times[0]:.2f}")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("part", choices=["grid", "effort"])
    p.add_argument("--sequences", nargs="+", default=SEQUENCES)
    p.add_argument("--efforts", nargs="+", type=int, default=[1, 2], help="levels compared with effort 0")
    args = p.parse_args(argv)
    for name in args.sequences:
        seq = Sequence(name)
        print(f"{name} ({seq.frames.shape[1]} vertices x {seq.frames.shape[0]} frames)", flush=True)
        if args.part == "grid":
            for variant, ratio, parts in grid(seq):
                print(f"  {variant:<58} {_fmt(ratio):>7}   {parts:>4} parts at qp 30", flush=True)
        else:
            for line in efforts(seq, tuple(args.efforts)):
                print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
