"""Distortion and rate metrics of BRIEF §4, computed in float64 a block of frames at a time.

With ``A`` the (F, V, 3) original and ``Â`` the decoded animation:

* KG error (Karni & Gotsman 2004): ``100 · ||A − Â||_F / ||A − E(A)||_F``,
  ``E(A)`` putting every vertex of frame t at the centroid of frame t;
* RMSE: ``sqrt(mean_{t,v} ||A_t^v − Â_t^v||²)``, and RMSE divided by the
  diagonal of the bounding box of the original's first frame;
* max error: ``max_{t,v} ||A_t^v − Â_t^v||`` (L∞ over the per-vertex
  Euclidean errors);
* rate: ``bpvf = 8 · bytes / (V · F)``.

Memory stays bounded (about 16 MB of temporaries) whatever the sequence
length.  They live in the encoder, whose rate control and report need them;
``famc.conformance.metrics`` (the ``famc-metrics`` command, the evaluation)
uses the same functions: the encoder never imports the conformance package.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from famc.encoder.errors import InputError

__all__ = ["kg_error", "rmse", "rmse_rel", "max_error", "bpvf", "bbox_diagonal", "compare", "paired",
           "relative"]

_BLOCK_VALUES = 1 << 19  # float64 values per temporary: 4 MB


class _Sums(NamedTuple):
    sse: float          # sum over t, v of ||A - Â||²
    spread: float       # sum over t, v of ||A - E(A)||²
    max_sq: float       # max over t, v of ||A - Â||²
    count: int          # F * V


def paired(original: object, decoded: object) -> tuple[np.ndarray, np.ndarray]:
    """The two animations as arrays, after checking they have the same (F, V, 3) shape."""
    a, b = np.asarray(original), np.asarray(decoded)
    if a.ndim != 3 or a.shape[2] != 3 or 0 in a.shape:
        raise InputError(f"original must be a non-empty (F, V, 3) array, got shape {a.shape}")
    if b.shape != a.shape:
        raise InputError(f"decoded animation has shape {b.shape} (frames, vertices, 3) but the "
                         f"original has {a.shape}; compare the same sequence")
    return a, b


def _sums(original: object, decoded: object) -> _Sums:
    """One pass over frame blocks accumulating every sum the metrics need."""
    a_all, b_all = paired(original, decoded)
    frames, verts = a_all.shape[:2]
    step = max(1, _BLOCK_VALUES // (3 * verts))
    sse = spread = max_sq = 0.0
    for s in range(0, frames, step):
        a = a_all[s:s + step].astype(np.float64)
        d = a - b_all[s:s + step].astype(np.float64)
        err = np.einsum("tvi,tvi->tv", d, d)
        sse += float(err.sum())
        max_sq = max(max_sq, float(err.max()))
        c = a - a.mean(axis=1, keepdims=True)
        spread += float(np.einsum("tvi,tvi->", c, c))
    return _Sums(sse, spread, max_sq, frames * verts)


def _kg(s: _Sums) -> float:
    if s.spread == 0.0:
        # Every frame collapsed to a point: KG is undefined unless nothing differs.
        return 0.0 if s.sse == 0.0 else math.inf
    return 100.0 * math.sqrt(s.sse) / math.sqrt(s.spread)


def bbox_diagonal(original: object) -> float:
    """Diagonal of the axis-aligned bounding box of the original's first frame."""
    a = np.asarray(original)
    first = np.asarray(a[0], dtype=np.float64)
    return float(np.linalg.norm(first.max(axis=0) - first.min(axis=0)))


def kg_error(original: object, decoded: object) -> float:
    """KG error in percent, ``100 · ||A − Â||_F / ||A − E(A)||_F`` (BRIEF §4)."""
    return _kg(_sums(original, decoded))


def rmse(original: object, decoded: object) -> float:
    """``sqrt(mean over t, v of ||A_t^v − Â_t^v||²)``, in the units of the positions."""
    s = _sums(original, decoded)
    return math.sqrt(s.sse / s.count)


def relative(value: float, diagonal: float) -> float:
    """``value / diagonal``; 0 / 0 is 0 and x / 0 infinite (a collapsed first frame)."""
    if diagonal == 0.0:
        return 0.0 if value == 0.0 else math.inf
    return value / diagonal


def rmse_rel(original: object, decoded: object) -> float:
    """RMSE divided by the bounding-box diagonal of the original's first frame."""
    return relative(rmse(original, decoded), bbox_diagonal(original))


def max_error(original: object, decoded: object) -> float:
    """``max over t, v of ||A_t^v − Â_t^v||`` (L∞ of the per-vertex Euclidean errors)."""
    return math.sqrt(_sums(original, decoded).max_sq)


def bpvf(nbytes: int, n_vertices: int, n_frames: int) -> float:
    """Bits per vertex per frame, ``8 · bytes / (V · F)``."""
    if n_vertices <= 0 or n_frames <= 0:
        raise InputError(f"bpvf needs V > 0 and F > 0, got V={n_vertices}, F={n_frames}")
    return 8.0 * nbytes / (n_vertices * n_frames)


def compare(original: object, decoded: object, nbytes: int | None = None,
            nbytes_without_mesh: int | None = None) -> dict:
    """Every metric at once (one pass over the data).

    Keys: ``frames``, ``vertices``, ``kg_error`` (%), ``rmse``, ``rmse_rel``,
    ``max_error``, ``max_error_rel``, ``bbox_diagonal``; plus ``bytes`` and
    ``bpvf`` when ``nbytes`` is given, and ``bpvf_without_mesh`` when
    ``nbytes_without_mesh`` (the stream without first frame and
    connectivity, as the FAMC literature counts) is given.
    """
    s = _sums(original, decoded)
    frames, verts = np.shape(original)[:2]
    diagonal = bbox_diagonal(original)
    root = math.sqrt(s.sse / s.count)
    peak = math.sqrt(s.max_sq)
    out = {"frames": int(frames), "vertices": int(verts), "kg_error": _kg(s), "rmse": root,
           "rmse_rel": relative(root, diagonal), "max_error": peak,
           "max_error_rel": relative(peak, diagonal), "bbox_diagonal": diagonal}
    if nbytes is not None:
        out["bytes"] = int(nbytes)
        out["bpvf"] = bpvf(nbytes, verts, frames)
    if nbytes_without_mesh is not None:
        out["bpvf_without_mesh"] = bpvf(nbytes_without_mesh, verts, frames)
    return out
