"""The first-frame grid and the transform precision chosen per animation by a cheap trial (issue 14).

The rules of :meth:`EncoderConfig.resolved` set ``position_bits`` from ``--qp``
alone and ``linear_bits = position_bits − 5``; translations are coded in whole
grid steps, so the grid also sets their precision.  How much precision pays
depends on the motion: where the parts' transforms predict the frames far
below the residual step (rigid, affine, smoothly skinned motion), the error is
the transforms' and the grid's rounding and one more bit of either lowers it
for little rate; where the residuals carry the motion (an elastic cow) the
extra bits buy nothing (docs/codec.md, ``experiments/grid_sweep.py``).

The trial codes the rules and each candidate of :data:`CANDIDATES` (offsets of
``position_bits`` and ``linear_bits``) on a sub-sequence — about
:data:`TRIAL_SHARE` of the frames in two windows spread over the animation
(:func:`famc.encoder.rdsearch.evaluation_frames`), every frame's vertices —
and keeps the one of least R·D^γ, γ being the rules' own slope between qp and
qp + 6 on the same frames (:data:`SLOPE_QP`; the criterion of ``--effort``,
:mod:`famc.encoder.rdsearch`): a candidate wins when it lies below the rules'
curve, i.e. gives their quality for fewer bits.
The rate counts the first frame and connectivity once and the segments scaled
to the whole animation.  Only encoder decisions change: the MESH unit carries
``position_bits`` and every ANIMATION_SEGMENT its ``transform_linear_bits``
(docs/mesh.md, docs/bitstream.md 7.4), so the decoder is untouched.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from famc.bitstream.limits import MAX_LINEAR_BITS, MAX_POSITION_BITS
from famc.encoder.config import QP_MAX, EncoderConfig

#: (position_bits, linear_bits) offsets tried besides the rules' (0, 0).  Measured on the
#: held-out set and cow (experiments/grid_sweep.py, qp 30): +1/+1 beats +1/0 and 0/+1 wherever
#: precision pays, so the two stay coupled.
CANDIDATES: tuple[tuple[int, int], ...] = ((1, 1),)
#: Share of the frames each trial encode codes (in two windows).
TRIAL_SHARE = 0.04
#: Fewest trial frames: a shorter animation keeps the rules (too few frames to extrapolate from).
MIN_TRIAL_FRAMES = 4
#: Range the measured slope is clipped to (as rdsearch.SLOPE_RANGE).
SLOPE_RANGE = (0.05, 1.0)
#: The slope is measured against the rules of qp + 6, whose grid and transform precision are one
#: bit finer (position_bits follows log2(1/δ)): qp + 3 often keeps the grid, and on sequences whose
#: error is the transforms' rounding it then measures a slope of nothing but residual step.
SLOPE_QP = 6


def trial_frames(num_frames: int, segment_frames: int) -> tuple[np.ndarray, int] | None:
    """The frames the trial codes (increasing) and the segment length to code them with;
    None when the animation is too short for a trial."""
    from famc.encoder.rdsearch import evaluation_frames
    count = round(TRIAL_SHARE * num_frames)
    if count < MIN_TRIAL_FRAMES:
        return None
    window = min(segment_frames, count // 2)
    return evaluation_frames(num_frames, segment_frames, 2 * window, pieces=2)


def candidate_config(rule: EncoderConfig, offset: tuple[int, int]) -> EncoderConfig:
    """The rules with ``position_bits`` and ``linear_bits`` moved by ``offset``, explicit and in range."""
    g, lin = offset
    bits = min(MAX_POSITION_BITS, max(1, rule.position_bits + g))
    return replace(rule, position_bits=bits,
                   linear_bits=min(MAX_LINEAR_BITS, max(0, rule.linear_bits + lin)))


def choose_grid(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, fps: float | None = None,
                labels: np.ndarray | None = None) -> tuple[EncoderConfig, np.ndarray | None]:
    """``(cfg, labels)`` with ``position_bits`` and ``linear_bits`` explicit: the trial's choice
    (module docstring), and the partition it coded with.

    The segmentation reads the input frames, not the grid, so it is the same
    for every candidate: it runs once, on every frame as the encode itself
    would run it (or ``labels``, a caller's partition, is used), and the trial
    encodes and the encode that follows share it.  ``(cfg, labels)`` come back
    unchanged when the grid trial is off, either value is given explicitly,
    or the animation is too short for a trial.
    """
    from famc.encoder.framesource import as_source
    from famc.encoder.pipeline import _segmentation, encode_animation
    F = frames.shape[0]
    trial = trial_frames(F, cfg.segment_frames)
    if not cfg.grid_trial or cfg.position_bits is not None or cfg.linear_bits is not None \
            or trial is None:
        return cfg, labels
    rule = cfg.resolved()
    if labels is None:
        labels = _segmentation(as_source(frames), faces, rule)[0]
    sub, length = trial
    part = frames.take_frames(sub) if hasattr(frames, "take_frames") else np.asarray(frames)[sub]
    scale = F / sub.size

    def point(c: EncoderConfig) -> tuple[float, float]:
        trial_cfg = replace(cfg, grid_trial=False, segment_frames=length, qp=c.qp, max_error=c.max_error,
                            position_bits=c.position_bits, linear_bits=c.linear_bits)
        r = encode_animation(part, faces, trial_cfg, fps=fps, labels=labels)
        scaling = r.unit_bytes.get("ANIMATION_SEGMENT", 0) + r.unit_bytes.get("DECODED_HASH", 0)
        bits = 8.0 * (len(r.data) + (scale - 1.0) * scaling)
        return bits, scale * float(np.square(r.reconstruction - part).sum())

    r0, d0 = point(rule)
    # The rules of qp + 6 on the same partition: the slope of the precision and the step alone.
    finer = replace(cfg, qp=cfg.qp + SLOPE_QP, max_error=rule.max_error).resolved()
    gamma = _slope((r0, d0), point(finer)) if cfg.qp + SLOPE_QP <= QP_MAX else 0.4
    best, best_cost = (rule.position_bits, rule.linear_bits), r0 * max(d0, 1e-30) ** gamma
    for offset in CANDIDATES:
        c = candidate_config(rule, offset)
        if (c.position_bits, c.linear_bits) == best:
            continue
        r, d = point(c)
        cost = r * max(d, 1e-30) ** gamma
        if cost < best_cost:
            best, best_cost = (c.position_bits, c.linear_bits), cost
    return replace(cfg, position_bits=best[0], linear_bits=best[1]), labels


def _slope(a: tuple[float, float], b: tuple[float, float]) -> float:
    """γ = −Δlog R / Δlog D between two (bits, SSE) points, clipped to :data:`SLOPE_RANGE`."""
    (r0, d0), (r1, d1) = a, b
    if min(r0, r1, d0, d1) <= 0 or abs(math.log(d0 / d1)) < 1e-9:
        return 0.4
    return float(np.clip(-math.log(r0 / r1) / math.log(d0 / d1), *SLOPE_RANGE))
