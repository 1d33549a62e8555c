"""Wavefront OBJ reader: positions, polygons, texture coordinates and materials, in file order.

Statements read: ``v x y z [w]`` (extra values, e.g. vertex colours, ignored),
``f`` with 3 or more corners (triangles, quads, n-gons), ``vt u v [w]`` (``w``
ignored), ``usemtl name`` and ``mtllib file``.  Ignored: ``vn`` and the
normal index of a corner (famc does not carry normals: every viewer
recomputes them from the animated positions), ``o``, ``g``, ``s``, ``l``,
``p``, comments and blank lines.  The vertex order of the file is the
animation's vertex order: the reader never reorders, merges or drops
vertices.

Corners may be ``v``, ``v/vt``, ``v/vt/vn`` or ``v//vn``; indices are 1-based
and a negative index counts back from the last vertex (texture coordinate)
defined *before* the face, as the OBJ format specifies.  Either every corner
of the file has a ``vt`` index or none has.  A polygon may repeat a vertex
(as a triangle soup may today: ``f 1 1 2`` is kept as written).

What the file says beyond triangles is a :class:`~famc.bitstream.surface.Surface`:

* ``polygons``: every ``f`` as written (same corners, same first corner);
* ``texcoords``: the ``vt`` the corners use, each once, in the order of their
  first use (unreferenced ``vt`` lines are dropped), float32 (u, v);
  ``corner_texcoords`` indexes it per corner, so every corner gets its UV back;
* ``materials``: the ``usemtl`` names in the order of their first use by a
  face, ``face_materials`` an index per polygon; faces before any ``usemtl``,
  or after a bare ``usemtl`` line, have none (-1);
* ``mtllib``: the library names (the file is not opened), or ``None``.

A file of triangles without ``vt`` indices or ``usemtl`` has no surface
(``None``): the mesh is its triangles.  ``faces`` are always the triangles of
the polygons' fans (8.1.4, :meth:`~famc.bitstream.surface.Polygons.fans`).

Parsing is vectorised: one classification of all lines, ``bytes.split`` and
``float`` for the coordinates, numpy for the face corners
(:mod:`famc.encoder.formats.obj_faces`) and the index arithmetic.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.encoder.errors import InputError
from famc.encoder.formats.files import read_input
from famc.encoder.formats.obj_faces import line_problem, parse_corners, resolve, show

__all__ = ["ObjMesh", "read_obj", "read_obj_mesh"]

_HEAD = 7                       # bytes of a line its statement keyword is recognised from
_KEYWORDS = (b"v", b"vt", b"f", b"usemtl", b"mtllib")
# The whitespace that bytes.split() separates tokens at, line breaks aside: a keyword followed
# by any of it, or ending the line, is a statement (else "v\f0 0 0" would be dropped silently).
_BLANKS = np.array([32, 9, 11, 12], dtype=np.uint8)


@dataclass
class ObjMesh:
    """One OBJ file: ``vertices`` (V, 3) float64, ``faces`` (T, 3) int64 fan triangles, ``surface``."""
    vertices: np.ndarray
    faces: np.ndarray
    surface: Surface | None


def _statements(lines: list[bytes]) -> dict[bytes, np.ndarray]:
    """Line indices of each keyword's statements, from the first bytes of every line at once."""
    heads = np.array(lines, dtype=f"S{_HEAD}").view(np.uint8).reshape(len(lines), _HEAD)
    out = {}
    for kw in _KEYWORDS:
        n = len(kw)
        match = np.all(heads[:, :n] == np.frombuffer(kw, np.uint8), axis=1)
        after = heads[:, n]
        rows = np.flatnonzero(match & (np.isin(after, _BLANKS) | (after == 0)))
        # A 0 byte is either the padding of a line that ends there (a bare keyword, kept so that
        # it is reported) or a NUL in the line (not a statement).
        out[kw] = np.array([i for i in rows.tolist() if heads[i, n] or len(lines[i]) == n],
                           dtype=np.int64) if (after[rows] == 0).any() else rows
    return out


def _bad_number(path: str, idx: np.ndarray, parts: list[list[bytes]], width: int, what: str) -> InputError:
    """The error for the first coordinate that is not a plain number."""
    for i, p in zip(idx.tolist(), parts):
        for token in p[1:1 + width]:
            try:
                float(token)
            except ValueError:
                return InputError(f"{path}:{i + 1}: {what} {show(token)} is not a number")
            if b"_" in token:   # Python's float() reads "1_0" as 10; no OBJ reader does.
                return InputError(f"{path}:{i + 1}: {what} {show(token)} is not a number "
                                  "(no '_' separators in OBJ numbers)")
    return InputError(f"{path}: {what}s could not be parsed")


def _numbers(path: str, lines: list[bytes], idx: np.ndarray, width: int, statement: str,
             needs: str, what: str) -> np.ndarray:
    """The first ``width`` numbers of each statement -> (n, width) float64; extra values ignored."""
    parts = [lines[i].split() for i in idx.tolist()]
    for i, p in zip(idx.tolist(), parts):
        if len(p) <= width:
            raise InputError(f"{path}:{i + 1}: {statement} statement has {len(p) - 1} "
                             f"coordinate(s), needs {needs}: {show(lines[i], 80)}")
    tokens = [t for p in parts for t in p[1:1 + width]]
    try:
        values = list(map(float, tokens))
    except ValueError:
        raise _bad_number(path, idx, parts, width, what) from None
    if b"_" in b"".join(tokens):
        raise _bad_number(path, idx, parts, width, what)
    return np.array(values, dtype=np.float64).reshape(-1, width)


def _texcoords(path: str, lines: list[bytes], idx: np.ndarray) -> np.ndarray:
    """``vt u v [w]`` -> (N, 2) float32; NaN, infinities and values beyond binary32 refused."""
    uv = _numbers(path, lines, idx, 2, "texture coordinate", "u v", "texture coordinate")
    with np.errstate(over="ignore", invalid="ignore"):
        uv32 = uv.astype(np.float32)
    bad = ~np.isfinite(uv32).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise InputError(f"{path}:{idx[k] + 1}: texture coordinate {uv[k].tolist()} is not a finite "
                         "binary32 number pair")
    return uv32


def _face_error(path: str, lines: list[bytes], f_idx: np.ndarray, k: int, before: tuple, counts: tuple,
                mode: tuple[bool, int] | None) -> InputError:
    """The error for face line ``k`` (the first one the bulk parse flagged)."""
    line = int(f_idx[k])
    problem = line_problem(lines[line], int(before[0][k]), counts[0], int(before[1][k]), counts[1], mode)
    return InputError(f"{path}:{line + 1}: {problem or 'face could not be parsed'}")


def first_use(ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Renumber ``ids`` (>= 0) in order of first appearance: ``(new ids, old id of each new one)``."""
    used, first = np.unique(ids, return_index=True)
    order = used[np.argsort(first, kind="stable")]
    rank = np.empty(int(used.max()) + 1 if used.size else 0, dtype=np.int64)
    rank[order] = np.arange(order.size)
    return rank[ids], order


def _names(path: str, lines: list[bytes], idx: np.ndarray, keyword: str) -> list[str]:
    """The rest of each ``keyword`` line, stripped, as UTF-8 text."""
    out = []
    for i in idx.tolist():
        raw = lines[i][len(keyword):].strip()
        try:
            out.append(raw.decode("utf-8"))
        except UnicodeDecodeError:
            raise InputError(f"{path}:{i + 1}: the {keyword} name {show(raw)} is not UTF-8 text") from None
    return out


def _materials(path: str, lines: list[bytes], stmts: dict, f_idx: np.ndarray
               ) -> tuple[list[str], np.ndarray | None]:
    """``usemtl`` names in first-use order and each face's index into them (-1: none)."""
    u_idx = stmts[b"usemtl"]
    if not u_idx.size:
        return [], None
    names = _names(path, lines, u_idx, "usemtl")
    known: dict[str, int] = {}
    stmt_id = np.array([known.setdefault(n, len(known)) if n else -1 for n in names], dtype=np.int64)
    last = np.searchsorted(u_idx, f_idx) - 1            # the usemtl in force at each face
    raw = np.where(last >= 0, stmt_id[np.maximum(last, 0)], -1)
    used = raw >= 0
    if not used.any():
        return [], None
    face_materials = np.full(raw.shape, -1, dtype=np.int64)
    face_materials[used], order = first_use(raw[used])
    by_id = list(known)
    return [by_id[i] for i in order.tolist()], face_materials


def _mtllib(path: str, lines: list[bytes], idx: np.ndarray) -> str | None:
    """The ``mtllib`` names, each once, in file order, space-separated (as one ``mtllib`` line)."""
    seen: dict[str, None] = {}
    for text in _names(path, lines, idx, "mtllib"):
        for name in text.split():
            seen.setdefault(name, None)
    return " ".join(seen) or None


def _surface(path: str, lines: list[bytes], stmts: dict, degrees: np.ndarray, corner_vertex: np.ndarray,
             texcoords: tuple[np.ndarray, np.ndarray] | None) -> Surface | None:
    """The :class:`Surface` of the parsed faces, or ``None`` for plain triangles.

    ``texcoords`` is (the file's vt list, the 0-based vt index of each corner).
    """
    f_idx = stmts[b"f"]
    offsets = np.zeros(len(degrees) + 1, dtype=np.int64)
    np.cumsum(degrees, out=offsets[1:])
    polygons = Polygons(offsets, corner_vertex)
    materials, face_materials = _materials(path, lines, stmts, f_idx)
    if texcoords is None and face_materials is None and polygons.is_triangles():
        return None
    uv = corner_uv = None
    if texcoords is not None:
        values, per_corner = texcoords
        corner_uv, order = first_use(per_corner)
        uv = values[order]
    return Surface(polygons, uv, corner_uv, materials, face_materials, _mtllib(path, lines, stmts[b"mtllib"]))


def _faces(path: str, lines: list[bytes], stmts: dict, n_vertices: int
           ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """Parse and check every ``f`` line -> (corners per face, 0-based vertex of each corner,
    (the vt list, 0-based vt index of each corner) or ``None`` when no corner has one)."""
    v_idx, vt_idx, f_idx = stmts[b"v"], stmts[b"vt"], stmts[b"f"]
    c = parse_corners(lines, f_idx.tolist())
    before = (np.searchsorted(v_idx, f_idx), np.searchsorted(vt_idx, f_idx))
    vertex, bad = resolve(c.vertex, before[0][c.line], n_vertices)
    mode = (bool(c.has_texcoord[0]), int(f_idx[c.line[0]]) + 1) if c.line.size else None
    with_uv = mode is not None and mode[0]
    counts = (n_vertices, len(vt_idx))
    texcoord, bad_uv = resolve(c.texcoord, before[1][c.line], counts[1])
    bad |= c.bad | (c.has_texcoord != with_uv) | (bad_uv & c.has_texcoord)
    bad_line = c.degrees < 3
    bad_line[c.line[bad]] = True
    if bad_line.any():
        raise _face_error(path, lines, f_idx, int(np.argmax(bad_line)), before, counts, mode)
    uv = (_texcoords(path, lines, vt_idx), texcoord) if with_uv else None
    return c.degrees, vertex, uv


def read_obj_mesh(path: str | os.PathLike) -> ObjMesh:
    """Read an OBJ file: vertices, fan triangles and the surface (see the module docstring).

    Raises :class:`InputError` naming the file and line for an empty file, a
    file without vertices or faces, a face with fewer than 3 corners, a
    malformed number, an out-of-range vertex or ``vt`` index, corners with and
    without ``vt`` in one file, a name that is not UTF-8; naming the file and
    the reason when it cannot be opened or read.  Accepts LF, CRLF and CR line ends.
    """
    name, data = read_input(path, "an .obj file")
    if not data.strip():
        raise InputError(f"{name}: the file is empty")
    lines = _lines(data)
    stmts = _statements(lines)
    if not stmts[b"v"].size:
        raise InputError(f"{name}: no vertices ('v x y z' lines) found; is this an OBJ file?")
    if not stmts[b"f"].size:
        raise InputError(f"{name}: no faces ('f i j k' lines) found; famc needs the mesh connectivity")
    vertices = _numbers(name, lines, stmts[b"v"], 3, "vertex", "x y z", "vertex coordinate")
    degrees, corner_vertex, uv = _faces(name, lines, stmts, len(vertices))
    surface = _surface(name, lines, stmts, degrees, corner_vertex, uv)
    faces = corner_vertex.reshape(-1, 3) if surface is None else surface.polygons.fans()[0]
    return ObjMesh(vertices, faces, surface)


def _lines(data: bytes) -> list[bytes]:
    """The file's lines without their leading whitespace.

    ``bytes.splitlines`` splits at LF, CR and CRLF only, so a line has leading
    whitespace exactly when a space, tab, VT or FF starts the file or follows
    a line end; most files have none, and stripping 10⁶ lines one by one costs
    about a second.
    """
    lines = data.splitlines()
    if _INDENTED.search(data) is None:
        return lines
    return [line.lstrip() for line in lines]


_INDENTED = re.compile(rb"(?:\A|[\r\n])[ \t\x0b\x0c]")


def read_obj(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (V, 3) float64, faces (T, 3) int64)`` of :func:`read_obj_mesh` (polygons as fans)."""
    mesh = read_obj_mesh(path)
    return mesh.vertices, mesh.faces
