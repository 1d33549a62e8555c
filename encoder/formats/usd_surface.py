"""The surface of a USD mesh beyond its polygons: ``primvars:st`` per corner, material subsets.

Helpers of :mod:`famc.encoder.formats.usd` (its docstring and docs/usd.md say
what is read).  Both give what :class:`~famc.bitstream.surface.Surface`
holds, in the order the OBJ reader gives it: texture coordinates each once in
the order of their first use by a corner, materials in the order of their
first use by a face.
"""
from __future__ import annotations

import numpy as np

from famc.bitstream.surface import Polygons
from famc.encoder.errors import InputError
from famc.encoder.formats.obj import first_use

__all__ = ["texcoords", "face_materials"]


def _code(time):
    """``time`` as a USD time code (``None``: the default value)."""
    from pxr import Usd
    return Usd.TimeCode.Default() if time is None else time


def _uv_primvar(mesh):
    """``primvars:st``, else the first (by name) ``texCoord2f[]`` primvar with a value, else None."""
    from pxr import Sdf, UsdGeom
    api = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    st = api.GetPrimvar("st")
    if st and st.HasValue():
        return st
    found = [p for p in api.GetPrimvars()
             if p.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray and p.HasValue()]
    return sorted(found, key=lambda p: p.GetPrimvarName())[0] if found else None


def _static(pv, time, where: str):
    """The primvar's value at ``time``; refused when its samples differ (UVs are static in famc)."""
    value = np.asarray(pv.Get(_code(time)), dtype=np.float64)
    for t in pv.GetAttr().GetTimeSamples():
        if not np.array_equal(np.asarray(pv.Get(t), dtype=np.float64), value):
            raise InputError(f"{where}: {pv.GetName()} changes at time {t:g}; famc codes one set of "
                             "texture coordinates for every frame")
    return value


def _element_per_corner(interp: str, polygons: Polygons, corner: np.ndarray, n: int,
                        where: str, name: str) -> np.ndarray:
    """Which primvar element each famc corner takes, for USD interpolation ``interp``."""
    needed = {"faceVarying": corner.size, "vertex": None, "varying": None,
              "uniform": polygons.count, "constant": 1}
    if interp not in needed:
        raise InputError(f"{where}: {name} has the interpolation {interp!r}, which USD does not define")
    if interp in ("vertex", "varying"):
        if n <= int(polygons.corners.max()):
            raise InputError(f"{where}: {name} is {interp}-interpolated but has {n} elements for "
                             f"{int(polygons.corners.max()) + 1} or more points")
        return polygons.corners
    if n != needed[interp]:
        raise InputError(f"{where}: {name} is {interp}-interpolated and needs {needed[interp]} "
                         f"elements, got {n}")
    if interp == "faceVarying":
        return corner                     # USD corner of each famc corner (leftHanded reorders)
    if interp == "uniform":
        return np.repeat(np.arange(polygons.count), polygons.degrees)
    return np.zeros(corner.size, dtype=np.int64)


def texcoords(mesh, time, polygons: Polygons, corner: np.ndarray,
              where: str) -> tuple[np.ndarray, np.ndarray] | None:
    """``(texcoords (N, 2) float32, corner_texcoords (C,))`` of the UV primvar, or ``None``.

    ``corner[i]`` is the USD corner (index into ``faceVertexIndices``) of
    famc corner ``i``.  Indexed primvars are de-indexed through their indices.
    """
    pv = _uv_primvar(mesh)
    if pv is None:
        return None
    name = pv.GetName()
    values = _static(pv, time, where)
    if values.ndim != 2 or values.shape[1] != 2:
        raise InputError(f"{where}: {name} must hold (u, v) pairs, got shape {values.shape}")
    idx = np.arange(len(values))
    if pv.IsIndexed():
        idx = np.asarray(pv.GetIndices(_code(time)), dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= len(values)):
            raise InputError(f"{where}: {name}'s indices are out of range 0..{len(values) - 1}")
    element = _element_per_corner(pv.GetInterpolation(), polygons, corner, idx.size, where, name)
    with np.errstate(over="ignore", invalid="ignore"):
        uv = values.astype(np.float32)
    if not np.isfinite(uv).all():
        raise InputError(f"{where}: {name} holds a value that is not a finite binary32 number")
    per_corner, order = first_use(idx[element])
    return uv[order], per_corner


def _bound_name(prim) -> str | None:
    """The name of the material bound directly to ``prim``: its display name, else its prim name."""
    from pxr import UsdShade
    path = UsdShade.MaterialBindingAPI(prim).GetDirectBinding().GetMaterialPath()
    if path.isEmpty:
        return None
    material = prim.GetStage().GetPrimAtPath(path)
    return (material.GetDisplayName() if material else "") or path.name


def face_materials(mesh, time, n_faces: int, where: str) -> tuple[list[str], np.ndarray | None]:
    """Material names in order of first use and each face's index into them (-1: none)."""
    from pxr import UsdGeom
    subsets = UsdGeom.Subset.GetGeomSubsets(mesh, UsdGeom.Tokens.face, "materialBind")
    base = _bound_name(mesh.GetPrim())
    if not subsets and base is None:
        return [], None
    labels = [] if base is None else [base]
    ids = np.full(n_faces, -1 if base is None else 0, dtype=np.int64)
    owner = np.full(n_faces, -1, dtype=np.int64)
    for j, subset in enumerate(subsets):
        idx = np.asarray(subset.GetIndicesAttr().Get(_code(time)) or [], dtype=np.int64)
        sub = subset.GetPrim().GetName()
        if idx.size and (idx.min() < 0 or idx.max() >= n_faces):
            raise InputError(f"{where}: the GeomSubset {sub} lists a face outside 0..{n_faces - 1}")
        twice = idx[owner[idx] >= 0]
        if twice.size:
            other = subsets[int(owner[twice[0]])].GetPrim().GetName()
            raise InputError(f"{where}: face {int(twice[0])} is in the materialBind subsets "
                             f"{other} and {sub}; a face has one material")
        owner[idx] = j
        label = _bound_name(subset.GetPrim()) or sub
        if label not in labels:
            labels.append(label)
        ids[idx] = labels.index(label)
    used = ids >= 0
    if not used.any():
        return [], None
    out = np.full(n_faces, -1, dtype=np.int64)
    out[used], order = first_use(ids[used])
    return [labels[i] for i in order.tolist()], out
