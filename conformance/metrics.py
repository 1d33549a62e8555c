"""Distortion and rate metrics of BRIEF §4, and the ``famc-metrics`` command.

With ``A`` the (F, V, 3) original and ``Â`` the decoded animation:

* KG error (Karni & Gotsman 2004): ``100 · ||A − Â||_F / ||A − E(A)||_F``,
  ``E(A)`` putting every vertex of frame t at the centroid of frame t;
* RMSE: ``sqrt(mean_{t,v} ||A_t^v − Â_t^v||²)``, and RMSE divided by the
  diagonal of the bounding box of the original's first frame;
* max error: ``max_{t,v} ||A_t^v − Â_t^v||`` (L∞ over the per-vertex
  Euclidean errors);
* rate: ``bpvf = 8 · bytes / (V · F)``.

Everything is computed in float64, a block of frames at a time so memory
stays bounded (about 16 MB of temporaries) whatever the sequence length.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import NamedTuple

import numpy as np

from famc.encoder.errors import InputError
from famc.encoder.formats import read_animation, read_mdd, read_pc2

__all__ = ["kg_error", "rmse", "rmse_rel", "max_error", "bpvf", "bbox_diagonal", "compare", "main",
           "SurfaceDistance", "surface_distance", "animation_surface_distance", "point_surface_distance",
           "point_triangle_distance", "sample_surface"]

_BLOCK_VALUES = 1 << 19  # float64 values per temporary: 4 MB


class _Sums(NamedTuple):
    sse: float          # sum over t, v of ||A - Â||²
    spread: float       # sum over t, v of ||A - E(A)||²
    max_sq: float       # max over t, v of ||A - Â||²
    count: int          # F * V


def _pair(original: object, decoded: object) -> tuple[np.ndarray, np.ndarray]:
    a, b = np.asarray(original), np.asarray(decoded)
    if a.ndim != 3 or a.shape[2] != 3 or 0 in a.shape:
        raise InputError(f"original must be a non-empty (F, V, 3) array, got shape {a.shape}")
    if b.shape != a.shape:
        raise InputError(f"decoded animation has shape {b.shape} (frames, vertices, 3) but the "
                         f"original has {a.shape}; compare the same sequence")
    return a, b


def _sums(original: object, decoded: object) -> _Sums:
    """One pass over frame blocks accumulating every sum the metrics need."""
    a_all, b_all = _pair(original, decoded)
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


def _relative(value: float, diagonal: float) -> float:
    if diagonal == 0.0:
        return 0.0 if value == 0.0 else math.inf
    return value / diagonal


def rmse_rel(original: object, decoded: object) -> float:
    """RMSE divided by the bounding-box diagonal of the original's first frame."""
    return _relative(rmse(original, decoded), bbox_diagonal(original))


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
           "rmse_rel": _relative(root, diagonal), "max_error": peak,
           "max_error_rel": _relative(peak, diagonal), "bbox_diagonal": diagonal}
    if nbytes is not None:
        out["bytes"] = int(nbytes)
        out["bpvf"] = bpvf(nbytes, verts, frames)
    if nbytes_without_mesh is not None:
        out["bpvf_without_mesh"] = bpvf(nbytes_without_mesh, verts, frames)
    return out


def _read_decoded(path: str) -> np.ndarray:
    """Decoded positions from a .pc2/.mdd cache, or any OBJ input read_animation accepts."""
    ext = os.path.splitext(path)[1].lower()
    if ext == ".pc2":
        frames = read_pc2(path)[0]
    elif ext == ".mdd":
        frames = read_mdd(path)[0]
    else:
        return read_animation(path).frames      # validated (finite) by the reader
    bad = ~np.isfinite(frames).all(axis=2)
    if bad.any():
        # A NaN would make every error figure NaN: an error to report, not a measurement.
        t, v = (int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{path}: frame {t + 1}, vertex {v + 1} (1-based) is not finite "
                         f"{frames[t, v].tolist()}; {int(bad.sum())} decoded position(s) are NaN "
                         "or infinite, so no error can be measured")
    return frames


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="famc-metrics",
        description="Distortion (KG error, RMSE, max error) of a decoded animation against its "
                    "original, and the rate in bits per vertex per frame (BRIEF §4).")
    p.add_argument("-i", "--input", required=True,
                   help="original: mesh .obj (with --cache), an OBJ pattern or directory")
    p.add_argument("--cache", help="original's point cache (.pc2 or .mdd) for the -i mesh")
    p.add_argument("-d", "--decoded", required=True,
                   help="decoded animation: .pc2, .mdd, OBJ pattern ('out/%%04d.obj') or directory")
    p.add_argument("-b", "--bitstream", help="the .famc stream, for the rate in bpvf")
    p.add_argument("--mesh-bytes", type=int, default=None,
                   help="bytes of the stream holding the first frame and connectivity; adds the "
                        "rate without them (as the FAMC literature reports it)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    return p


def _report(m: dict) -> str:
    lines = [f"frames × vertices  {m['frames']} × {m['vertices']}",
             f"KG error           {m['kg_error']:.6f} %",
             f"RMSE               {m['rmse']:.6e}",
             f"RMSE / bbox diag   {m['rmse_rel']:.6e}",
             f"max error          {m['max_error']:.6e}"]
    if "bpvf" in m:
        lines.append(f"rate               {m['bpvf']:.4f} bpvf ({m['bytes']} bytes)")
    if "bpvf_without_mesh" in m:
        lines.append(f"rate without mesh  {m['bpvf_without_mesh']:.4f} bpvf")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``famc-metrics``; returns the exit status (1 on a famc error)."""
    args = _parser().parse_args(argv)
    from famc.bitstream.tool import run
    return run("famc-metrics", lambda: _metrics(args))


def _metrics(args: argparse.Namespace) -> int:
    original = read_animation(args.input, args.cache).frames
    decoded = _read_decoded(args.decoded)
    nbytes = without = None
    if args.bitstream is not None:
        try:
            nbytes = os.path.getsize(args.bitstream)
        except OSError as exc:
            raise InputError(f"{args.bitstream}: cannot read the stream's size "
                             f"({exc.strerror})") from None
        if args.mesh_bytes is not None:
            if not 0 <= args.mesh_bytes <= nbytes:
                raise InputError(f"--mesh-bytes {args.mesh_bytes} is outside 0..{nbytes}, "
                                 "the stream's size")
            without = nbytes - args.mesh_bytes
    elif args.mesh_bytes is not None:
        raise InputError("--mesh-bytes needs the stream (-b STREAM.famc)")
    m = compare(original, decoded, nbytes, without)
    print(json.dumps(m, indent=2) if args.json else _report(m))
    return 0


# The surface distances have a module of their own; they are part of this API too.
from famc.conformance.surface import (SurfaceDistance, animation_surface_distance,  # noqa: E402
                                      point_surface_distance, point_triangle_distance,
                                      sample_surface, surface_distance)


if __name__ == "__main__":
    sys.exit(main())

