"""The Draco peer: every frame coded on its own by Google's Draco (DracoPy, optional extra ``bench``).

What most people would reach for.  The rate counts every frame's whole
Draco file, connectivity included (Draco has no notion of an animation).

Draco's edgebreaker reorders the vertices, and merges those that fall into
the same quantisation cell, so a decoded frame is neither in the input's
order nor of its size.  The order is recovered exactly from the positions:
Draco quantises every coordinate with one step ``range / (2^bits - 1)``
(one range for all three axes) and codes the quantised values losslessly,
so vertex v decodes to the lattice point nearest to it, and no other
decoded point (all lattice points) is nearer.  A KD-tree query of the input
frame against the decoded points therefore gives each input vertex its own
decoded position (at a tie, one at the same distance: the same error).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["DracoUnavailable", "available", "DracoRun", "encode_decode_draco", "vertex_order"]

#: Compression level of the BRIEF §5 numbers (the slowest, best one).
COMPRESSION_LEVEL = 10


class DracoUnavailable(RuntimeError):
    """DracoPy is not installed (``pip install famc[bench]``)."""


def _dracopy():
    try:
        import DracoPy
    except ImportError:
        raise DracoUnavailable("the Draco peer needs DracoPy (pip install 'famc[bench]' or "
                               "pip install DracoPy); skipped") from None
    return DracoPy


def available() -> bool:
    """Whether DracoPy can be imported."""
    try:
        _dracopy()
    except DracoUnavailable:
        return False
    return True


@dataclass
class DracoRun:
    nbytes: int
    decoded: np.ndarray        # (F, V, 3) float32 in the input's vertex order
    encode_s: float
    decode_s: float
    merged: int                # input vertices Draco merged with another, summed over frames


def vertex_order(points: np.ndarray, decoded_points: np.ndarray) -> np.ndarray:
    """``order[v]``: the index of input vertex ``v`` among Draco's decoded points."""
    _, order = cKDTree(np.asarray(decoded_points, dtype=np.float64)).query(
        np.asarray(points, dtype=np.float64))
    return order.astype(np.int64)


def encode_decode_draco(frames: np.ndarray, faces: np.ndarray, bits: int) -> DracoRun:
    """Code each frame with ``quantization_bits=bits``; the decoded frames back in input order."""
    draco = _dracopy()
    F, V, _ = frames.shape
    faces = np.ascontiguousarray(faces, dtype=np.uint32)
    out = np.empty((F, V, 3), dtype=np.float32)
    nbytes, t_enc, t_dec, merged = 0, 0.0, 0.0, 0
    for t in range(F):
        t0 = time.perf_counter()
        blob = draco.encode(frames[t], faces, quantization_bits=bits,
                            compression_level=COMPRESSION_LEVEL)
        t1 = time.perf_counter()
        mesh = draco.decode(blob)
        t2 = time.perf_counter()
        t_enc, t_dec, nbytes = t_enc + t1 - t0, t_dec + t2 - t1, nbytes + len(blob)
        points = np.asarray(mesh.points)
        merged += V - len(points)
        out[t] = points.astype(np.float32)[vertex_order(frames[t], points)]
    return DracoRun(nbytes, out, t_enc, t_dec, merged)
