"""Wavefront OBJ writers: one mesh, or one file per frame of an animation.

Positions are written with enough digits to read back bit-exactly:
``%.9g`` for float32 arrays (the decoder's output), ``%.17g`` for float64.
Faces are written 1-based, ``f i j k``.  Formatting is one ``%`` operation
per block of rows (C-level), not a Python loop per vertex.
"""
from __future__ import annotations

import os
import re

import numpy as np

from famc.bitstream.fileio import OutputError, atomic_write
from famc.decoder.formats.pc2 import check_frames

__all__ = ["write_obj", "write_obj_sequence", "sequence_files", "is_pattern", "FIRST_FRAME_NUMBER"]

#: Number of the first file of a written sequence (as in ``data/``: "frame 1").
FIRST_FRAME_NUMBER = 1

_CONVERSION = re.compile(r"%0?\d*d")
_ROWS_PER_BLOCK = 1 << 16


def is_pattern(name: str) -> bool:
    """True when ``name`` holds a printf integer conversion such as ``%04d`` (``%%`` is literal)."""
    return bool(_CONVERSION.search(name.replace("%%", "")))


def _rows(prefix: str, fmt: str, values: list, width: int) -> bytes:
    """``prefix`` rows of ``width`` values formatted with ``fmt``, block by block."""
    row = prefix + (" " + fmt) * width + "\n"
    step = _ROWS_PER_BLOCK * width
    return b"".join(((row * (min(step, len(values) - s) // width)) % tuple(values[s:s + step]))
                    .encode("ascii") for s in range(0, len(values), step))


def _vertex_lines(vertices: np.ndarray) -> bytes:
    fmt = "%.9g" if vertices.dtype == np.float32 else "%.17g"
    return _rows("v", fmt, vertices.astype(np.float64).ravel().tolist(), 3)


def _face_lines(faces: object, n_vertices: int, what: str) -> bytes:
    """Validated 0-based (T, 3) faces -> 1-based ``f`` lines."""
    f = np.asarray(faces)
    if f.dtype.kind not in "iu" or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise OutputError(f"{what}: faces must be a non-empty integer (T, 3) array, "
                          f"got {f.dtype} {f.shape}")
    if f.min() < 0 or f.max() >= n_vertices:
        raise OutputError(f"{what}: face indices span {f.min()}..{f.max()}, the mesh has "
                          f"{n_vertices} vertices (0-based indices expected)")
    return _rows("f", "%d", (f.astype(np.int64) + 1).ravel().tolist(), 3)


def _header(n_vertices: int, n_faces: int, note: str = "") -> bytes:
    return f"# famc: {n_vertices} vertices, {n_faces} faces{note}\n".encode("ascii")


def write_obj(path: str | os.PathLike, vertices: object, faces: object) -> None:
    """Write one mesh as OBJ, atomically: ``vertices`` (V, 3), ``faces`` (T, 3) 0-based."""
    what = os.fspath(path)
    v = check_frames(np.asarray(vertices)[None], what)[0]
    body = _face_lines(faces, len(v), what)
    with atomic_write(path, "wb") as out:
        out.write(_header(len(v), body.count(b"\n")))
        out.write(_vertex_lines(v))
        out.write(body)


def _sequence_pattern(target: str, n_frames: int) -> str:
    """The printf pattern for ``target``: itself, or ``frame_%0Nd.obj`` inside a directory."""
    if is_pattern(target):
        pieces = re.split(r"(%%|%0?\d*d)", os.path.basename(target))
        if sum(bool(_CONVERSION.fullmatch(p)) for p in pieces) != 1 or any(
                "%" in p for p in pieces if not re.fullmatch(r"%%|%0?\d*d", p)):
            raise OutputError(f"sequence pattern {target!r}: the file name needs exactly one "
                              "integer conversion such as %04d (write %% for a literal percent)")
        if is_pattern(os.path.dirname(target)):
            raise OutputError(f"sequence pattern {target!r}: the frame number must be in the "
                              "file name, not in a directory name")
        return target
    digits = max(4, len(str(FIRST_FRAME_NUMBER + n_frames - 1)))
    return os.path.join(target, f"frame_%0{digits}d.obj")


def sequence_files(target: str | os.PathLike, n_frames: int) -> list[str]:
    """The files of an ``n_frames`` sequence written to ``target`` (pattern or directory)."""
    pattern = _sequence_pattern(os.fspath(target), n_frames)
    return [pattern % (FIRST_FRAME_NUMBER + t) for t in range(n_frames)]


def write_obj_sequence(target: str | os.PathLike, frames: object, faces: object) -> list[str]:
    """Write one OBJ per frame; return the paths, in frame order.

    ``target`` is a printf pattern (``'out/%04d.obj'``) or a directory (files
    ``frame_0001.obj``, ...; at least 4 digits, more when F needs them).
    Frames are numbered from :data:`FIRST_FRAME_NUMBER` (1).  Missing
    directories are created.  Each file is written atomically; the set is
    not (an interruption leaves the frames written so far), and files of an
    earlier, longer sequence in the same place are left as they are.
    """
    name = os.fspath(target)
    a = check_frames(frames, name)
    paths = sequence_files(name, a.shape[0])
    body = _face_lines(faces, a.shape[1], name)
    n_faces = body.count(b"\n")
    directory = os.path.dirname(paths[0])
    if directory:
        os.makedirs(directory, exist_ok=True)
    for t, path in enumerate(paths):
        with atomic_write(path, "wb") as out:
            out.write(_header(a.shape[1], n_faces, f", frame {t + 1} of {a.shape[0]}"))
            out.write(_vertex_lines(a[t]))
            out.write(body)
    return paths
