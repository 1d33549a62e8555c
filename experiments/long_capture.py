"""Synthetic long captures on disk (OBJ + PC2) for the streaming benchmarks (issue 15, item 3).

    python experiments/long_capture.py NX NY F OUT_BASE     # writes OUT_BASE.obj and OUT_BASE.pc2

A sheet of NX × NY vertices bending under two travelling waves, written frame
block by frame block so that generating a 5000-frame capture never holds it
in memory.  Used by benchmarks/scale.py; files go under /tmp, never committed.
"""
from __future__ import annotations

import struct
import sys

import numpy as np


def sheet_frames(nx: int, ny: int, first: int, end: int, F: int) -> np.ndarray:
    """Frames ``first..end-1`` of the F-frame sheet, (n, V, 3) float32."""
    X, Y = np.meshgrid(np.linspace(0, 2, nx), np.linspace(0, 1, ny), indexing="ij")
    x, y = X.ravel(), Y.ravel()
    t = (np.arange(first, end)[:, None] / max(F - 1, 1)) * 2 * np.pi * max(1.0, F / 200)
    out = np.empty((end - first, x.size, 3), dtype=np.float32)
    w = 0.15 * np.sin(3.0 * x[None] - 2.0 * t) * (1 + 0.5 * y[None]) \
        + 0.05 * np.sin(5.0 * y[None] + 1.3 * t)
    w0 = 0.15 * np.sin(3.0 * x) * (1 + 0.5 * y) + 0.05 * np.sin(5.0 * y)
    out[..., 0] = x[None] + 0.02 * np.sin(t) * y[None]
    out[..., 1] = y[None]
    out[..., 2] = w - w0[None]
    return out


def sheet_faces(nx: int, ny: int) -> np.ndarray:
    """(T, 3) triangles of the grid, vertex index i * ny + j."""
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    a = (i * ny + j).ravel()
    b, c, d = a + ny, a + 1, a + ny + 1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([c, b, d], 1)])


def write_capture(nx: int, ny: int, F: int, base: str, block: int = 64) -> tuple[str, str]:
    """``base.obj`` (frame 1 + faces) and ``base.pc2`` (every frame); returns both names."""
    V = nx * ny
    with open(base + ".pc2", "wb") as f:
        f.write(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, V, 0.0, 1.0, F))
        for a in range(0, F, block):
            f.write(sheet_frames(nx, ny, a, min(F, a + block), F).astype("<f4").tobytes())
    first = sheet_frames(nx, ny, 0, 1, F)[0]
    with open(base + ".obj", "w") as f:
        f.write("".join(f"v {p[0]:.9g} {p[1]:.9g} {p[2]:.9g}\n" for p in first))
        f.write("".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in sheet_faces(nx, ny)))
    return base + ".obj", base + ".pc2"


if __name__ == "__main__":
    nx, ny, F = (int(a) for a in sys.argv[1:4])
    print(*write_capture(nx, ny, F, sys.argv[4]))
