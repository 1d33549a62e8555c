"""USD input: one ``UsdGeomMesh`` with time-sampled ``points`` (``famc-encode -i anim.usd``).

Read with Pixar's ``usd-core`` (the optional extra ``famc[usd]``); any layer
format USD opens (``.usd``, ``.usda``, ``.usdc``, ``.usdz``).  What is read
(docs/usd.md):

* the mesh: the prim ``--usd-prim PATH`` names, else the first
  ``UsdGeomMesh`` of the stage's default traversal (instance proxies are
  not visited, so an instanced mesh must be named by its prototype);
* the frames: every authored time sample of ``points`` within the stage's
  ``startTimeCode..endTimeCode`` (all of them when the stage authors no
  range).  The samples must be evenly spaced and all of the same vertex
  count; ``points`` without samples is a one-frame animation.  The points
  are coded as stored, in the prim's local space: its transform and its
  ancestors' (animated or not) are not applied;
* the frame rate: ``timeCodesPerSecond`` (USD falls back to
  ``framesPerSecond``, then 24) divided by the samples' spacing in time
  codes; the first sample's frame number is reported, not kept;
* ``faceVertexCounts`` / ``faceVertexIndices`` as polygons, constant over
  time; ``orientation = "leftHanded"`` is turned into famc's (and OBJ's)
  counter-clockwise order by reversing every polygon after its first corner;
* ``primvars:st`` (else the one ``texCoord2f[]`` primvar), any
  interpolation, indexed or not, as one UV per polygon corner;
* material subsets (``UsdGeomSubset``, family ``materialBind``): each face's
  material, named by the bound material's display name or prim name (the
  subset's name when none is bound); the mesh's own binding for faces no
  subset holds.

* UsdSkel: a mesh bound to a skeleton is skinned by USD at every sample of
  its joint transforms (:mod:`famc.encoder.formats.usd_skel`); blend shapes
  are refused.

Not read: normals, other primvars, ``subdivisionScheme`` (the control cage
is coded as polygons).
"""
from __future__ import annotations

import os
import re

import numpy as np

from famc.bitstream.surface import Polygons, Surface
from famc.encoder.errors import InputError, OptionError
from famc.encoder.formats.files import input_name, open_input
from famc.encoder.formats.obj import ObjMesh
from famc.encoder.formats.usd_skel import skinned_frames
from famc.encoder.formats.usd_surface import face_materials, texcoords

__all__ = ["USD_EXTENSIONS", "read_usd", "sample_times"]

USD_EXTENSIONS = (".usd", ".usda", ".usdc", ".usdz")
#: Relative tolerance on the spacing of the time samples (time codes are doubles).
_EVEN = 1e-6


def _open_stage(name: str):
    """The USD stage of ``name``; one-line errors for no usd-core or a file USD cannot open."""
    try:
        from pxr import Tf, Usd
    except ImportError:
        raise InputError(f"{name}: reading USD needs Pixar's usd-core, which is not installed: "
                         "pip install 'famc[usd]'") from None
    with open_input(name, "a USD file (.usd, .usda, .usdc, .usdz)"):
        pass                                # regular, readable: USD itself opens it by name
    try:
        stage = Usd.Stage.Open(name)
    except Tf.ErrorException as exc:
        reason = str(exc).strip().splitlines()[-1].strip()
        # "Error in 'pxr...::UsdStage::Open' at line N in file F : 'Failed to open layer @x@'"
        reason = re.sub(r"^Error in .* : '(.*)'$", r"\1", reason)
        raise InputError(f"{name}: USD cannot open it: {reason}") from None
    if stage is None:
        raise InputError(f"{name}: USD cannot open it")
    return stage


def _mesh_prim(stage, name: str, prim_path: str | None):
    """The ``UsdGeomMesh`` to code: ``prim_path``'s, else the first of the traversal."""
    from pxr import Sdf, UsdGeom
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    listed = ", ".join(str(p.GetPath()) for p in meshes[:5]) or "none"
    listed += f" and {len(meshes) - 5} more" if len(meshes) > 5 else ""
    if prim_path is None:
        if not meshes:
            raise InputError(f"{name}: the stage has no UsdGeomMesh prim; famc codes a mesh with "
                             "time-sampled points")
        return UsdGeom.Mesh(meshes[0])
    if not Sdf.Path.IsValidPathString(prim_path) or not Sdf.Path(prim_path).IsAbsolutePath():
        raise InputError(f"--usd-prim {prim_path!r}: not an absolute USD prim path such as /Root/mesh")
    prim = stage.GetPrimAtPath(prim_path)
    if not prim or not prim.IsA(UsdGeom.Mesh):
        what = "no prim" if not prim else f"a {prim.GetTypeName() or 'typeless'} prim, not a Mesh"
        raise InputError(f"{name}: {prim_path} is {what}; the stage's meshes: {listed}")
    return UsdGeom.Mesh(prim)


def sample_times(stage, samples: list[float], where: str,
                 what: str = "points") -> tuple[list[float], float | None]:
    """The ``samples`` within the stage's time range, checked evenly spaced, and their spacing.

    ``what`` names the sampled thing in messages; the spacing is ``None`` for one sample.
    """
    samples = sorted(samples)
    if stage.HasAuthoredTimeCodeRange() and samples:
        lo, hi = stage.GetStartTimeCode(), stage.GetEndTimeCode()
        inside = [t for t in samples if lo <= t <= hi]
        if not inside:
            raise InputError(f"{where}: {what} has {len(samples)} time sample(s) "
                             f"({samples[0]:g}..{samples[-1]:g}) but none in the stage's time "
                             f"range {lo:g}..{hi:g}")
        samples = inside
    if len(samples) < 2:
        return samples, None
    gaps = np.diff(np.asarray(samples, dtype=np.float64))
    step = float(gaps[0])
    uneven = np.flatnonzero(np.abs(gaps - step) > _EVEN * step)
    if uneven.size:
        k = int(uneven[0])
        raise InputError(f"{where}: the {what} time samples are not evenly spaced ({samples[k]:g} "
                         f"-> {samples[k + 1]:g} after a spacing of {step:g} time codes); famc "
                         "codes one frame per sample at a constant rate: resample the animation")
    return samples, step


def _times(stage, attr, where: str) -> tuple[list[float | None], float | None]:
    """The time codes of ``points`` to read (``[None]``: the default value) and their spacing."""
    times, step = sample_times(stage, list(attr.GetTimeSamples()), where)
    if times:
        return times, step
    if attr.Get() is None:
        raise InputError(f"{where}: points has no value")
    return [None], None


def _frames(attr, times: list, where: str) -> np.ndarray:
    """(F, V, 3) float64 of ``points`` at ``times``; the vertex count must stay the same."""
    from pxr import Usd
    out = []
    for t in times:
        value = attr.Get(Usd.TimeCode.Default() if t is None else t)
        p = np.asarray(value if value is not None else [], dtype=np.float64).reshape(-1, 3)
        if out and p.shape != out[0].shape:
            raise InputError(f"{where}: points has {len(p)} vertices at time {t:g} but {len(out[0])} "
                             f"at {times[0]:g}; famc needs one vertex count in every frame")
        out.append(p)
    if not out[0].size:
        raise InputError(f"{where}: points is empty")
    return np.stack(out)


def _constant(attr, times: list, where: str) -> np.ndarray:
    """An int array attribute's value at the first time, refused if another frame's differs."""
    from pxr import Usd
    first = times[0] if times[0] is not None else Usd.TimeCode.Default()
    value = attr.Get(first)
    a = np.asarray(value if value is not None else [], dtype=np.int64)
    for t in attr.GetTimeSamples():
        if t in times and not np.array_equal(np.asarray(attr.Get(t), dtype=np.int64), a):
            raise InputError(f"{where}: {attr.GetName()} changes at time {t:g}; famc codes one "
                             "connectivity for every frame (the topology must not vary)")
    return a


def _polygons(mesh, times: list, n_vertices: int, where: str) -> tuple[Polygons, np.ndarray]:
    """The faces as :class:`Polygons` in counter-clockwise order, and each corner's USD corner."""
    counts = _constant(mesh.GetFaceVertexCountsAttr(), times, where)
    indices = _constant(mesh.GetFaceVertexIndicesAttr(), times, where)
    if not counts.size:
        raise InputError(f"{where}: the mesh has no faces; famc needs the connectivity")
    if (counts < 3).any():
        k = int(np.argmax(counts < 3))
        raise InputError(f"{where}: face {k} (0-based) has {counts[k]} vertices; faces need 3 or more")
    if int(counts.sum()) != indices.size:
        raise InputError(f"{where}: faceVertexCounts add up to {int(counts.sum())} corners but "
                         f"faceVertexIndices has {indices.size}")
    bad = (indices < 0) | (indices >= n_vertices)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(f"{where}: faceVertexIndices[{k}] = {indices[k]} is out of range "
                         f"0..{n_vertices - 1} (the mesh has {n_vertices} points)")
    offsets = np.zeros(counts.size + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    corner = np.arange(indices.size)
    if mesh.GetOrientationAttr().Get() == "leftHanded":
        # Clockwise faces: keep each first corner, reverse the rest (c0, c(d-1), ..., c1).
        start = np.repeat(offsets[:-1], counts)
        k = corner - start
        corner = np.where(k == 0, corner, start + np.repeat(counts, counts) - k)
    return Polygons(offsets, indices[corner]), corner


def _rate(stage, step: float | None) -> float | None:
    """Frames per second: time codes per second over the samples' spacing (module docstring)."""
    layer = stage.GetRootLayer()
    if step is None and not (layer.HasTimeCodesPerSecond() or layer.HasFramesPerSecond()):
        return None                          # one frame and no rate authored: nothing to keep
    return stage.GetTimeCodesPerSecond() / (step or 1.0)


def read_usd(path: str | os.PathLike, prim_path: str | None = None
             ) -> tuple[np.ndarray, ObjMesh, float | None, float, str]:
    """``(frames (F, V, 3) float64, mesh, fps, start frame, source)`` of a USD file's mesh.

    ``mesh`` holds the first frame, the fan triangles and the surface
    (``None`` for plain triangles); ``source`` is ``FILE:/prim/path``.
    Raises :class:`InputError` with one line naming the file and prim for
    a missing usd-core, an unreadable file, no such mesh, uneven or
    out-of-range samples, varying topology, invalid faces, UsdSkel blend shapes;
    :class:`OptionError` for a ``prim_path`` with a file that is not USD.
    """
    name = input_name(path)
    if prim_path is not None and not name.lower().endswith(USD_EXTENSIONS):
        raise OptionError(f"--usd-prim {prim_path!r} names a mesh of a USD input, but {name!r} is not "
                          f"a USD file ({', '.join(USD_EXTENSIONS)})")
    stage = _open_stage(name)
    mesh = _mesh_prim(stage, name, prim_path)
    where = f"{name}:{mesh.GetPath()}"
    skinned = skinned_frames(stage, mesh, where)
    if skinned is None:
        points = mesh.GetPointsAttr()
        times, step = _times(stage, points, where)
        frames = _frames(points, times, where)
    else:
        frames, times, step = skinned
    polygons, corner = _polygons(mesh, times, frames.shape[1], where)
    uv = texcoords(mesh, times[0], polygons, corner, where)
    names, per_face = face_materials(mesh, times[0], polygons.count, where)
    fans = polygons.fans()[0]
    surface = None
    if uv is not None or per_face is not None or not polygons.is_triangles():
        surface = Surface(polygons, *(uv or (None, None)), names, per_face)
    start = 0.0 if times[0] is None else times[0] / (step or 1.0)
    return frames, ObjMesh(frames[0], fans, surface), _rate(stage, step), start, where
