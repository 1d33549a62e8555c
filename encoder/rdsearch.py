"""Per-sequence choice of the segmentation bound and the quantisers (``--effort``).

The fixed rules of :meth:`EncoderConfig.resolved` derive the segmentation
bound, the first-frame grid (and with it the transform precision) and the
residual step from ``--qp`` alone.  The best trade-off depends on the motion:
the transforms take most of the bits and their number is set by the bound,
so a sequence of few well-separated parts wants a finer bound than one whose
parts keep splitting (measured in docs/codec.md).  At ``effort`` ≥ 1 the
encoder searches, per sequence, in coordinate order:

1. the bound, as multiples of the rule's (``Effort.bounds``): the rule's own
   partition (the one effort 0 codes) and the coarser ones continued from it, the
   part removal going on from bound to bound
   (:func:`famc.encoder.segmentation.iter_segmentations`); the finer ones from a
   segmentation of their own at the finest, made only when the search needs them;
2. ``position_bits`` offsets (first-frame grid and transform precision);
3. the residual step, as multiples of the rule's.

Every candidate is coded for real by :func:`~famc.encoder.pipeline.encode_animation`
(fixed rules with the candidate's values explicit) on a sub-sequence of
windows spread over the animation (:func:`evaluation_frames`: whole segments,
which are coded independently, so these are the bits and errors the full
encode gives them up to skinning weights fitted on fewer frames; or, for a
large mesh, two windows of half a segment) and its rate is extrapolated to
the whole.

**Criterion.** Candidates are compared at equal quality: the one of least
``R·D^γ`` wins (``D`` the squared error), ``γ`` being the local slope
``−d log R / d log D`` of the fixed rules' own rate–distortion curve at this
qp, measured on the same frames by coding the rules of qp − 3 (and, at
effort 2, qp + 3).  A candidate then wins when it lies below that curve:
it gives the rate of the rules at its own quality for fewer bits.  (The
test animations' slopes are 0.2–0.45 and vary with qp, which is why a
constant such as :data:`famc.encoder.segment_coding.RD_EXPONENT` is only a
fallback.)  The rules are always a candidate, so the search never ends
worse than them by its criterion.  Values given explicitly (``max_error``,
``position_bits``, ``residual_qstep``) are not searched.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from famc.encoder.config import QP_MAX, QP_MIN, EncoderConfig, check
from famc.encoder.pipeline import EncodeResult, encode_animation
from famc.encoder.segment_coding import RD_EXPONENT
from famc.encoder.progress import Progress

#: Range the measured slope is clipped to (a noisy secant must not steer the search).
SLOPE_RANGE = (0.1, 1.0)
#: qp distance of the rule points that measure the slope.
SLOPE_QP = 3


@dataclass(frozen=True)
class Effort:
    """What one ``effort`` level searches."""
    bounds: tuple[float, ...]       # multiples of the rule's bound, increasing, 1.0 included
    positions: tuple[int, ...]      # position_bits offsets tried besides 0
    steps: tuple[float, ...]        # multiples of the rule's residual step tried besides 1
    samples: int | None             # vertex-frames of the evaluation sub-sequence (None: all)
    slope_qps: tuple[int, ...]      # qp offsets of the rule points measuring the slope
    early_stop: bool                # stop the bound scan once the cost rises past the rule


EFFORTS = {
    # qp − 3's bound lies between 1 and 1.4: the slope is measured on the scan continued
    # from the rule's own partition, and the finer bounds are segmented only when walked to.
    1: Effort(bounds=(0.7, 1.0, 1.4, 2.0, 2.8), positions=(), steps=(), samples=400_000,
              slope_qps=(-SLOPE_QP,), early_stop=True),
    2: Effort(bounds=(0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8), positions=(-1, 1), steps=(0.84, 1.19),
              samples=None, slope_qps=(-SLOPE_QP, SLOPE_QP), early_stop=False),
}


@dataclass(frozen=True)
class Candidate:
    """A point of the search: the rules of qp + ``qp``, their values moved by the factors."""
    bound: float = 1.0
    position: int = 0
    step: float = 1.0
    qp: int = 0                     # ≠ 0 only for the rule points that measure the slope


@dataclass
class Choice:
    """The outcome: the configuration and partition to encode with, and what was measured."""
    config: EncoderConfig                   # the chosen values explicit, ``effort`` unchanged
    labels: np.ndarray | None               # the chosen partition (None: one part / not searched)
    candidate: Candidate
    slope: float = RD_EXPONENT             # the γ of the criterion R·D^γ
    points: dict[Candidate, tuple[float, float]] = field(default_factory=dict)  # (bits, SSE)
    result: EncodeResult | None = None      # the chosen encode itself, when it covered every frame

    @property
    def costs(self) -> dict[Candidate, float]:
        """R·D^γ of every candidate at this qp (the slope's rule points left out)."""
        return {c: _cost(p, self.slope) for c, p in self.points.items() if c.qp == 0}


def _cost(point: tuple[float, float], slope: float) -> float:
    bits, sse = point
    return bits * max(sse, 1e-30) ** slope


def evaluation_frames(num_frames: int, segment_frames: int, budget: int | None,
                      pieces: int = 1) -> tuple[np.ndarray, int]:
    """The frames the candidates are coded on, and the segment length to code them with.

    About ``budget`` frames in windows of ``budget / pieces`` frames (at most
    ``segment_frames``), one in the middle of each equal share of the
    animation and aligned to the window length, each window coded as one
    segment — the whole animation, with its own segments, when the budget
    covers it.  Windows shorter than the segments see more of the motion for
    the same cost; they cost a few per cent more bits per frame, alike for
    every candidate.
    """
    if budget is None or budget >= num_frames:
        return np.arange(num_frames), segment_frames
    length = max(1, min(segment_frames, budget // max(1, pieces)))
    full = num_frames // length
    count = max(1, min(full, budget // length))
    picks = ((np.arange(count) + 0.5) * full / count).astype(np.int64)    # the middle of equal shares
    return (picks[:, None] * length + np.arange(length)).ravel(), length


def _budget(samples: int | None, num_vertices: int, segment_frames: int) -> tuple[int | None, int]:
    """Frames and windows of the evaluation for a budget of ``samples`` vertex-frames.

    Whole segments when the budget holds two or more; otherwise two windows
    of half a segment (which follow the full-length costs of the test
    animations better than one whole segment, docs/codec.md).
    """
    if samples is None:
        return None, 1
    count = samples // max(1, num_vertices) // segment_frames
    return (segment_frames, 2) if count < 2 else (count * segment_frames, count)


class _Evaluator:
    """Codes candidates on the evaluation frames; keeps their extrapolated (bits, SSE)."""

    def __init__(self, frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, effort: Effort,
                 fps: float | None, progress: Progress | None = None) -> None:
        self.frames, self.faces, self.fps, self.cfg = frames, faces, fps, cfg
        self.progress = progress or Progress()
        self.base = replace(cfg, effort=0)
        budget, pieces = _budget(effort.samples, frames.shape[1], cfg.segment_frames)
        self.sub, self.length = evaluation_frames(frames.shape[0], cfg.segment_frames, budget, pieces)
        self.scale = frames.shape[0] / self.sub.size        # segments' bits and errors to the whole
        self.points: dict[Candidate, tuple[float, float]] = {}
        self.results: dict[Candidate, EncodeResult] = {}    # kept when the sub-sequence is everything
        self.qstep: dict[tuple[int, int], int] = {}         # the rules' residual step per (qp, grid)
        qp = cfg.qp                                         # the slope's rule points, inside QP_MIN..QP_MAX
        self.offsets = ([o for o in effort.slope_qps if QP_MIN <= qp + o <= QP_MAX]
                        or [-o for o in effort.slope_qps if QP_MIN <= qp - o <= QP_MAX])

    @property
    def covers_all(self) -> bool:
        return self.sub.size == self.frames.shape[0]

    def rule(self, offset: int) -> EncoderConfig:
        """The rules of qp + ``offset``; explicit values scaled as the rules scale them."""
        cfg = self.cfg
        rule = replace(cfg, qp=cfg.qp + offset).resolved()
        if cfg.max_error is not None:       # bound ∝ δ^(2/3), δ ∝ 2^(-qp/6)
            rule = replace(rule, max_error=cfg.max_error * 2.0 ** (-offset / 9.0))
        if cfg.residual_qstep is not None:
            rule = replace(rule, residual_qstep=max(1, round(cfg.residual_qstep * 2.0 ** (-offset / 6.0))))
        return rule

    def bound(self, c: Candidate) -> float:
        return self.rule(c.qp).max_error * c.bound

    def config(self, c: Candidate) -> EncoderConfig:
        """The candidate's configuration: its rules with its values explicit."""
        rule = self.rule(c.qp)
        cfg = replace(self.base, qp=rule.qp, max_error=self.bound(c),
                      position_bits=rule.position_bits + c.position, residual_qstep=rule.residual_qstep)
        if c.step != 1.0:
            cfg = replace(cfg, residual_qstep=max(1, round(self.qstep[c.qp, c.position] * c.step)))
        return cfg

    def evaluate(self, c: Candidate, labels: np.ndarray | None) -> tuple[float, float]:
        """(bits, SSE) of ``c`` on the whole animation, extrapolated from the evaluation frames."""
        if c in self.points:
            return self.points[c]
        frames = self.frames[self.sub]
        cfg = replace(self.config(c), segment_frames=self.length)
        with self.progress.within(f"effort search {len(self.points) + 1}: {_describe(c)}"):
            r = encode_animation(frames, self.faces, cfg, fps=self.fps, labels=labels,
                                 progress=self.progress)
        if c.step == 1.0:
            self.qstep[c.qp, c.position] = r.config.residual_qstep
        scaling = r.unit_bytes.get("ANIMATION_SEGMENT", 0) + r.unit_bytes.get("DECODED_HASH", 0)
        bits = 8.0 * (len(r.data) + (self.scale - 1.0) * scaling)
        sse = self.scale * float(np.square(r.reconstruction - frames).sum())
        self.points[c] = (bits, sse)
        if self.covers_all and c.qp == 0:
            self.results[c] = r
            slope = self.slope()
            if slope is not None:           # keep only the best encode (memory)
                costs = self.costs(slope)
                keep = min(costs, key=costs.__getitem__)
                self.results = {k: v for k, v in self.results.items() if k == keep}
        return self.points[c]

    def slope(self) -> float | None:
        """γ = −Δlog R / Δlog D between the outermost rule points (None until all are coded)."""
        ends = [Candidate(qp=o) for o in sorted({0, *self.offsets})]
        if not self.offsets or any(c not in self.points for c in ends):
            return None
        (r0, d0), (r1, d1) = self.points[ends[0]], self.points[ends[-1]]
        if min(r0, r1, d0, d1) <= 0 or abs(math.log(d0 / d1)) < 1e-9:
            return RD_EXPONENT
        return float(np.clip(-math.log(r0 / r1) / math.log(d0 / d1), *SLOPE_RANGE))

    def costs(self, slope: float) -> dict[Candidate, float]:
        """R·D^γ of the candidates coded so far at this qp."""
        return {c: _cost(p, slope) for c, p in self.points.items() if c.qp == 0}


def _describe(c: Candidate) -> str:
    """A candidate as the progress line names it ("bound x1.4", "rules of qp-3")."""
    if c.qp:
        return f"rules of qp{c.qp:+d}"
    moved = [f"bound x{c.bound:g}"] if c.bound != 1.0 else []
    moved += [f"grid {c.position:+d} bit"] if c.position else []
    moved += [f"step x{c.step:g}"] if c.step != 1.0 else []
    return ", ".join(moved) or "rules"


def search(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, *, fps: float | None = None,
           labels: np.ndarray | None = None, effort: Effort | None = None,
           progress: Progress | None = None) -> Choice:
    """The candidate of least R·D^γ among the search space of ``cfg.effort`` (module docstring).

    ``frames``/``faces`` are validated arrays; ``labels`` imposes a partition
    (then the bound is not searched); ``effort`` replaces the level's search
    space.  At effort 0, or with every searched value explicit, ``cfg`` comes back.
    ``progress`` names each candidate while it is coded.
    """
    check(cfg)                              # before any value is used
    if cfg.effort == 0:
        return Choice(cfg, labels, Candidate())
    effort = effort or EFFORTS[cfg.effort]
    explicit = (cfg.max_error is not None or labels is not None or len(effort.bounds) < 2,
                cfg.position_bits is not None or not effort.positions,
                cfg.residual_qstep is not None or not effort.steps)
    if all(explicit):                       # nothing to search: the rules
        return Choice(cfg, labels, Candidate())
    ev = _Evaluator(frames, faces, cfg, effort, fps, progress)
    best, chosen = _search_bound(ev, effort, labels)
    slope = ev.slope() or RD_EXPONENT
    if not explicit[1]:
        grid = [d for d in (0, *effort.positions) if 1 <= ev.rule(0).position_bits + d <= 18]
        best = _least(ev, [replace(best, position=d) for d in grid], chosen, slope)
    if not explicit[2]:
        best = _least(ev, [replace(best, step=m) for m in (1.0, *effort.steps)], chosen, slope)
    result = ev.results.get(best)
    if result is not None:
        result.config = replace(result.config, effort=cfg.effort)
    return Choice(replace(ev.config(best), effort=cfg.effort), chosen, best, slope, dict(ev.points), result)


def _search_bound(ev: _Evaluator, effort: Effort,
                  labels: np.ndarray | None) -> tuple[Candidate, np.ndarray | None]:
    """The bound of least cost and its partition.

    The partitions (made on every frame, never on the evaluation frames) come
    from two segmentations, each continued to coarser bounds as far as the
    candidates need: one at the rule's bound — the rules are then coded on the
    partition effort 0 codes, so the search can only end below them by its
    criterion —, one at the finest bound below it, for the finer candidates.
    The rules and the slope's rule points are coded first, then the coarser
    bounds and, unless a coarser one won (with ``early_stop``), the finer ones,
    each walk stopping once the cost rises.
    """
    F, V = ev.frames.shape[:2]
    searched = labels is None and ev.cfg.max_error is None and F >= 2 and V >= 2
    mults = effort.bounds if searched else (1.0,)
    first = sorted([Candidate(qp=o) for o in ev.offsets] + [Candidate()], key=ev.bound)
    parts = _Partitions(ev, sorted({ev.bound(c) for c in first} |
                                   {ev.bound(Candidate(bound=m)) for m in mults}), ev.bound(Candidate()), labels)
    for c in first:
        ev.evaluate(c, parts[ev.bound(c)])
    slope = ev.slope() or RD_EXPONENT
    won = _walk(ev, [Candidate(bound=m) for m in mults if m > 1.0], parts, slope, effort.early_stop)
    if not (won and effort.early_stop):
        _walk(ev, [Candidate(bound=m) for m in reversed(mults) if m < 1.0], parts, slope, effort.early_stop)
    costs = ev.costs(slope)
    best = min(sorted(costs, key=lambda k: k != Candidate()), key=costs.__getitem__)   # ties: the rule
    return best, parts[ev.bound(best)]


def _walk(ev: _Evaluator, candidates: list[Candidate], parts: _Partitions, slope: float,
          early_stop: bool) -> bool:
    """Code ``candidates`` in order (stopping once one costs more than the best so far
    with ``early_stop``); whether one of them beat the rules."""
    won = False
    for c in candidates:
        before = min(ev.costs(slope).values())
        cost = _cost(ev.evaluate(c, parts[ev.bound(c)]), slope)
        won = won or cost < ev.costs(slope)[Candidate()]
        if early_stop and cost > before:
            break
    return won


class _Partitions:
    """The partition at each bound: two scans, from the rule's bound up and from the
    finest bound up to below the rule's, each segmented when first asked and
    continued only as far as asked."""

    def __init__(self, ev: _Evaluator, bounds: list[float], rule: float, labels: np.ndarray | None) -> None:
        F, V = ev.frames.shape[:2]
        self.fixed = labels is not None or F < 2 or V < 2
        self.labels = labels
        self.ev = ev
        self.found: dict[float, np.ndarray] = {}
        self.scans = {False: [b for b in bounds if b < rule], True: [b for b in bounds if b >= rule]}
        self.rule = rule
        self.running: dict[bool, Any] = {}

    def __getitem__(self, bound: float) -> np.ndarray | None:
        if self.fixed:
            return self.labels
        coarse = bound >= self.rule
        while bound not in self.found:
            if coarse not in self.running:
                from famc.encoder.segmentation import iter_segmentations
                bounds = self.scans[coarse]
                self.running[coarse] = zip(bounds, iter_segmentations(
                    self.ev.frames, self.ev.faces, bounds, criterion=self.ev.cfg.criterion))
            self.ev.progress.stage("effort search: segmentation", None, "bound", step=f"bound {bound:.3g}")
            b, seg = next(self.running[coarse])
            self.found[b] = seg.labels.astype(np.int64)
        return self.found[bound]


def _least(ev: _Evaluator, candidates: list[Candidate], labels: np.ndarray | None,
           slope: float) -> Candidate:
    """The candidate of least R·D^γ (coded if needed); on a tie the first (the incumbent)."""
    return min(candidates, key=lambda c: _cost(ev.evaluate(c, labels), slope))
