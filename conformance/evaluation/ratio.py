"""Rate ratio of two rate-distortion curves at equal distortion (BRIEF §5).

"Compare curves at equal KG error (rate ratio averaged over the overlapping
range, in log scale), never single points at different qualities": both
curves are interpolated linearly in ``log(rate)`` against ``log(distortion)``
and the mean of ``log(rate_a) - log(rate_b)`` over the overlapping
distortion range is exponentiated — a geometric-mean rate ratio, the way
the Bjøntegaard delta-rate compares video codecs (with piecewise-linear
instead of cubic interpolation, which a handful of points cannot support).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["rate_ratio", "pareto"]


def pareto(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """The points ``(rate, distortion)`` that no other point beats in both, by distortion.

    A curve must be monotone for the interpolation of :func:`rate_ratio`; a
    setting that costs more bits for more error is dominated and dropped.
    """
    pts = sorted((float(r), float(d)) for r, d in points if r > 0 and d > 0
                 and np.isfinite(r) and np.isfinite(d))
    out: list[tuple[float, float]] = []
    for r, d in pts:                      # increasing rate: keep strictly falling distortion
        if not out or d < out[-1][1]:
            out.append((r, d))
    return out


def rate_ratio(ours: Sequence[tuple[float, float]], theirs: Sequence[tuple[float, float]],
               distortion_range: tuple[float, float] | None = None) -> float | None:
    """Geometric-mean ratio of our rate to theirs at equal distortion over the overlapping range.

    Each curve is a list of ``(rate, distortion)`` points (bpvf, KG %), in any
    order; dominated points are dropped (:func:`pareto`).  Both curves are
    interpolated linearly in log(rate) against log(distortion) on 64 points of
    the overlapping log-distortion range, clipped to ``distortion_range`` (lo, hi)
    when given.  ``None`` when a curve has fewer than two points or the ranges
    do not overlap.  Below 1: we need fewer bits.
    """
    a = sorted((np.log(d), np.log(r)) for r, d in pareto(ours))
    b = sorted((np.log(d), np.log(r)) for r, d in pareto(theirs))
    if len(a) < 2 or len(b) < 2:
        return None
    lo, hi = max(a[0][0], b[0][0]), min(a[-1][0], b[-1][0])
    if distortion_range is not None:
        lo, hi = max(lo, np.log(distortion_range[0])), min(hi, np.log(distortion_range[1]))
    if hi <= lo:
        return None
    grid = np.linspace(lo, hi, 64)
    ra = np.interp(grid, [p[0] for p in a], [p[1] for p in a])
    rb = np.interp(grid, [p[0] for p in b], [p[1] for p in b])
    return float(np.exp(np.mean(ra - rb)))
