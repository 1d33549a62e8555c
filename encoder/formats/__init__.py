"""Readers of input animations (OBJ, OBJ sequences, PC2, MDD) and their validation.

:func:`read_animation` is the encoder's single entry point for files; it
dispatches on the name:

* ``mesh.obj`` with ``cache='anim.pc2'`` or ``cache='anim.mdd'``: the OBJ
  gives the connectivity (its positions are not used, exporters often write
  a rest pose there), the cache gives every frame;
* a printf pattern (``'frames/%04d.obj'``) or a directory: an OBJ sequence;
* a lone ``.obj``: a one-frame animation.

:func:`validate_animation` checks in-memory arrays; the encoder's Python API
calls it on what users hand over, and :func:`read_animation` on what it read.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from famc.encoder.errors import InputError
from famc.encoder.formats.mdd import mdd_fps, read_mdd
from famc.encoder.formats.obj import read_obj
from famc.encoder.formats.pc2 import read_pc2
from famc.encoder.formats.sequence import is_pattern, read_obj_sequence

__all__ = ["Animation", "read_animation", "validate_animation",
           "read_obj", "read_pc2", "read_mdd", "read_obj_sequence"]

CACHE_EXTENSIONS = (".pc2", ".mdd")


@dataclass
class Animation:
    """An animated mesh: ``frames`` (F, V, 3) float64 over fixed ``faces`` (T, 3) int64 (0-based).

    ``source`` says where it came from (for messages and reports); ``fps``
    is the frame rate when the format records one (MDD), else ``None``.
    """

    frames: np.ndarray
    faces: np.ndarray
    source: str
    fps: float | None = None

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.frames.shape[1])


def _check_frames(frames: object, source: str) -> np.ndarray:
    """Shape and dtype of the positions -> C-contiguous float64 (F, V, 3)."""
    a = np.asarray(frames)
    if a.dtype.kind not in "fiu":
        raise InputError(f"{source}: vertex positions must be real numbers, got dtype {a.dtype}")
    if a.ndim != 3 or a.shape[2] != 3:
        hint = " (one frame? pass frames[None])" if a.ndim == 2 and a.shape[-1] == 3 else ""
        raise InputError(f"{source}: frames must have shape (F, V, 3), got {a.shape}{hint}")
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise InputError(f"{source}: the animation has {a.shape[0]} frames of {a.shape[1]} "
                         "vertices; it needs at least one of each")
    a = np.ascontiguousarray(a, dtype=np.float64)
    finite = np.isfinite(a).all(axis=2)
    if not finite.all():
        t, v = (int(i) for i in np.argwhere(~finite)[0])
        raise InputError(f"{source}: frame {t + 1} of {a.shape[0]}, vertex {v + 1} (1-based, as in "
                         f"OBJ files) has a non-finite position {a[t, v].tolist()}; "
                         f"{int((~finite).sum())} vertex position(s) are NaN or infinite in total")
    return a


def _check_faces(faces: object, n_vertices: int, source: str) -> np.ndarray:
    """Shape, dtype and index range of the triangles -> C-contiguous int64 (T, 3)."""
    f = np.asarray(faces)
    if f.dtype.kind not in "iu":
        raise InputError(f"{source}: faces must be integer vertex indices, got dtype {f.dtype}")
    if f.ndim != 2 or f.shape[1] != 3:
        n = f.shape[1] if f.ndim == 2 else None
        hint = " famc codes triangle meshes only; triangulate first." if n and n > 3 else ""
        raise InputError(f"{source}: faces must have shape (T, 3) (triangles), got {f.shape}.{hint}")
    if f.shape[0] == 0:
        raise InputError(f"{source}: the mesh has no faces; famc needs the connectivity")
    bad = (f < 0) | (f >= n_vertices)
    if bad.any():
        k = int(np.flatnonzero(bad.any(axis=1))[0])
        raise InputError(f"{source}: face {k} (0-based) is {f[k].tolist()}: vertex index out of "
                         f"range 0..{n_vertices - 1} (0-based; the mesh has {n_vertices} vertices)")
    return np.ascontiguousarray(f, dtype=np.int64)


def validate_animation(frames: object, faces: object, *,
                       source: str = "animation") -> tuple[np.ndarray, np.ndarray]:
    """Check an in-memory animation; return ``(frames float64 (F,V,3), faces int64 (T,3))``.

    Raises :class:`InputError` for wrong shapes or dtypes, empty frames or
    faces, NaN/inf positions (naming the first frame and vertex), and face
    indices outside ``0..V-1``.  The returned arrays are C-contiguous copies
    only where a conversion was needed.
    """
    a = _check_frames(frames, source)
    return a, _check_faces(faces, a.shape[1], source)


def _read_cache(mesh: str, cache: str) -> tuple[np.ndarray, np.ndarray, float | None]:
    """A base OBJ plus a PC2/MDD point cache -> (frames, faces, fps)."""
    if is_pattern(mesh) or os.path.isdir(mesh) or not mesh.lower().endswith(".obj"):
        raise InputError(f"{mesh!r}: with a point cache the input must be the single .obj "
                         f"holding the mesh connectivity (got the cache {cache!r})")
    ext = os.path.splitext(cache)[1].lower()
    if ext not in CACHE_EXTENSIONS:
        raise InputError(f"cache {cache!r}: unsupported extension {ext or '(none)'!r}; "
                         "use a .pc2 or .mdd point cache")
    vertices, faces = read_obj(mesh)
    if ext == ".pc2":
        frames, _start, _step = read_pc2(cache)
        fps = None  # PC2's sampleRate is a frame step, not a rate.
    else:
        frames, times = read_mdd(cache)
        fps = mdd_fps(times)
    if frames.shape[1] != len(vertices):
        raise InputError(f"{mesh!r} has {len(vertices)} vertices but the cache {cache!r} has "
                         f"{frames.shape[1]}; export both from the same mesh (modifiers that add "
                         "or remove vertices must be applied in both, or in neither)")
    return frames, faces, fps


def read_animation(input: str | os.PathLike, cache: str | os.PathLike | None = None) -> Animation:
    """Read an animation from files, dispatching on the name (see the module docstring).

    Raises :class:`InputError` with a message naming the file (and line,
    frame or vertex where that applies) for anything famc cannot encode.
    """
    name = os.fspath(input)
    fps = None
    if cache is not None:
        cache_name = os.fspath(cache)
        frames, faces, fps = _read_cache(name, cache_name)
        source = f"{name} + {cache_name}"
    elif is_pattern(name) or os.path.isdir(name):
        frames, faces, files = read_obj_sequence(name)
        source = f"{name} ({len(files)} files)"
    elif name.lower().endswith(".obj"):
        vertices, faces = read_obj(name)
        frames, source = vertices[None], name
    elif name.lower().endswith(CACHE_EXTENSIONS):
        raise InputError(f"{name!r} is a point cache: it holds positions but no triangles; give "
                         "the mesh as input and this file as the cache (famc-encode -i mesh.obj "
                         f"--cache {name})")
    else:
        raise InputError(f"{name!r}: unsupported input; give an .obj (one frame), an OBJ "
                         "sequence ('frames/%04d.obj' or a directory) or an .obj with a .pc2/.mdd "
                         "cache")
    frames, faces = validate_animation(frames, faces, source=source)
    return Animation(frames=frames, faces=faces, source=source, fps=fps)
