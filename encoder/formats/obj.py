"""Wavefront OBJ reader: vertex positions and triangle connectivity, in file order.

Only ``v`` and ``f`` statements matter to famc; every other statement
(``vn``, ``vt``, ``o``, ``g``, ``s``, ``usemtl``, ``mtllib``, ``l``, comments,
blank lines) is ignored.  The vertex order of the file is the animation's
vertex order, so the reader never reorders, merges or drops vertices.

Face tokens may be ``i``, ``i/t``, ``i//n`` or ``i/t/n``; only ``i`` is kept.
Indices are 1-based; a negative index counts back from the last vertex
defined *before* the face (``-1`` is the latest one), as the OBJ format
specifies.  Only triangles are accepted: famc codes triangle meshes.

Parsing is per statement with the C-level ``bytes.split``/``int``/``float``
and numpy arrays for the index arithmetic, about 35 ms for the 25 000
statements of horse-gallop.
"""
from __future__ import annotations

import os
import re

import numpy as np

from famc.encoder.errors import InputError
from famc.encoder.formats.files import read_input

__all__ = ["read_obj"]

_TRIANGULATE = "triangulate the mesh before encoding (e.g. Blender: Triangulate Faces, Ctrl+T)"


# The whitespace that bytes.split() separates tokens at, line breaks aside: a keyword
# followed by any of it is a statement (else "v\f0 0 0" would be dropped silently).
_BLANKS = (b" ", b"\t", b"\v", b"\f", b"")
_INTEGER = re.compile(rb"[+-]?[0-9]+")


def _show(token: bytes, limit: int = 40) -> str:
    """A token for a message: decoded, quoted, and cut short (a hostile line can be megabytes)."""
    text = token[:limit].decode(errors="replace")
    return repr(text + ("..." if len(token) > limit else ""))


def _statement_lines(lines: list[bytes], keyword: bytes) -> list[int]:
    """Indices of the lines whose first token is ``keyword`` (``v`` or ``f``)."""
    n = len(keyword)
    # A bare "v" or "f" is kept so that it is reported rather than silently skipped.
    return [i for i, line in enumerate(lines)
            if line[:n] == keyword and line[n:n + 1] in _BLANKS]


def _bad_coordinate(path: str, idx: list[int], parts: list[list[bytes]]) -> InputError:
    """The error for the first vertex coordinate that is not a plain number."""
    for i, p in zip(idx, parts):
        for token in p[1:4]:
            try:
                float(token)
            except ValueError:
                return InputError(f"{path}:{i + 1}: vertex coordinate {_show(token)} is not a "
                                  "number")
            if b"_" in token:   # Python's float() reads "1_0" as 10; no OBJ reader does.
                return InputError(f"{path}:{i + 1}: vertex coordinate {_show(token)} is not a "
                                  "number (no '_' separators in OBJ numbers)")
    return InputError(f"{path}: vertex coordinates could not be parsed")


def _parse_vertices(path: str, lines: list[bytes], idx: list[int]) -> np.ndarray:
    """``v x y z [w]`` (or ``v x y z r g b``) statements -> (V, 3) float64; extra values ignored."""
    parts = [lines[i].split() for i in idx]
    for i, p in zip(idx, parts):
        if len(p) < 4:
            raise InputError(f"{path}:{i + 1}: vertex statement has {len(p) - 1} coordinate(s), "
                             f"needs x y z: {_show(lines[i], 80)}")
    tokens = [t for p in parts for t in p[1:4]]
    try:
        values = list(map(float, tokens))
    except ValueError:
        raise _bad_coordinate(path, idx, parts) from None
    if b"_" in b"".join(tokens):
        raise _bad_coordinate(path, idx, parts)
    return np.array(values, dtype=np.float64).reshape(-1, 3)


def _bad_index_token(path: str, idx: list[int], tokens: list[bytes], n_vertices: int) -> InputError:
    """The error for the first face token whose vertex index is not an integer or does not fit int64."""
    for k, token in enumerate(tokens):
        index = token.split(b"/", 1)[0]
        where = f"{path}:{idx[k // 3] + 1}"
        if not _INTEGER.fullmatch(index):   # also refuses int()'s "1_0" and " 1"
            return InputError(f"{where}: face vertex index {_show(token)} is not an integer")
        digits = index.lstrip(b"+-").lstrip(b"0")   # int() refuses over 4300 digits: not parsed
        if len(digits) > 19 or int(digits or b"0") >= 2**62:
            return InputError(f"{where}: face vertex index {_show(index)} is out of range: the "
                              f"file has {n_vertices} vertices")
    return InputError(f"{path}: face indices could not be parsed")


def _parse_faces(path: str, lines: list[bytes], idx: list[int],
                 vertices_before: np.ndarray, n_vertices: int) -> np.ndarray:
    """``f`` statements -> (T, 3) int64, 0-based, negatives resolved, range-checked."""
    parts = [lines[i].split() for i in idx]
    for i, p in zip(idx, parts):
        if len(p) != 4:
            corners = len(p) - 1
            what = (f"a polygon with {corners} vertices; famc accepts triangles only: {_TRIANGULATE}"
                    if corners > 3 else f"only {corners} vertex index(es); a face needs 3")
            raise InputError(f"{path}:{i + 1}: face is {what}")
    tokens = [t for p in parts for t in p[1:]]
    indices = [t.split(b"/", 1)[0] for t in tokens] if any(b"/" in t for t in tokens) else tokens
    if b"_" in b"".join(indices):
        raise _bad_index_token(path, idx, tokens, n_vertices)
    try:
        raw = np.array(list(map(int, indices)), dtype=np.int64).reshape(-1, 3)
    except (ValueError, OverflowError):
        raise _bad_index_token(path, idx, tokens, n_vertices) from None
    faces = np.where(raw > 0, raw - 1, vertices_before[:, None] + raw)
    bad = (raw == 0) | (faces < 0) | (faces >= n_vertices)
    if bad.any():
        k = int(np.flatnonzero(bad.any(axis=1))[0])
        value = int(raw[k][bad[k]][0])
        why = ("0 is not a valid OBJ index (indices start at 1)" if value == 0 else
               f"only {int(vertices_before[k])} vertices are defined before this line" if value < 0 else
               f"the file has {n_vertices} vertices")
        raise InputError(f"{path}:{idx[k] + 1}: face vertex index {value} is out of range: {why}")
    return faces


def read_obj(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read an OBJ mesh: ``(vertices (V, 3) float64, faces (T, 3) int64)``, 0-based indices.

    Raises :class:`InputError` naming the file and line for an empty file,
    a file without vertices or faces, a non-triangle face, a malformed
    number or an out-of-range index, and naming the file and the reason
    when it cannot be opened or read.  Accepts LF, CRLF and CR line ends.
    """
    name, data = read_input(path, "an .obj file")
    if not data.strip():
        raise InputError(f"{name}: the file is empty")
    lines = [line.lstrip() for line in data.splitlines()]
    v_idx = _statement_lines(lines, b"v")
    f_idx = _statement_lines(lines, b"f")
    if not v_idx:
        raise InputError(f"{name}: no vertices ('v x y z' lines) found; is this an OBJ file?")
    if not f_idx:
        raise InputError(f"{name}: no faces ('f i j k' lines) found; famc needs the mesh connectivity")
    vertices = _parse_vertices(name, lines, v_idx)
    # Vertices defined before each face line: the base of its negative indices.
    before = np.searchsorted(np.asarray(v_idx), np.asarray(f_idx))
    faces = _parse_faces(name, lines, f_idx, before, len(vertices))
    return vertices, faces
