"""Wavefront OBJ writers: one mesh, or one file per frame of an animation.

Positions are written with enough digits to read back bit-exactly:
``%.9g`` for float32 arrays (the decoder's output), ``%.17g`` for float64.
Faces are written 1-based, ``f i j k``.  Formatting is one ``%`` operation
per block of rows (C-level), not a Python loop per vertex.

With a :class:`~famc.bitstream.surface.Surface` (the Asset profile's polygons,
texture coordinates and materials) the file is what the encoder read, in
the reader's terms (:mod:`famc.encoder.formats.obj`): ``mtllib`` first, then
the positions, ``vt u v`` for each texture coordinate (the shortest decimal
that reads back as the same float32), and the polygons as written, same
corners and first corner, ``f v/vt ...``, each run of faces of one material
after its ``usemtl name`` (a bare ``usemtl`` returns to no material, which
is how the reader reads it back).  No normals are written: viewers compute
them from the positions.
"""
from __future__ import annotations

import os
import re

import numpy as np

from famc.bitstream.fileio import OutputError, atomic_write
from famc.bitstream.surface import Surface
from famc.decoder.formats.pc2 import check_frames

__all__ = ["write_obj", "write_obj_sequence", "sequence_files", "is_pattern", "check_surface",
           "float32_text", "FIRST_FRAME_NUMBER"]

#: Number of the file of frame 0 in a written sequence (as in ``data/``: "frame 1"); frame
#: ``k`` (0-based, ``famc-decode --frames A:B`` keeps the original ``k``) is file ``k + 1``.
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


def _name_problem(name: object) -> str | None:
    """Why ``name`` cannot be a ``usemtl``/``mtllib`` name the reader gives back as it is, or ``None``."""
    if not isinstance(name, str) or not name:
        return "must be a non-empty str"
    if name != name.strip() or any(c in name for c in "\n\r"):
        return "must not start or end with white space or hold a line break"
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        return "is not UTF-8 encodable"
    return None


def _index_array(x: object, shape: tuple, lo: int, hi: int, what: str, name: str) -> np.ndarray:
    a = np.asarray(x)
    if a.dtype.kind not in "iu" or a.shape != shape:
        raise OutputError(f"{name}: {what} must be an integer array of shape {shape}, got {a.dtype} {a.shape}")
    if a.size and (a.min() < lo or a.max() > hi):
        raise OutputError(f"{name}: {what} span {a.min()}..{a.max()}, allowed {lo}..{hi}")
    return a.astype(np.int64, copy=False)


def check_surface(surface: Surface, n_vertices: int, what: str) -> None:
    """Refuse (:class:`OutputError`) a :class:`Surface` the writers cannot write faithfully.

    Polygons of 3+ corners over ``0..n_vertices-1``, finite (N, 2) float32
    texture coordinates with one index per corner, one material index per
    polygon in ``-1..len(materials)-1``, names that read back as written.
    """
    p = surface.polygons
    offsets = np.asarray(p.offsets)
    if offsets.ndim != 1 or offsets.size < 2 or offsets[0] != 0 or (np.diff(offsets) < 3).any():
        raise OutputError(f"{what}: polygon offsets must start at 0 and grow by 3 or more per polygon")
    C = int(offsets[-1])
    _index_array(p.corners, (C,), 0, n_vertices - 1, "polygon corners", what)
    if surface.texcoords is not None:
        uv = np.asarray(surface.texcoords)
        if uv.dtype != np.float32 or uv.ndim != 2 or uv.shape[1] != 2 or not np.isfinite(uv).all():
            raise OutputError(f"{what}: texture coordinates must be finite float32 (N, 2), got {uv.dtype} {uv.shape}")
        _index_array(surface.corner_texcoords, (C,), 0, len(uv) - 1, "corner texture coordinates", what)
    if surface.face_materials is not None:
        _index_array(surface.face_materials, (p.count,), -1, len(surface.materials) - 1, "face materials", what)
    for label, name in [("material name", m) for m in surface.materials] + (
            [("mtllib", surface.mtllib)] if surface.mtllib is not None else []):
        problem = _name_problem(name)
        if problem:
            raise OutputError(f"{what}: {label} {name!r} {problem}")


def check_triangulation(faces: object, surface: Surface, what: str) -> None:
    """Refuse (:class:`OutputError`) ``faces`` that are no triangulation of ``surface``'s polygons.

    The writers write the polygons, so the triangles only have to agree with
    them; checked cheaply by two necessary conditions: as many as the polygons'
    fans (sum of d - 2), and every polygon edge on a triangle.  Any
    triangulation passes, not only the fans: a stream
    with ``polygon_diagonals( )`` (8.1.4.2) decodes the polygons' own
    diagonals, which are not the fans' (``Animation.faces`` are those).
    """
    p = surface.polygons
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] != p.num_triangles or f.dtype.kind not in "iu":
        raise OutputError(f"{what}: the faces are not a triangulation of the surface's polygons "
                          f"(expected {p.num_triangles} triangles, got shape {f.shape})")
    offsets, corners = np.asarray(p.offsets, dtype=np.int64), np.asarray(p.corners, dtype=np.int64)
    following = np.arange(1, corners.size + 1)
    following[offsets[1:] - 1] = offsets[:-1]              # each polygon's last corner -> its first
    n = np.int64(max(int(corners.max(initial=0)), int(f.max(initial=0))) + 1)

    def keys(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a, b = a.astype(np.int64), b.astype(np.int64)
        return np.minimum(a, b) * n + np.maximum(a, b)
    edges = keys(corners, corners[following])
    face_edges = keys(f.reshape(-1), np.roll(f, -1, axis=1).reshape(-1))
    if not np.isin(edges, face_edges).all():
        raise OutputError(f"{what}: the faces are not a triangulation of the surface's polygons "
                          "(a polygon edge is on no triangle)")


def float32_text(values: np.ndarray) -> list[str]:
    """The shortest ``%.Ng`` text (N = 6..9) of each float32 that reads back as the same float32."""
    x = np.ascontiguousarray(values, dtype=np.float32).ravel()
    out = np.empty(x.size, dtype=object)
    todo = np.arange(x.size)
    for digits in (6, 7, 8):
        if not todo.size:
            break
        texts = np.array((f"%.{digits}g\n" * todo.size % tuple(x[todo].astype(np.float64).tolist())).split(),
                         dtype=object)
        same = np.array(texts, dtype=np.float64).astype(np.float32) == x[todo]
        out[todo[same]] = texts[same]
        todo = todo[~same]
    out[todo] = ["%.9g" % v for v in x[todo].astype(np.float64).tolist()]   # always exact
    return out.tolist()


def _polygon_lines(surface: Surface) -> bytes:
    """``vt``, ``usemtl`` and ``f`` lines of a surface (1-based ``v/vt`` corners)."""
    p = surface.polygons
    head = b""
    corners = np.asarray(p.corners, dtype=np.int64) + 1
    if surface.texcoords is not None:
        head += _rows("vt", "%s", float32_text(surface.texcoords), 2)
        corner = " %d/%d"
        values = np.stack([corners, np.asarray(surface.corner_texcoords, dtype=np.int64) + 1], axis=1)
    else:
        corner, values = " %d", corners[:, None]
    fm = (np.asarray(surface.face_materials, dtype=np.int64) if surface.face_materials is not None
          else np.full(p.count, -1, dtype=np.int64))
    # A usemtl line where the material changes (none needed before the first named one).
    switch = np.flatnonzero(np.diff(np.concatenate([[-1], fm])) != 0).tolist()
    usemtl = {k: "usemtl" + ("" if fm[k] < 0 else " " + surface.materials[fm[k]].replace("%", "%%")) + "\n"
              for k in switch}
    rows = {int(d): "f" + corner * int(d) + "\n" for d in np.unique(p.degrees).tolist()}
    degrees, offsets = p.degrees.tolist(), np.asarray(p.offsets)
    parts = [head]
    for s in range(0, p.count, _ROWS_PER_BLOCK):
        e = min(s + _ROWS_PER_BLOCK, p.count)
        template = "".join([usemtl.get(k, "") + rows[degrees[k]] for k in range(s, e)])
        block = values[offsets[s]:offsets[e]].ravel().tolist()
        parts.append((template % tuple(block)).encode("utf-8"))
    return b"".join(parts)


def _body(faces: object, surface: Surface | None, n_vertices: int, what: str) -> tuple[bytes, bytes, int]:
    """(lines before the positions, lines after them, face count) for ``faces`` or ``surface``."""
    if surface is None:
        body = _face_lines(faces, n_vertices, what)
        return b"", body, body.count(b"\n")
    check_surface(surface, n_vertices, what)
    if faces is not None:
        check_triangulation(faces, surface, what)
    mtllib = f"mtllib {surface.mtllib}\n".encode("utf-8") if surface.mtllib is not None else b""
    return mtllib, _polygon_lines(surface), surface.polygons.count


def _header(n_vertices: int, n_faces: int, note: str = "") -> bytes:
    return f"# famc: {n_vertices} vertices, {n_faces} faces{note}\n".encode("ascii")


def write_obj(path: str | os.PathLike, vertices: object, faces: object,
              surface: Surface | None = None) -> None:
    """Write one mesh as OBJ, atomically: ``vertices`` (V, 3), ``faces`` (T, 3) 0-based.

    With ``surface`` its polygons, texture coordinates and materials are
    written instead of ``faces`` (which may be ``None``, else must be a
    triangulation of the polygons: :func:`check_triangulation`).
    """
    what = os.fspath(path)
    v = check_frames(np.asarray(vertices)[None], what)[0]
    before, body, n_faces = _body(faces, surface, len(v), what)
    with atomic_write(path, "wb") as out:
        out.write(_header(len(v), n_faces))
        out.write(before)
        out.write(_vertex_lines(v))
        out.write(body)


def _first_number(first_frame: object, where: str) -> int:
    """The file number of 0-based frame ``first_frame``, else :class:`OutputError`."""
    if (isinstance(first_frame, bool) or not isinstance(first_frame, (int, np.integer))
            or first_frame < 0):
        raise OutputError(f"{where}: first_frame must be a frame number >= 0, got {first_frame!r}")
    return FIRST_FRAME_NUMBER + int(first_frame)


def _sequence_pattern(target: str, n_frames: int, first_frame: int = 0) -> str:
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
    digits = max(4, len(str(FIRST_FRAME_NUMBER + first_frame + n_frames - 1)))
    return os.path.join(target, f"frame_%0{digits}d.obj")


def sequence_files(target: str | os.PathLike, n_frames: int, first_frame: int = 0) -> list[str]:
    """The files of an ``n_frames`` sequence from frame ``first_frame`` written to ``target``.

    ``target`` is a pattern or a directory; frame ``k`` gets the number
    ``FIRST_FRAME_NUMBER + k``.
    """
    name = os.fspath(target)
    first = _first_number(first_frame, name)
    pattern = _sequence_pattern(name, n_frames, first - FIRST_FRAME_NUMBER)
    return [pattern % (first + t) for t in range(n_frames)]


def write_obj_sequence(target: str | os.PathLike, frames: object, faces: object,
                       surface: Surface | None = None, first_frame: int = 0) -> list[str]:
    """Write one OBJ per frame; return the paths, in frame order.

    ``surface`` as in :func:`write_obj`: every file gets the same polygons,
    texture coordinates and materials.

    ``target`` is a printf pattern (``'out/%04d.obj'``) or a directory (files
    ``frame_0001.obj``, ...; at least 4 digits, more when the numbers need
    them).  Row ``t`` of ``frames`` is frame ``first_frame + t``, numbered
    ``FIRST_FRAME_NUMBER + first_frame + t`` (:data:`FIRST_FRAME_NUMBER` = 1;
    ``famc-decode --frames 10:20`` writes files 11 to 20).  Missing
    directories are created.  Each file is written atomically; the set is
    not (an interruption leaves the frames written so far), and files of an
    earlier, longer sequence in the same place are left as they are.
    """
    name = os.fspath(target)
    a = check_frames(frames, name)
    paths = sequence_files(name, a.shape[0], first_frame)
    first = _first_number(first_frame, name)
    before, body, n_faces = _body(faces, surface, a.shape[1], name)
    directory = os.path.dirname(paths[0])
    if directory:
        os.makedirs(directory, exist_ok=True)
    for t, path in enumerate(paths):
        with atomic_write(path, "wb") as out:
            note = (f", frame {t + 1} of {a.shape[0]}" if first == FIRST_FRAME_NUMBER
                    else f", frame {first + t} ({t + 1} of the {a.shape[0]} written)")
            out.write(_header(a.shape[1], n_faces, note))
            out.write(before)
            out.write(_vertex_lines(a[t]))
            out.write(body)
    return paths
