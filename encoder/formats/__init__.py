"""Readers of input animations (OBJ, OBJ sequences, PC2, MDD) and their validation.

:func:`read_animation` is the encoder's single entry point for files; it
dispatches on the name:

* ``mesh.obj`` with ``cache='anim.pc2'`` or ``cache='anim.mdd'``: the OBJ
  gives the connectivity (its positions are not used, exporters often write
  a rest pose there), the cache gives every frame;
* a printf pattern (``'frames/%04d.obj'``) or a directory: an OBJ sequence;
* a lone ``.obj``: a one-frame animation;
* ``.usd``, ``.usda``, ``.usdc``, ``.usdz``: a ``UsdGeomMesh`` with time-sampled
  points (:mod:`famc.encoder.formats.usd`, needs ``famc[usd]``).

OBJ input may have polygons, texture coordinates and materials
(:mod:`famc.encoder.formats.obj`): :attr:`Animation.surface` then holds them
and :attr:`Animation.faces` the triangles of the polygons' fans.

:func:`validate_animation` checks in-memory arrays; the encoder's Python API
calls it on what users hand over, and :func:`read_animation` on what it read.

Timing (:mod:`famc.encoder.formats.timing`): :attr:`Animation.fps` is the
MDD times' rate, ``25 / sampleRate`` of a PC2 whose sample rate is not 1, the
``fps`` given to :func:`read_animation` (which replaces the file's), else
``None`` (the outputs then use 25 fps).  Broken timing is refused only with
``check_timing=True`` (``famc-encode``).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from famc.bitstream.surface import Surface
from famc.encoder.errors import InputError, OptionError
from famc.encoder.formats.files import input_name
from famc.encoder.framesource import FrameSource
from famc.encoder.formats.gltf_input import GLTF_EXTENSIONS, read_gltf
from famc.encoder.formats.mdd import mdd_timing, open_mdd, read_mdd
from famc.encoder.formats.obj import ObjMesh, read_obj, read_obj_mesh
from famc.encoder.formats.pc2 import open_pc2, pc2_timing, read_pc2
from famc.encoder.formats.sequence import is_pattern, read_obj_sequence, read_sequence
from famc.encoder.formats.timing import DEFAULT_FPS, check_fps
from famc.encoder.formats.usd import USD_EXTENSIONS, read_usd

__all__ = ["Animation", "read_animation", "open_animation", "validate_animation", "validate_source", "ObjMesh",
           "read_obj", "read_obj_mesh", "read_pc2", "read_mdd", "read_obj_sequence", "DEFAULT_FPS"]

CACHE_EXTENSIONS = (".pc2", ".mdd")


@dataclass
class Animation:
    """An animated mesh: ``frames`` (F, V, 3) float64 over fixed ``faces`` (T, 3) int64 (0-based).

    ``source`` says where it came from (for messages and reports); ``fps``
    is the frame rate when the files or the caller give one (module
    docstring), else ``None``; ``start_frame`` the number the file gives its
    first frame (PC2 ``startFrame``, MDD first time × fps; 0 otherwise), which
    a stream does not keep.
    ``surface`` holds what an OBJ had beyond triangles (polygons, texture
    coordinates, materials), else ``None``; ``faces`` are then
    ``surface.polygons.fans()[0]``.
    """

    frames: np.ndarray
    faces: np.ndarray
    source: str
    fps: float | None = None
    surface: Surface | None = None
    start_frame: float = 0.0

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.frames.shape[1])


#: Largest binary32 value (the decoder outputs binary32).
BINARY32_MAX = float(np.finfo(np.float32).max)
#: Magnitudes from here up round to infinity in binary32: halfway from BINARY32_MAX to 2^128
#: (ties go to the even 2^128).  Below it a value rounds to a finite binary32 at most half an
#: ulp away, like any other position.
BINARY32_LIMIT = 2.0**128 - 2.0**103


def _as_array(values: object, what: str, source: str) -> np.ndarray:
    """``np.asarray(values)``, with numpy's refusals (ragged lists, odd objects) as :class:`InputError`."""
    try:
        return np.asarray(values)
    except (ValueError, TypeError) as exc:
        raise InputError(f"{source}: {what} cannot be read as an array: {exc}") from None


def _position(p: np.ndarray) -> str:
    """A vertex position for a message, at the precision of its dtype."""
    return "[" + ", ".join(str(x) for x in p) + "]"


def _where(source: str, a: np.ndarray, t: int, v: int, first: int = 0, total: int | None = None) -> str:
    """"SOURCE: frame t+1 of F, vertex v+1 (1-based ...)" for 0-based ``t``, ``v`` of the block
    ``a`` that starts at frame ``first`` of ``total``."""
    return (f"{source}: frame {first + t + 1} of {a.shape[0] if total is None else total}, "
            f"vertex {v + 1} (1-based, as in OBJ files)")


def _check_range(a: np.ndarray, source: str, first: int = 0, total: int | None = None,
                 rest: Iterator[np.ndarray] = iter(())) -> None:
    """Refuse NaN/inf positions and magnitudes beyond binary32, naming the first frame and vertex.

    The min/max pass allocates nothing; the per-vertex masks are built only
    when something is wrong.  ``a`` may be the block of frames from ``first`` of ``total``,
    ``rest`` the blocks after it (counted in the message's totals).
    """
    # Compared as Python floats: numpy would cast the limit to a float32 array's type (inf).
    if a.dtype.kind != "f" or (-BINARY32_LIMIT < float(a.min()) and float(a.max()) < BINARY32_LIMIT):
        return                                  # NaN fails both comparisons
    finite = np.isfinite(a).all(axis=2)
    if not finite.all():
        t, v = (int(i) for i in np.argwhere(~finite)[0])
        raise InputError(f"{_where(source, a, t, v, first, total)} has a non-finite position "
                         f"{_position(a[t, v])}; {int((~finite).sum()) + sum(_count(b, True) for b in rest)} "
                         "vertex position(s) are NaN "
                         "or infinite in total")
    beyond = (np.abs(a) >= BINARY32_LIMIT).any(axis=2)
    t, v = (int(i) for i in np.argwhere(beyond)[0])
    raise InputError(f"{_where(source, a, t, v, first, total)} has the position {_position(a[t, v])}, beyond "
                     f"the binary32 range (|x| <= {BINARY32_MAX:.8g}) of the decoder's output; "
                     f"{int(beyond.sum()) + sum(_count(b, False) for b in rest)} vertex position(s) "
                     "are out of that range in total. Fix "
                     "the outlier or rescale the animation")


def _count(a: np.ndarray, nonfinite: bool) -> int:
    """Vertex positions of ``a`` that are NaN/inf (or, else, beyond binary32)."""
    if nonfinite:
        return int((~np.isfinite(a).all(axis=2)).sum())
    return int((np.abs(a) >= BINARY32_LIMIT).any(axis=2).sum())


def _check_frames(frames: object, source: str) -> np.ndarray:
    """Shape, dtype and range of the positions -> C-contiguous float64 (F, V, 3)."""
    a = _as_array(frames, "frames", source)
    if a.dtype.kind not in "fiu":
        raise InputError(f"{source}: vertex positions must be real numbers, got dtype {a.dtype}")
    if a.ndim != 3 or a.shape[2] != 3:
        hint = " (one frame? pass frames[None])" if a.ndim == 2 and a.shape[-1] == 3 else ""
        raise InputError(f"{source}: frames must have shape (F, V, 3), got {a.shape}{hint}")
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise InputError(f"{source}: the animation has {a.shape[0]} frames of {a.shape[1]} "
                         "vertices; it needs at least one of each")
    # Before the cast: a long double beyond float64 must be reported as itself, not as inf.
    _check_range(a, source)
    return np.ascontiguousarray(a, dtype=np.float64)


def _check_faces(faces: object, n_vertices: int, source: str) -> np.ndarray:
    """Shape, dtype and index range of the triangles -> C-contiguous int64 (T, 3)."""
    f = _as_array(faces, "faces", source)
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
    faces, NaN/inf positions and magnitudes beyond binary32 (the decoder's
    output; both naming the first frame and vertex), and face indices
    outside ``0..V-1``.  The returned arrays are C-contiguous copies
    only where a conversion was needed.
    """
    a = _check_frames(frames, source)
    return a, _check_faces(faces, a.shape[1], source)


def validate_source(frames: FrameSource, faces: object, *,
                    source: str = "animation") -> np.ndarray:
    """:func:`validate_animation` of frames on disk, a block at a time: the faces (int64 (T, 3)).

    The same refusals, naming the same frame and vertex, without reading every
    frame into memory.
    """
    F, V = frames.shape[:2]
    if F == 0 or V == 0:
        raise InputError(f"{source}: the animation has {F} frames of {V} vertices; it needs at "
                         "least one of each")
    blocks = frames.blocks(stored=True)      # as stored: the message prints the file's values
    for first, _, block in blocks:
        _check_range(block, source, first, F, (b for _, _, b in blocks))
    return _check_faces(faces, V, source)


def _cache_timing(check: bool, reader: Callable[..., tuple[float | None, float]],
                  *args: object) -> tuple[float | None, float]:
    """``reader(*args)``, a cache's ``(fps, start frame)``; its refusal raised only when ``check``."""
    try:
        return reader(*args)
    except InputError:
        if check:
            raise
        return None, 0.0


def _read_cache(mesh: str, cache: str, timed: bool,
                check: bool, stream: bool = False) -> tuple[np.ndarray, ObjMesh, float | None, float]:
    """A base OBJ plus a PC2/MDD point cache -> (frames, the OBJ's mesh, fps, start frame).

    Without ``timed`` (a rate given by the caller) the cache's timing fields
    are neither read nor checked; timing that is no timing raises only with
    ``check``, else it gives no rate.  With ``stream`` the frames stay on disk
    (a :class:`~famc.encoder.framesource.CacheFrames`).
    """
    if is_pattern(mesh) or os.path.isdir(mesh) or not mesh.lower().endswith(".obj"):
        raise InputError(f"{mesh!r}: with a point cache the input must be the single .obj "
                         f"holding the mesh connectivity (got the cache {cache!r})")
    ext = os.path.splitext(cache)[1].lower()
    if ext not in CACHE_EXTENSIONS:
        raise InputError(f"cache {cache!r}: unsupported extension {ext or '(none)'!r}; "
                         "use a .pc2 or .mdd point cache")
    obj = read_obj_mesh(mesh)
    fps, start = None, 0.0
    if ext == ".pc2":
        frames, start_frame, sample_rate = (open_pc2 if stream else read_pc2)(cache)
        if timed:
            fps, start = _cache_timing(check, pc2_timing, start_frame, sample_rate, cache)
    else:
        frames, times = (open_mdd if stream else read_mdd)(cache)
        if timed:
            fps, start = _cache_timing(check, mdd_timing, times, cache)
    if frames.shape[1] != len(obj.vertices):
        raise InputError(f"{mesh!r} has {len(obj.vertices)} vertices but the cache {cache!r} has "
                         f"{frames.shape[1]}; export both from the same mesh (modifiers that add "
                         "or remove vertices must be applied in both, or in neither)")
    return frames, obj, fps, start


def _input_kind(name: str) -> str:
    """What ``read_animation`` makes of an input name: "sequence", "usd", "gltf", "obj" or "other"."""
    low = name.lower()
    if is_pattern(name) or os.path.isdir(name):
        return "sequence"
    for kind, extensions in (("usd", USD_EXTENSIONS), ("gltf", GLTF_EXTENSIONS), ("obj", (".obj",))):
        if low.endswith(extensions):
            return kind
    return "other"


def check_input_options(name: str, cache: str | None, usd_prim: object = None,
                        gltf_mesh: object = None, gltf_animation: object = None) -> None:
    """Refuse a format's option given with an input it does not apply to (:class:`OptionError`).

    Each option belongs to one input format: ``cache`` to a single .obj, ``usd_prim`` to a
    USD file, ``gltf_mesh`` / ``gltf_animation`` to a glTF file.  An option that would have
    no effect is an error, never silently dropped (issue 16).
    """
    kind = _input_kind(name)
    if cache is not None and kind in ("usd", "gltf"):
        what, source = (("a USD file", "its time-sampled points") if kind == "usd"
                        else ("a glTF file", "its animation"))
        raise OptionError(f"{name!r} is {what}: its frames come from {source}, so it takes no "
                          f"point cache (--cache {cache!r}); a cache goes with the .obj of its mesh")
    if usd_prim is not None and kind != "usd":
        raise OptionError(f"--usd-prim {usd_prim!r} names a mesh of a USD input, but {name!r} is not "
                          f"a USD file ({', '.join(USD_EXTENSIONS)}); leave --usd-prim out")
    for option, value in (("--gltf-mesh", gltf_mesh), ("--gltf-animation", gltf_animation)):
        if value is not None and kind != "gltf":
            raise OptionError(f"{option} {value!r} picks from a glTF input, but {name!r} is not a "
                              f"glTF file ({', '.join(GLTF_EXTENSIONS)}); leave {option} out")


def read_animation(input: str | os.PathLike, cache: str | os.PathLike | None = None, *,
                   fps: float | None = None, check_timing: bool = False,
                   usd_prim: str | None = None, gltf_mesh: str | int | None = None,
                   gltf_animation: str | int | None = None) -> Animation:
    """Read an animation from files, dispatching on the name (see the module docstring).

    ``fps`` (``famc-encode --fps``) replaces the files' timing, which is then
    not read.  Raises :class:`InputError` with a message naming the file (and
    line, frame or vertex where that applies) for anything famc cannot
    encode, and :class:`OptionError` for an ``fps`` outside 0.001..10^6.
    Timing that is no timing (PC2 sampleRate <= 0, MDD times that do not
    increase evenly) raises :class:`InputError` too with ``check_timing``
    (what ``famc-encode`` asks, since the stream records the rate); without
    it, for readers that need only the positions, it gives ``fps=None``.
    A USD file (:mod:`famc.encoder.formats.usd`) gives its mesh ``usd_prim``, else its first.
    A ``.glb``/``.gltf`` input is sampled by :func:`~famc.encoder.formats.gltf_input.read_gltf`
    (``gltf_mesh``, ``gltf_animation``: a name or an index; the first by default).
    """
    name = input_name(input)
    check_input_options(name, None if cache is None else input_name(cache), usd_prim, gltf_mesh,
                        gltf_animation)
    given = None if fps is None else check_fps(fps)
    file_fps, start = None, 0.0
    if cache is not None:
        cache_name = input_name(cache)
        frames, mesh, file_fps, start = _read_cache(name, cache_name, given is None, check_timing)
        source = f"{name} + {cache_name}"
    elif is_pattern(name) or os.path.isdir(name):
        frames, mesh, files = read_sequence(name)
        source = f"{name} ({len(files)} files)"
    elif name.lower().endswith(USD_EXTENSIONS):
        frames, mesh, file_fps, start, source = read_usd(name, usd_prim)
    elif name.lower().endswith(GLTF_EXTENSIONS):
        g = read_gltf(name, fps=given, mesh=gltf_mesh, animation=gltf_animation)
        frames, faces = validate_animation(g.frames, g.faces, source=f"{name} ({g.mesh})")
        return Animation(frames, faces, f"{name} ({g.mesh})", g.fps, g.surface, g.start_frame)
    elif name.lower().endswith(".obj"):
        mesh = read_obj_mesh(name)
        frames, source = mesh.vertices[None], name
    elif name.lower().endswith(CACHE_EXTENSIONS):
        raise InputError(f"{name!r} is a point cache: it holds positions but no triangles; give "
                         "the mesh as input and this file as the cache (famc-encode -i mesh.obj "
                         f"--cache {name})")
    else:
        raise InputError(f"{name!r}: unsupported input; give an .obj (one frame), an OBJ "
                         "sequence ('frames/%04d.obj' or a directory), an .obj with a .pc2/.mdd "
                         "cache, a USD file (.usd/.usda/.usdc/.usdz) or a glTF .glb/.gltf")
    frames, faces = validate_animation(frames, mesh.faces, source=source)
    return Animation(frames=frames, faces=faces, source=source,
                     fps=file_fps if given is None else given, surface=mesh.surface,
                     start_frame=start)


def open_animation(input: str | os.PathLike, cache: str | os.PathLike | None = None, *,
                   fps: float | None = None, check_timing: bool = False, **options: object) -> Animation:
    """:func:`read_animation`, with a PC2/MDD point cache left on disk (issue 15, item 3).

    ``frames`` is then a :class:`~famc.encoder.framesource.CacheFrames` that
    :func:`famc.encoder.pipeline.encode_animation` reads a block at a time; its
    values are checked here, a block at a time, with :func:`validate_animation`'s
    refusals.  Any other input is read into memory (:func:`read_animation`).
    """
    if cache is None:
        return read_animation(input, cache, fps=fps, check_timing=check_timing, **options)
    name, cache_name = input_name(input), input_name(cache)
    # The same refusals as read_animation (an option the input cannot use is never ignored).
    check_input_options(name, cache_name, options.get("usd_prim"), options.get("gltf_mesh"),
                        options.get("gltf_animation"))
    given = None if fps is None else check_fps(fps)
    frames, mesh, file_fps, start = _read_cache(name, cache_name, given is None, check_timing,
                                                stream=True)
    source = f"{name} + {cache_name}"
    faces = validate_source(frames, mesh.faces, source=source)
    return Animation(frames=frames, faces=faces, source=source,
                     fps=file_fps if given is None else given, surface=mesh.surface,
                     start_frame=start)
