"""OBJ sequences: one ``.obj`` file per frame, all with the same polygons, UVs and materials.

A sequence is named either by a printf pattern with one integer conversion
(``'frames/%04d.obj'``, ``'out/frame_%d.obj'``), numbered from the first
index that exists and running without gaps, or by a directory whose
``.obj`` files are taken in natural order (``frame2`` before ``frame10``).
"""
from __future__ import annotations

import os
import re

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.encoder.errors import InputError
from famc.encoder.formats.files import input_name, list_directory
from famc.encoder.formats.obj import ObjMesh, read_obj_mesh

__all__ = ["is_pattern", "sequence_files", "read_sequence", "read_obj_sequence", "natural_key"]

# One printf integer conversion: %d, %4d, %04d (``%%`` is a literal percent).
_CONVERSION = re.compile(r"%(0?\d*)d")
# A pattern split into literal text, ``%%`` and conversions (kept by the capture group).
_PIECES = re.compile(r"(%%|%0?\d*d)")
# Widest field a pattern may ask for: a frame number has at most 19 digits, and "%0999999999d"
# would render a gigabyte-long name for every file of the folder.
MAX_WIDTH = 64


def is_pattern(source: str | os.PathLike) -> bool:
    """True when ``source`` holds a printf integer conversion such as ``%04d``."""
    return bool(_CONVERSION.search(os.fspath(source).replace("%%", "")))


def natural_key(name: str) -> tuple:
    """Sort key putting ``frame2`` before ``frame10``: digit runs compare as numbers.

    Case is ignored first and only breaks ties, so ``b2 < B3 < b10``.
    """
    runs = [(0, int(run), "") if run.isdigit() else (1, 0, run.lower())
            for run in re.split(r"(\d+)", name) if run]
    return runs, name


def _pattern_files(pattern: str) -> list[str]:
    """Files of a printf pattern, from its lowest existing index to the first gap."""
    directory, base = os.path.split(pattern)
    if is_pattern(directory):
        raise InputError(f"sequence pattern {pattern!r}: the frame number must be in the file "
                         "name, not in a directory name")
    pieces = _PIECES.split(base)
    if sum(bool(_CONVERSION.fullmatch(p)) for p in pieces) != 1 or any(
            "%" in p for p in pieces if not _PIECES.fullmatch(p)):
        raise InputError(f"sequence pattern {pattern!r}: the file name needs exactly one integer "
                         "conversion such as %d or %04d (write %% for a literal percent sign)")
    width = next(int(m.group(1) or 0) for p in pieces if (m := _CONVERSION.fullmatch(p)))
    if width > MAX_WIDTH:
        raise InputError(f"sequence pattern {pattern!r}: field width {width} is too large "
                         f"(at most {MAX_WIDTH})")
    folder = directory or "."
    if not os.path.isdir(folder):
        if os.path.lexists(folder):
            list_directory(folder)      # raises with the reason: a symlink loop, not a directory...
        raise InputError(f"sequence pattern {pattern!r}: directory {folder!r} does not exist")
    # Candidate numbers from the listing; keep only exact renderings of the pattern.
    regex = re.compile("".join(r" *(\d+)" if _CONVERSION.fullmatch(p) else
                               re.escape("%" if p == "%%" else p) for p in pieces))
    numbers = sorted({int(m.group(1)) for entry in list_directory(folder)
                      if (m := regex.fullmatch(entry)) and base % int(m.group(1)) == entry})
    if not numbers:
        raise InputError(f"sequence pattern {pattern!r}: no file matches in {folder!r}")
    first = numbers[0]
    count = next(k for k, n in enumerate(numbers + [None]) if n != first + k)
    if count < len(numbers):
        missing = os.path.join(directory, base % (first + count))
        raise InputError(f"sequence pattern {pattern!r}: frames {first}..{first + count - 1} exist "
                         f"but {missing!r} is missing while later frames "
                         f"({numbers[count]}..{numbers[-1]}) exist; fill or renumber the gap")
    return [os.path.join(directory, base % n) for n in numbers]


def _directory_files(directory: str) -> list[str]:
    """The ``.obj`` entries of a directory in natural order, sub-directories aside.

    A FIFO, a device or a dangling link named ``*.obj`` is kept, so that reading
    it fails with its name: skipping it would silently drop a frame.
    """
    names = [e for e in list_directory(directory)
             if e.lower().endswith(".obj") and not os.path.isdir(os.path.join(directory, e))]
    if not names:
        raise InputError(f"directory {directory!r} holds no .obj files")
    return [os.path.join(directory, e) for e in sorted(names, key=natural_key)]


def sequence_files(source: str | os.PathLike) -> list[str]:
    """The frame files of a sequence given as a printf pattern or a directory, in frame order."""
    name = input_name(source)
    if is_pattern(name):
        return _pattern_files(name)
    if os.path.isdir(name):
        return _directory_files(name)
    raise InputError(f"{name!r} is neither a printf pattern (e.g. 'frames/%04d.obj') nor a "
                     "directory of .obj files")


def _polygon_difference(p: Polygons, q: Polygons) -> str | None:
    """How polygons ``q`` differ from the first frame's ``p`` (1-based, as in the files), or ``None``."""
    if p.count != q.count:
        return f"{q.count} faces, frame 1 has {p.count}"
    if np.array_equal(p.offsets, q.offsets) and np.array_equal(p.corners, q.corners):
        return None
    d = np.flatnonzero(p.degrees != q.degrees)
    k = int(d[0]) if d.size else p.count
    n = int(p.offsets[k])                       # corners before polygon k line up
    c = np.flatnonzero(p.corners[:n] != q.corners[:n])
    if c.size:
        k = int(np.searchsorted(p.offsets, c[0], side="right") - 1)
    first, this = (np.asarray(x.corners[x.offsets[k]:x.offsets[k + 1]]) + 1 for x in (p, q))
    return f"face {k + 1} is {this.tolist()}, in frame 1 it is {first.tolist()}"


def _corner_uv(s: Surface) -> np.ndarray:
    return s.texcoords[s.corner_texcoords].view(np.uint32)     # bits: -0.0 differs from 0.0


def _face_names(s: Surface | None, count: int) -> np.ndarray:
    """(P,) each face's material name, "" for none (no usemtl name is empty)."""
    if s is None or not s.has_materials:
        return np.full(count, "", dtype=object)
    return np.array([""] + s.materials, dtype=object)[s.face_materials + 1]


def _polygons(mesh: ObjMesh) -> Polygons:
    return mesh.surface.polygons if mesh.surface is not None else Polygons.from_triangles(mesh.faces)


def _attribute_difference(s: Surface | None, t: Surface | None, count: int) -> str | None:
    """How the texture coordinates or materials of ``t`` differ from frame 1's ``s``, or ``None``.

    Compared per corner (UV) and per face (material name), not as indexed
    lists: frames that write the same values in another ``vt`` order agree.
    ``mtllib`` is a reference, not part of the mesh; frame 1's is kept.
    """
    uv = [x is not None and x.has_texcoords for x in (s, t)]
    if uv[0] != uv[1]:
        return "texture coordinates " + ("missing, frame 1 has them" if uv[0] else "present, frame 1 has none")
    if uv[0]:
        bad = np.flatnonzero((_corner_uv(s) != _corner_uv(t)).any(axis=1))
        if bad.size:
            face = int(np.searchsorted(s.polygons.offsets, bad[0], side="right"))
            return f"the texture coordinates of face {face} differ"
    first, this = (_face_names(x, count) for x in (s, t))
    bad = np.flatnonzero(first != this)
    if bad.size:
        k = int(bad[0])
        return f"face {k + 1} has material {this[k] or '(none)'!r}, in frame 1 {first[k] or '(none)'!r}"
    return None


def read_sequence(source: str | os.PathLike) -> tuple[np.ndarray, ObjMesh, list[str]]:
    """Read an OBJ sequence: ``(frames (F, V, 3) float64, frame 1's mesh, files)``.

    Every frame must have the first frame's vertex count, exactly its faces
    (polygons, corner by corner), the same texture coordinate per corner and
    the same material per face; the error names the first file that differs
    and how.  Frames are stacked once all are read: memory follows what the
    files hold, not (number of files) x (vertices of the first file), which a
    folder of many small files behind one big first frame would make enormous.
    """
    files = sequence_files(source)
    mesh = read_obj_mesh(files[0])
    polygons = _polygons(mesh)
    frames = [mesh.vertices]
    for t, path in enumerate(files[1:], start=1):
        m = read_obj_mesh(path)
        if len(m.vertices) != len(mesh.vertices):
            raise InputError(f"{path}: frame {t + 1} of the sequence has {len(m.vertices)} vertices, "
                             f"frame 1 ({files[0]}) has {len(mesh.vertices)}; every frame needs the "
                             "same vertices in the same order")
        detail = _polygon_difference(polygons, _polygons(m))
        if detail:
            raise InputError(f"{path}: frame {t + 1} of the sequence has different connectivity "
                             f"from frame 1 ({files[0]}): {detail}; famc needs one fixed mesh")
        detail = _attribute_difference(mesh.surface, m.surface, polygons.count)
        if detail:
            raise InputError(f"{path}: frame {t + 1} of the sequence differs from frame 1 ({files[0]}): "
                             f"{detail}; famc codes the texture coordinates and materials once")
        frames.append(m.vertices)
    return np.stack(frames), mesh, files


def read_obj_sequence(source: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """``(frames (F, V, 3) float64, faces (T, 3) int64, files)`` of :func:`read_sequence`."""
    frames, mesh, files = read_sequence(source)
    return frames, mesh.faces, files
