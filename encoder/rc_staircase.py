"""The rules' error as a staircase in qp, and the qp of the rate control's model (issue 15 item 1).

The error of the rules of qp falls by about :data:`IN_GRID_DECAY` a qp inside one
first-frame grid (``position_bits``, 6 qp wide) and jumps by :data:`GRID_JUMP` at a
grid change (chicken qp 29 -> 30: 0.65).  One reading of the error at a qp — a patch
trial's (:class:`~famc.encoder.rc_trial.PatchTrial`) or a model's probe — is carried
to every qp along it (:func:`expected_error`), and the model is built at the coarsest
qp expected at most :data:`RULE_AIM` times the goal: a coarser qp at its rules costs
fewer bytes than a finer qp with a coarser residual step (cow KG 0.15: qp 35 at 2.1x its
step 210.8 kB, qp 32 at its rules 194.2 kB at the same error), so the rules of an
integer qp are where the landing ends whenever one lands within the tolerance.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from famc.encoder.config import QP_MAX, QP_MIN, EncoderConfig

#: Inside one first-frame grid the rules' error falls by about this per qp (chicken qp 24-29:
#: 0.93-0.98, flattening towards the grid's floor).
IN_GRID_DECAY = 0.955
#: The rules' error across a change of the first-frame grid (chicken qp 29 -> 30: 0.65).
GRID_JUMP = 0.65
#: The model's qp is the coarsest whose expected error is at most RULE_AIM times the goal
#: (the coarse side of the tolerance is the cheaper one; the margin is the reading's noise).
RULE_AIM = 1.02


def band_first(q: int) -> int:
    """The first (coarsest) integer qp of ``q``'s first-frame grid, at most 5 below it."""
    from famc.encoder.rc_landing import grid_bits
    first = q
    while first - 1 >= max(QP_MIN, q - 5) and grid_bits(first - 1) == grid_bits(q):
        first -= 1
    return first


def expected_error(q: int, q0: int, e0: float) -> float:
    """The rules' error at ``q`` from ``e0`` measured at ``q0``: :data:`IN_GRID_DECAY` per qp
    inside a first-frame grid, :data:`GRID_JUMP` across each grid change."""
    from famc.encoder.rc_landing import grid_bits
    e = e0
    for j in range(min(q, q0), max(q, q0)):
        factor = GRID_JUMP if grid_bits(j + 1) != grid_bits(j) else IN_GRID_DECAY
        e = e * factor if q > q0 else e / factor
    return e


def expected_at(q: int, readings: dict[int, float]) -> float:
    """The rules' error at ``q`` from the nearest reading (qp -> error; the finer one of two
    as near: the staircase is steeper across a grid change than it measures inside one)."""
    q0 = min(readings, key=lambda r: (abs(r - q), -r))
    return expected_error(q, q0, readings[q0])


def coarsest_within(readings: dict[int, float], goal: float, aim: float = RULE_AIM) -> int:
    """The coarsest qp whose rules are expected at most ``aim`` times ``goal``."""
    for q in range(QP_MIN, QP_MAX + 1):
        if expected_at(q, readings) <= goal * aim:
            return q
    return QP_MAX


def trial_qp(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, goal: float,
             kwargs: dict, stats: Any, per_rmse: float = 1.0) -> int:
    """The qp of the first model, read by patch trials (relative RMSE ``goal``).

    The first trial runs at the first qp of the prior's grid (error = 0.22 δ,
    :func:`~famc.encoder.rc_landing.predicted_qp`); when the qp it calls for lies in
    another grid, the jumps between are not known well enough (chicken's 0.65, chain8's
    about 0.5), so a second trial reads that qp itself and the qp is taken from it."""
    from famc.encoder.rc_landing import clamp, grid_bits, predicted_qp, rule_at
    from famc.encoder.rc_onemodel import _timed
    from famc.encoder.rc_trial import PatchTrial
    trial = PatchTrial(frames, faces, cfg)
    first = np.asarray(frames[0], dtype=np.float64)
    readings: dict[int, float] = {}
    q = band_first(int(round(clamp(predicted_qp(goal)))))
    stats.predicted_qp = float(q)
    for _ in range(2):
        with kwargs["progress"].within(f"rate control: trial of qp {q} on {trial.vertices.size} vertices"), \
                _timed(stats, "trial"):
            readings[q] = trial.error(rule_at(cfg, float(q), first))
        stats.trials += 1
        stats.points.append((float(q), 0, readings[q] * per_rmse, False))
        if readings[q] <= 0.0:
            return q
        following = coarsest_within({q: readings[q]}, goal)
        if following in readings or grid_bits(following) == grid_bits(q):
            return following
        q = following
    return coarsest_within(readings, goal)


def next_model_qp(readings: dict[int, float], goal: float, window: tuple[float, float],
                  aim: float = RULE_AIM) -> int | None:
    """The qp of the next model from the models' readings at their rules (qp -> error), or
    None when no rule qp is left to try: the goal lies between two adjacent qps read.

    Inside a grid the staircase carries a reading a qp or two well (its decay is 0.92-0.96
    a qp); across a grid change it does not (the jump is 0.65 on chicken, about 0.85 on
    cow: 41 -> 42), so when the qp the staircase calls for would leave the goal inside a
    jump next to the reading, the qp across the jump is read rather than trusted (a residual
    step stretched across it cost cow RMSE 2e-4 12 % more bytes than qp 41's rules)."""
    above = [q for q, e in readings.items() if e > goal * window[1]]
    below = [q for q, e in readings.items() if e < goal * window[0]]
    if above and below and min(below) - max(above) <= 1:
        return None
    q = coarsest_within(readings, goal, aim)
    if expected_at(q, readings) < goal * window[0] and q - 1 >= QP_MIN:
        q = q - 1                 # inside a jump: the coarse side, whose error the jump hides
        if q in readings:
            q = q + 1
    return None if q in readings else q
