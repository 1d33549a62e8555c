"""What ``famc-view`` puts in its page: positions, faces and errors, packed compactly.

The page must stay small enough to open and mail around (horse-gallop decoded
is 4.9 MB of float32), so every array is packed the same way before it goes
into the page as base64 text:

* positions are quantised on a 16-bit grid over the bounding box of every
  frame shown (``lo + q · step`` per axis, ``q`` in 0..65535): the display
  error is at most half a step, 1/131070 of the box, far below a pixel;
* the values are laid out as trajectories, ``(3, V, F)``: axis, vertex, then
  frame, so that deflate sees each coordinate's path through time in one run
  (on horse-gallop 42 % fewer bytes than frame after frame);
* the original is sent as the difference from its previous frame; the
  decoded animation likewise, or as its difference from the original (its
  coding error) when an original is given and that packs smaller; all
  differences modulo 2^16;
* 16-bit values are split into a plane of low bytes and a plane of high
  bytes, and every array is deflated (zlib, RFC 1950): the page inflates it
  with the browser's own ``DecompressionStream('deflate')``, no library;
* the per-vertex error of each frame (the Euclidean distance between the
  original and the decoded vertex, BRIEF §4) is one byte, ``round(255 · e /
  e_max)`` with ``e_max`` the largest over the animation (or the scale the
  user gives, larger errors taking the top colour), laid out ``(V, F)``.

The page undoes exactly these steps (:mod:`famc.conformance.view.page`).
"""
from __future__ import annotations

import base64
import zlib

import numpy as np

__all__ = ["Grid", "grid_for", "quantise", "trajectories", "pack_u16", "pack_bytes", "pack_temporal",
           "pack_against", "pack_faces", "pack_errors", "vertex_errors", "error_codes", "LEVELS"]

#: Largest quantised coordinate: positions take 16 bits.
LEVELS = 65535


class Grid:
    """The 16-bit display grid ``lo + q · step`` (per axis) over a bounding box."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        self.lo = np.asarray(lo, dtype=np.float64)
        extent = np.asarray(hi, dtype=np.float64) - self.lo
        # A flat axis (every vertex in one plane) still needs a non-zero step.
        self.step = np.where(extent > 0, extent / LEVELS, 1.0)

    def positions(self, q: np.ndarray) -> np.ndarray:
        """The float32 positions the page shows for the grid values ``q`` (what its JS computes)."""
        return (self.lo + q.astype(np.float64) * self.step).astype(np.float32)


def grid_for(*animations: np.ndarray) -> Grid:
    """The grid over the bounding box of every frame of every (F, V, 3) animation given."""
    lo = np.min([a.min(axis=(0, 1)) for a in animations], axis=0)
    hi = np.max([a.max(axis=(0, 1)) for a in animations], axis=0)
    return Grid(lo, hi)


def quantise(frames: np.ndarray, grid: Grid) -> np.ndarray:
    """(F, V, 3) positions as uint16 grid values (nearest; the box holds them all)."""
    q = np.rint((np.asarray(frames, dtype=np.float64) - grid.lo) / grid.step)
    return np.clip(q, 0, LEVELS).astype(np.uint16)


def trajectories(q: np.ndarray) -> np.ndarray:
    """(F, V, 3) grid values laid out (3, V, F): each coordinate's path through time in one run."""
    return np.ascontiguousarray(np.transpose(q, (2, 1, 0)))


def pack_bytes(data: bytes) -> str:
    """Deflated (zlib, level 9) and base64: what the page inflates with DecompressionStream."""
    return base64.b64encode(zlib.compress(data, 9)).decode("ascii")


def pack_u16(values: np.ndarray) -> str:
    """uint16 values as a plane of low bytes then a plane of high bytes, packed.

    The planes deflate better than interleaved bytes: the high bytes of small
    differences are nearly all 0x00 or 0xff.
    """
    v = np.ascontiguousarray(values, dtype="<u2").reshape(-1).view(np.uint8).reshape(-1, 2)
    return pack_bytes(v[:, 0].tobytes() + v[:, 1].tobytes())


def pack_temporal(q: np.ndarray) -> str:
    """(F, V, 3) grid values as trajectories: frame 0, then each frame minus the previous (mod 2^16)."""
    t = trajectories(q)
    d = t.copy()
    d[:, :, 1:] -= t[:, :, :-1]     # uint16 arithmetic wraps: the page adds back modulo 2^16
    return pack_u16(d)


def pack_against(q: np.ndarray, reference: np.ndarray) -> str:
    """(F, V, 3) grid values as trajectories of their difference from ``reference`` (mod 2^16)."""
    return pack_u16(trajectories(q - reference))


def pack_faces(faces: np.ndarray) -> str:
    """(T, 3) vertex indices as little-endian uint32, packed."""
    return pack_bytes(np.ascontiguousarray(faces, dtype="<u4").tobytes())


def pack_errors(codes: np.ndarray) -> str:
    """(F, V) error codes laid out (V, F), packed."""
    return pack_bytes(np.ascontiguousarray(codes.T).tobytes())


def vertex_errors(original: np.ndarray, decoded: np.ndarray) -> np.ndarray:
    """(F, V) float64 Euclidean distance of each decoded vertex to the original, frame by frame."""
    out = np.empty(original.shape[:2], dtype=np.float64)
    for t in range(len(original)):          # one frame at a time: memory stays at one frame of float64
        out[t] = np.linalg.norm(original[t].astype(np.float64) - decoded[t].astype(np.float64), axis=1)
    return out


def error_codes(errors: np.ndarray, scale: float | None = None) -> tuple[np.ndarray, float]:
    """(F, V) errors as uint8 codes ``round(255 · min(e, s) / s)`` and the scale ``s``.

    ``s`` is ``scale`` when given (``--error-max``: pages compared at one scale),
    else the largest error; with ``s = 0`` every code is 0.
    """
    top = float(errors.max()) if scale is None and errors.size else float(scale or 0.0)
    if top == 0.0:
        return np.zeros(errors.shape, dtype=np.uint8), 0.0
    return np.rint(np.minimum(errors, top) * (255.0 / top)).astype(np.uint8), top
