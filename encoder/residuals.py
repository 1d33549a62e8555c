"""Encoder side of the residuals: forward temporal DCT, dead-zone quantiser or RDOQ, closed loop.

The residual of a segment (paper eq. 9) is ``e = q_t - P_t`` in grid units: the
frames on the geometry grid minus the normative skinning prediction.  Each of
the 3V time series is transformed by the orthonormal DCT-II along the frames
(eq. 10) with the float basis of which the decoder's integer table is the
rounding (:func:`famc.bitstream.dct.basis_float`), quantised to integer
levels, and reconstructed with the *normative* integer inverse
(:func:`famc.bitstream.dct.inverse_dct`), so that the encoder's reconstruction
is the decoder's output.

Units: coefficients are in grid units (orthonormal transform of grid-unit
residuals); ``qstep`` is ``residual_qstep``, in units of 2^-4 grid steps, so
the quantiser step is ``qstep / 16`` grid units.
"""
from __future__ import annotations

import numpy as np

from famc.bitstream.dct import COEFF_FRAC_BITS, MAX_QSTEP, basis_float, inverse_dct
from famc.bitstream.residual_kernels import MAX_LEVEL
from famc.encoder.errors import InputError, OptionError

#: Half-width of the zero bin in quantiser steps used when none is given: a
#: uniform quantiser with rounding offset 1/3 (the H.264 intra choice) —
#: measured in docs/residuals.md.
DEFAULT_DEADZONE = 2.0 / 3.0


def _check_residual(residual: np.ndarray) -> np.ndarray:
    arr = np.asarray(residual, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1:
        raise InputError(f"residual must be an (N, V, 3) array with N >= 1, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError("residual holds NaN or infinite values")
    return arr


def forward_dct(residual_grid: np.ndarray) -> np.ndarray:
    """Orthonormal DCT-II along frames: ``C[k] = sum_n B[n, k] e[n]``, (N, V, 3) float64.

    The inverse of this transform is ``e = B C``, which the decoder evaluates
    with the integer table ``round(2^14 B)`` (8.5).
    """
    e = _check_residual(residual_grid)
    N, V, _ = e.shape
    B = basis_float(N)
    return (B.T @ e.reshape(N, V * 3)).reshape(N, V, 3)


def _check_qstep(qstep: int) -> int:
    if not isinstance(qstep, (int, np.integer)) or not 1 <= qstep <= MAX_QSTEP:
        raise OptionError(f"residual qstep must be an integer in 1..{MAX_QSTEP} "
                          f"(units of 2^-{COEFF_FRAC_BITS} grid steps), got {qstep!r}")
    return int(qstep)


def quantise(coeffs: np.ndarray, qstep: int, deadzone: float = DEFAULT_DEADZONE) -> np.ndarray:
    """Dead-zone uniform quantiser: levels (N, V, 3) int64.

    With ``delta = qstep / 16`` grid units, ``|level| = floor(|c| / delta + 1 - deadzone)``:
    coefficients with ``|c| < deadzone * delta`` become 0 and the other bins keep
    the width delta.  ``deadzone = 0.5`` is plain rounding; larger values trade
    distortion for rate (zeros are cheap).  Levels are clipped to the syntax range.
    """
    q = _check_qstep(qstep)
    if not 0.5 <= deadzone < 1.0:
        raise OptionError(f"deadzone must be in [0.5, 1) quantiser steps, got {deadzone!r}")
    c = np.asarray(coeffs, dtype=np.float64)
    scaled = np.abs(c) * ((1 << COEFF_FRAC_BITS) / q)
    mag = np.minimum(np.floor(scaled + (1.0 - deadzone)), MAX_LEVEL).astype(np.int64)
    return np.where(c < 0, -mag, mag)


def choose_levels(coeffs: np.ndarray, qstep: int, deadzone: float = DEFAULT_DEADZONE,
                  faces: np.ndarray | None = None, rdoq: bool = True,
                  overwrite: bool = False) -> np.ndarray:
    """The levels the encoder codes for a segment's coefficients: RDOQ or the dead-zone quantiser.

    RDOQ (:func:`famc.encoder.rdoq.rdoq_levels`) needs the MESH ``faces`` for
    the neighbour contexts (docs/residuals.md, 9.6); ``deadzone`` is then unused.
    With ``overwrite``, RDOQ may use the memory of ``coeffs`` (float64) for its
    scaled magnitudes (one (N, V, 3) array less; the caller drops ``coeffs``).
    """
    if not rdoq:
        return quantise(coeffs, qstep, deadzone)
    from famc.encoder.rdoq import rdoq_levels
    return rdoq_levels(coeffs, _check_qstep(qstep), faces, overwrite=overwrite)


#: A vertex whose integer reconstruction misses its residual by more than this many
#: quantiser steps is re-quantised (:func:`refine_levels`); quantisation alone leaves
#: at most about 4 steps (docs/residuals.md), so normal segments are never touched.
REFINE_STEPS = 8.0


def refine_levels(levels: np.ndarray, residual: np.ndarray, qstep: int,
                  passes: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Levels whose normative reconstruction follows large residuals: ``(levels, reconstructed)``.

    The decoder's inverse DCT uses the basis rounded to 2^-14 (8.5), a relative
    error of about 2^-15·√N per coefficient.  It is invisible for ordinary
    residuals but not for a spike thousands of steps tall: there the rounding
    alone moves the vertex by many steps, in every frame of the segment.  The
    encoder closes the loop: where a vertex misses its residual by more than
    ``REFINE_STEPS`` steps plus the grid step the integer output rounds to, the DCT of the miss is quantised and added to its
    levels, until no vertex does (each pass shrinks the miss by about 2^-15·√N).
    """
    q = _check_qstep(qstep)
    delta = q / float(1 << COEFF_FRAC_BITS)
    given = levels
    levels = np.asarray(levels, dtype=np.int64)
    recon = reconstruct(levels, q)
    residual = np.asarray(residual, dtype=np.float64)
    for _ in range(passes):
        # + 1 grid step: the reconstruction is an integer, whatever the step (8.5).
        bad = np.flatnonzero(_largest_miss(residual, recon) > REFINE_STEPS * delta + 1.0)
        if bad.size == 0:
            break
        if levels is given:
            levels = levels.copy()      # the caller's levels are left as they were
        miss = residual[:, bad] - recon[:, bad]
        levels[:, bad] += np.rint(forward_dct(miss) / delta).astype(np.int64)
        recon[:, bad] = reconstruct(levels[:, bad], q)
    return levels, recon


def _largest_miss(residual: np.ndarray, recon: np.ndarray, values: int = 1 << 21) -> np.ndarray:
    """(V,) ``max |residual − recon|`` over frames and xyz, a block of vertices at a time
    (a segment of a 50k-vertex mesh would otherwise need two 77 MB temporaries)."""
    N, V = residual.shape[:2]
    out = np.empty(V)
    step = max(1, values // max(1, 3 * N))
    for a in range(0, V, step):
        out[a:a + step] = np.abs(residual[:, a:a + step] - recon[:, a:a + step]).max(axis=(0, 2))
    return out


def reconstruct(levels: np.ndarray, qstep: int) -> np.ndarray:
    """The residual the decoder reconstructs, (N, V, 3) int64 grid units (normative 8.5)."""
    return inverse_dct(np.asarray(levels, dtype=np.int64), _check_qstep(qstep))


def code_residual(residual_grid: np.ndarray, qstep: int,
                  deadzone: float = DEFAULT_DEADZONE) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop for one segment: ``(levels, reconstructed residual)``.

    The decoded grid positions are ``P + reconstructed``, exactly as the decoder
    computes them.
    """
    levels = quantise(forward_dct(residual_grid), qstep, deadzone)
    return levels, reconstruct(levels, qstep)


__all__ = ["DEFAULT_DEADZONE", "REFINE_STEPS", "forward_dct", "quantise", "choose_levels", "refine_levels",
           "reconstruct", "code_residual"]
