"""The ``famc-metrics`` command, and the metrics of BRIEF §4 (:mod:`famc.encoder.metrics`).

With ``A`` the (F, V, 3) original and ``Â`` the decoded animation:

* KG error (Karni & Gotsman 2004): ``100 · ||A − Â||_F / ||A − E(A)||_F``,
  ``E(A)`` putting every vertex of frame t at the centroid of frame t;
* RMSE: ``sqrt(mean_{t,v} ||A_t^v − Â_t^v||²)``, and RMSE divided by the
  diagonal of the bounding box of the original's first frame;
* max error: ``max_{t,v} ||A_t^v − Â_t^v||`` (L∞ over the per-vertex
  Euclidean errors);
* rate: ``bpvf = 8 · bytes / (V · F)``.

The functions are :mod:`famc.encoder.metrics`'s (the encoder's rate control
needs them and must not import this package); they are re-exported here.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from famc.encoder.errors import InputError
from famc.encoder.formats import read_animation, read_mdd, read_pc2
from famc.encoder.metrics import bbox_diagonal, bpvf, compare, kg_error, max_error, rmse, rmse_rel

__all__ = ["kg_error", "rmse", "rmse_rel", "max_error", "bpvf", "bbox_diagonal", "compare", "main",
           "SurfaceDistance", "surface_distance", "animation_surface_distance", "point_surface_distance",
           "point_triangle_distance", "sample_surface"]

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
    from famc.bitstream.tool import add_version
    return add_version(p)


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

