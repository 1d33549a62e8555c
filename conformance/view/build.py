"""The ``famc-view`` page of a stream: decode it, compare it with the original, pack both.

Without an original the page plays the decoded animation alone; with one it
shows the original (left) and the decoded animation (right) side by side,
the decoded vertices coloured by their error, and a caption with the rate
(bytes, bpvf) and the distortion (KG error, RMSE, max error; BRIEF §4),
computed by the same functions as ``famc-metrics``.
"""
from __future__ import annotations

import html
import math

import numpy as np

from famc.conformance.view.data import (error_codes, grid_for, pack_against, pack_errors, pack_faces,
                                        pack_temporal, quantise, vertex_errors)
from famc.conformance.view.page import THREE_URL, legend_html, render_page
from famc.decoder.api import Animation, decode
from famc.encoder.errors import InputError, OptionError
from famc.encoder.metrics import compare

__all__ = ["build_page", "AXES", "COLORMAP"]

#: ``--up`` choices: the axis that points up on screen.
AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}
#: The heat map's colour map (matplotlib's; blue for no error, red for the largest).
COLORMAP = "turbo"
_DEFAULT_FPS = 25.0     # what famc-decode writes when the stream records no rate (famc.decoder.formats)


def _colormap() -> list[list[int]]:
    """256 sRGB colours of :data:`COLORMAP`, as the page's look-up table and legend."""
    from matplotlib import colormaps
    rgb = colormaps[COLORMAP](np.linspace(0.0, 1.0, 256))[:, :3]
    return np.rint(rgb * 255).astype(int).tolist()


def _check_original(original: np.ndarray, decoded: Animation) -> None:
    if original.shape != decoded.frames.shape:
        raise InputError(f"the original has {original.shape[0]} frames of {original.shape[1]} vertices "
                         f"but the stream decodes to {decoded.frames.shape[0]} frames of "
                         f"{decoded.frames.shape[1]} vertices; give the animation the stream was encoded from")


def _view_direction(up: tuple[int, int, int]) -> list[float]:
    """Where the camera looks from: in front, to the right and a little above."""
    u = np.array(up, dtype=float)
    a = np.roll(u, 1)           # two axes across ``up`` (y-up: z in front, x to the right)
    b = np.roll(u, 2)
    return (a + 0.6 * b + 0.35 * u).tolist()


def _frame(animations: list[np.ndarray]) -> tuple[list[float], float]:
    """Centre and radius of a sphere around every frame shown (the camera's framing)."""
    lo = np.min([a.min(axis=(0, 1)) for a in animations], axis=0).astype(np.float64)
    hi = np.max([a.max(axis=(0, 1)) for a in animations], axis=0).astype(np.float64)
    radius = float(np.linalg.norm(hi - lo) / 2)
    return ((lo + hi) / 2).tolist(), radius if radius > 0 else 1.0


def _caption(anim: Animation, nbytes: int, metrics: dict | None, name: str) -> str:
    """Rate and distortion, one line of HTML."""
    F, V = anim.frames.shape[:2]
    rate = (f"{anim.fps:g} fps" if anim.fps else f"{_DEFAULT_FPS:g} fps (the stream records no rate)")
    parts = [f"<b>{html.escape(name)}</b>", f"{F} frames × {V} vertices, {len(anim.faces)} triangles, {rate}",
             f"{nbytes} bytes, {8 * nbytes / (F * V):.3f} bpvf"]
    if metrics is not None:
        parts += [f"KG error {metrics['kg_error']:.4f} %",
                  f"RMSE {metrics['rmse']:.3e} ({metrics['rmse_rel']:.2e} of the diagonal)",
                  f"max error {metrics['max_error']:.3e}"]
    return " · ".join(parts)


def _compare(data: dict, original: np.ndarray, decoded: np.ndarray, q_orig: np.ndarray, q_dec: np.ndarray,
             nbytes: int, error_max: float | None) -> tuple[dict, str]:
    """Fill ``data`` with the original, the decoded frames and the error codes; the metrics and legend."""
    data["original"] = pack_temporal(q_orig)
    # The coding error packs smaller than the decoded motion on cow (27 %), larger on horse-gallop.
    packed = {"temporal": pack_temporal(q_dec), "original": pack_against(q_dec, q_orig)}
    data["decodedMode"] = min(packed, key=lambda mode: len(packed[mode]))
    data["decoded"] = packed[data["decodedMode"]]
    errors = vertex_errors(original, decoded)
    codes, top = error_codes(errors, error_max)
    data["error"], data["frameMaxError"] = pack_errors(codes), errors.max(axis=1).tolist()
    metrics = compare(original, decoded, nbytes)
    ticks = [f"{top * k / 2:.2e}" if top else "0" for k in range(3)]
    if error_max is not None and metrics["max_error"] > error_max:
        ticks[-1] = "≥ " + ticks[-1]             # larger errors saturate at the top colour
    legend = legend_html(data["colormap"], ticks, "vertex error (scene units, "
                         f"max {metrics['max_error_rel']:.2e} of the diagonal)")
    return metrics, legend


def build_page(stream: bytes, original: np.ndarray | None = None, *, name: str = "stream",
               three_url: str = THREE_URL, up: str = "y", error_max: float | None = None) -> str:
    """The HTML page of ``stream`` (with the (F, V, 3) ``original`` compared when given).

    ``error_max`` is the error shown in the colour map's top colour (default:
    the largest error of the animation).
    """
    if error_max is not None and not (math.isfinite(error_max) and error_max > 0):
        raise OptionError(f"the heat map's top error must be a positive number of scene units, got {error_max!r}")
    anim = decode(stream)
    decoded = anim.frames
    shown = [decoded] if original is None else [np.asarray(original), decoded]
    if original is not None:
        _check_original(shown[0], anim)
    grid = grid_for(*shown)
    q_dec = quantise(decoded, grid)
    centre, radius = _frame(shown)
    data = {"frames": int(decoded.shape[0]), "vertices": int(decoded.shape[1]),
            "fps": float(anim.fps or _DEFAULT_FPS), "firstFrame": int(anim.first_frame),
            "lo": grid.lo.tolist(), "step": grid.step.tolist(), "centre": centre, "radius": radius,
            "up": list(AXES[up]), "view": _view_direction(AXES[up]),
            "faces": pack_faces(anim.faces), "colormap": _colormap(),
            "original": None, "error": None, "frameMaxError": None}
    if original is None:
        data["decoded"], data["decodedMode"] = pack_temporal(q_dec), "temporal"
        metrics, legend, labels = None, "", ["decoded"]
    else:
        metrics, legend = _compare(data, shown[0], decoded, quantise(shown[0], grid), q_dec, len(stream),
                                   error_max)
        labels = ["original", "decoded (colour: vertex error)"]
    return render_page(data, f"famc-view: {name}", _caption(anim, len(stream), metrics, name), three_url,
                       labels, legend)
