"""What a famc stream can represent, checked before the work and after it.

The encoder never clips and returns success: a value beyond a syntax range
would decode as something else, in every frame, with a decoded hash that
hashes the wrong result (issue 12).  Three checks keep it honest:

* :func:`check_reach`, before the segmentation: a grid position farther
  from the grid origin than any prediction plus any residual can reach
  (8.4, 8.5) is refused at once, naming the frame and the vertex;
* :func:`check_coefficients` and :func:`check_levels`, per segment, before
  and after the quantiser: a DCT coefficient whose level would exceed
  ``MAX_LEVEL`` (7.4.4) is refused;
* :func:`check_reconstruction`, at the end: the encoder's reconstruction
  (which equals the decoder's output) is compared with the input, and a
  vertex error far beyond what the quantiser step implies is refused —
  the safety net for any range this module does not know about.

Each refusal names the frame and the vertex (1-based, as in OBJ files),
what the stream can reach at the current quality, and the ``--qp`` (or
``--residual-qstep``) at which the input would fit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from famc.bitstream.dct import COEFF_FRAC_BITS, MAX_QSTEP
from famc.bitstream.residual_kernels import MAX_LEVEL
from famc.encoder.errors import InputError

#: Largest translation of ``tq`` in grid steps (7.4.3: |t| < 2^(20+bt) in units of 2^-bt).
TRANSLATION_REACH = float(1 << 20)
#: Largest linear entry of ``tq`` (7.4.3: |l| < 2^(bl+3) in units of 2^-bl).
LINEAR_REACH = 8.0
#: A decoded vertex may be off by this many residual steps per coordinate before the
#: encoder calls it wrong.  RDOQ leaves at most 4.1 steps on the four test animations
#: and the built-in samples at qp 12-48 (experiments/max_error.py); eight times that
#: is no quantisation error but a range failure.
ERROR_STEPS = 32.0


class UnrepresentableError(InputError):
    """The input holds positions that the stream cannot represent at this quality."""


@dataclass(frozen=True)
class Grid:
    """The geometry grid the encoder codes on: what the messages convert to and from."""
    origin: np.ndarray    # (3,) float64
    step: float           # grid step in input units
    diagonal: float       # bbox diagonal of the first frame in input units (> 0; the step if 0)
    qp: int
    qstep: int            # residual_qstep, units of 2^-4 grid steps
    qstep_given: bool     # set explicitly (then the advice is about --residual-qstep)
    weld_tolerance: float = 0.0   # welded copies may sit this far from the vertex coded for them

    @property
    def delta(self) -> float:
        """The residual quantiser step in grid units (8.5)."""
        return self.qstep / float(1 << COEFF_FRAC_BITS)

    def advice(self, factor: float) -> str:
        """What to change so that ranges ``factor`` times larger than today's fit."""
        if self.qstep_given:
            need = math.ceil(self.qstep * factor)
            if need <= MAX_QSTEP:
                return f"use --residual-qstep {need} or more, or remove the outlier"
            return "remove the outlier or fix the export: no residual step can carry it"
        # Each -6 of qp doubles the residual step (and coarsens the grid with it).
        qp = self.qp - 6 * math.ceil(math.log2(max(factor, 1.0)) + 1e-9)
        if qp >= 0:
            return f"use --qp {qp} or lower, or remove the outlier"
        return "remove the outlier or fix the export: no quality setting can carry it"


def _where(index: int, shape: tuple[int, ...], first_frame: int = 0) -> tuple[int, int]:
    """1-based (frame, vertex) of a flat index into an (F, V, ...) array."""
    t, v = np.unravel_index(index, shape)[:2]
    return first_frame + int(t) + 1, int(v) + 1


def check_reach(grid_positions: np.ndarray, q1: np.ndarray, g: Grid, segment_frames: int) -> None:
    """Refuse positions beyond any prediction plus any residual (8.4, 8.5).

    A prediction reaches at most ``|T| + |L|·|q1 - centroid|`` (both bounded by
    7.4.3) from the origin; a residual of N frames at most ``MAX_LEVEL·Δ·√N``
    (each row of the orthonormal DCT has unit norm).  Beyond their sum nothing
    the encoder chooses can decode right, so it refuses before any work.
    """
    extent = float(np.abs(q1).max(initial=0)) if q1.size else 0.0
    reach = (TRANSLATION_REACH + LINEAR_REACH * 3.0 * extent
             + MAX_LEVEL * g.delta * math.sqrt(max(segment_frames, 1)))
    from famc.encoder.framesource import as_source
    worst, frame, vertex = -1.0, 0, 0
    for first, _, block in as_source(grid_positions).blocks():   # no (F, V) temporary
        size = np.abs(block).max(axis=2)
        flat = int(np.argmax(size))
        if not float(size.flat[flat]) <= worst:      # the first largest (NaN counts as beyond)
            worst = float(size.flat[flat])
            frame, vertex = _where(flat, size.shape, first)
    if not worst > reach:
        return
    far = worst * g.step / g.diagonal
    raise UnrepresentableError(
        f"frame {frame}, vertex {vertex}: the position is {far:.3g} bounding-box diagonals "
        f"from the first frame's box, beyond the {reach * g.step / g.diagonal:.3g} famc can "
        f"represent at qp {g.qp}; {g.advice(worst / reach)}")


def _level_error(vertex: int, frame: int, off: float, worst: float, g: Grid) -> UnrepresentableError:
    return UnrepresentableError(
        f"frame {frame}, vertex {vertex + 1}: the motion model misses this position by "
        f"{off:.3g} bounding-box diagonals, a residual level of {worst:.3g} steps beyond the "
        f"coder's ±{MAX_LEVEL} at qp {g.qp}; {g.advice(worst / MAX_LEVEL)}")


def _peak(a: np.ndarray) -> float:
    """max |a| (0 when empty) by two whole-array reductions: a max over the last axis of 3
    is what made these checks cost 3 % of an encode (issue 13's timing)."""
    return max(float(a.max(initial=0)), -float(a.min(initial=0)))


def check_coefficients(coeffs: np.ndarray, residual: np.ndarray, g: Grid, first_frame: int) -> None:
    """Refuse a segment whose DCT coefficients need a level beyond ±MAX_LEVEL (7.4.4).

    ``coeffs`` and ``residual`` are the segment's (N, V, 3) DCT coefficients
    and time-domain residual in grid units; the message names the frame where
    the offending vertex's residual is largest.
    """
    if _peak(coeffs) / g.delta + 0.5 <= MAX_LEVEL:      # the common case, without a (N, V) table
        return
    scaled = np.abs(coeffs).max(axis=2) / g.delta
    worst = float(scaled.max(initial=0.0))
    vertex = int(np.argmax(scaled.max(axis=0)))
    t = int(np.argmax(np.abs(residual[:, vertex]).max(axis=1)))
    off = float(np.abs(residual[t, vertex]).max()) * g.step / g.diagonal
    raise _level_error(vertex, first_frame + t + 1, off, worst, g)


def check_levels(levels: np.ndarray, g: Grid, first_frame: int) -> None:
    """Refuse levels beyond ±MAX_LEVEL (7.4.4) that a refinement pass produced."""
    if _peak(levels) <= MAX_LEVEL:
        return
    size = np.abs(levels).max(axis=2)
    worst = int(size.max(initial=0))
    vertex = int(np.argmax(size.max(axis=0)))
    raise _level_error(vertex, first_frame + 1, worst * g.delta * g.step / g.diagonal, worst, g)


def error_bound(g: Grid, frames: np.ndarray) -> float:
    """Largest vertex error (input units) the quality setting can explain.

    ``ERROR_STEPS`` residual steps plus a grid step per coordinate, plus the
    binary32 rounding of the output (8.6) at the largest coordinate, plus the
    weld tolerance the user allowed (a copy decodes at its group's coded vertex).
    """
    ulp = float(np.spacing(np.float32(np.abs(frames).max(initial=0.0))))
    return math.sqrt(3.0) * ((ERROR_STEPS * g.delta + 1.0) * g.step + ulp) + g.weld_tolerance


def check_reconstruction(frames: np.ndarray, recon: np.ndarray, g: Grid) -> tuple[float, int, int]:
    """The largest vertex error of ``recon`` against ``frames``, relative to the diagonal.

    Returns ``(error, frame, vertex)`` (1-based); raises
    :class:`UnrepresentableError` when the error exceeds :func:`error_bound`
    (something was clipped that no other check caught).
    """
    err = np.zeros(frames.shape[:2])
    for t in range(frames.shape[0]):       # per frame: no (F, V, 3) float64 temporary
        err[t] = np.linalg.norm(recon[t].astype(np.float64) - frames[t], axis=1)
    flat = int(np.argmax(err))
    frame, vertex = _where(flat, err.shape)
    worst = float(err.flat[flat])
    bound = error_bound(g, frames)
    if not worst <= bound:
        raise UnrepresentableError(
            f"frame {frame}, vertex {vertex}: the stream would decode {worst / g.diagonal:.3g} "
            f"bounding-box diagonals from the input, beyond the {bound / g.diagonal:.3g} qp "
            f"{g.qp} allows; famc refuses rather than return a wrong animation "
            f"({g.advice(worst / bound)})")
    return worst / g.diagonal, frame, vertex


__all__ = ["UnrepresentableError", "Grid", "check_reach", "check_coefficients", "check_levels",
           "check_reconstruction",
           "error_bound", "ERROR_STEPS"]
