"""The MD5 a conformance stream's decoded output is compared by (docs/conformance.md).

For a Main-profile stream it is the MD5 of clause 7.5: the decoded positions
as binary32 little endian, frame by frame, vertex by vertex, x y z.  For an
Asset-profile stream the decoded polygons, texture coordinates and materials
are decoded output too, so the same MD5 continues over them (all integers
int32 little endian, texts UTF-8 each followed by one 0x00 byte):

1. P, then the P + 1 polygon offsets and the C corner vertex indices (8.1.4);
2. with texture coordinates: N, every corner's entry index, then the N entries'
   (u, v) as binary32 (8.1.6);
3. with materials: M, every polygon's material index (−1 for none), the M names
   and the material library name (8.1.7).
"""
from __future__ import annotations

import hashlib

import numpy as np

from famc.bitstream.surface import Surface


def _ints(values: object) -> bytes:
    return np.ascontiguousarray(values, dtype="<i4").tobytes()


def _text(value: str | None) -> bytes:
    return (value or "").encode("utf-8") + b"\0"


def output_md5(frames: np.ndarray, surface: Surface | None) -> str:
    """Hex MD5 of the decoded positions and, for an Asset-profile stream, its surface."""
    md5 = hashlib.md5(np.ascontiguousarray(frames, dtype="<f4").tobytes())
    if surface is not None:
        p = surface.polygons
        md5.update(_ints([p.count]) + _ints(p.offsets) + _ints(p.corners))
        if surface.texcoords is not None:
            md5.update(_ints([surface.texcoords.shape[0]]) + _ints(surface.corner_texcoords))
            md5.update(np.ascontiguousarray(surface.texcoords, dtype="<f4").tobytes())
        if surface.face_materials is not None:
            md5.update(_ints([len(surface.materials)]) + _ints(surface.face_materials))
            md5.update(b"".join(_text(n) for n in surface.materials) + _text(surface.mtllib))
    return md5.hexdigest()


__all__ = ["output_md5"]
