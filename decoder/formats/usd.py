"""USD output (``famc-decode -o anim.usdc``, ``.usda``, ``.usd``): a ``UsdGeomMesh`` with time-sampled points.

Written with Pixar's ``usd-core`` (the optional extra ``famc[usd]``; the
layer format follows the extension, ``.usd`` being binary crate).  The
stage (docs/usd.md):

* ``/famc`` (an ``Xform``, the default prim) holding the ``Mesh`` ``/famc/mesh``
  and, for an Asset-profile stream with materials, ``/famc/materials/*``;
* ``points`` time-sampled at time code ``first_frame + t`` for decoded
  frame ``t`` (frame numbers kept as the other writers keep them with
  ``--frames A:B``), float32 as decoded, ``extent`` sampled with them;
* ``faceVertexCounts`` / ``faceVertexIndices``: the stream's polygons (its
  triangles for a Main-profile stream), ``orientation`` rightHanded (USD's
  default, counter-clockwise as OBJ), ``subdivisionScheme = "none"``: the
  polygons are the surface, not a subdivision cage;
* ``primvars:st`` (``texCoord2f[]``, faceVarying, indexed: the stream's UV
  list and one index per corner) when the stream has texture coordinates;
* one ``GeomSubset`` per material (family ``materialBind``) bound to a
  ``UsdPreviewSurface`` material named as in the stream (a prim name made
  a valid identifier, the original kept as its display name);
* ``timeCodesPerSecond`` = ``framesPerSecond`` = the stream's rate (25 when
  it has none), ``startTimeCode`` / ``endTimeCode`` the first and last
  frame numbers, ``upAxis`` Y, ``metersPerUnit`` 1 (as glTF, and as Blender reads OBJ).

USD writes its layers by name only, so the stage is exported into a
temporary folder and its bytes copied through
:func:`famc.bitstream.fileio.atomic_write` (same guarantees as every other
output: complete or absent; FIFOs and devices written in place).
"""
from __future__ import annotations

import os
import tempfile

import numpy as np

from famc.bitstream.fileio import OutputError, atomic_write
from famc.bitstream.surface import Surface
from famc.decoder.formats.obj import check_surface

__all__ = ["USD_EXTENSIONS", "require_usd", "write_usd"]

USD_EXTENSIONS = (".usd", ".usda", ".usdc")


def require_usd(name: str) -> None:
    """Raise :class:`OutputError` (one line, with the install command) when usd-core is missing."""
    try:
        import pxr.Usd  # noqa: F401
    except ImportError:
        raise OutputError(f"{name}: writing USD needs Pixar's usd-core, which is not installed: "
                          "pip install 'famc[usd]'") from None


def _identifiers(names: list[str]) -> list[str]:
    """Distinct valid prim names for the material names (USD prim names are identifiers)."""
    from pxr import Tf
    out: list[str] = []
    for n in names:
        base = Tf.MakeValidIdentifier(n)
        ident, k = base, 1
        while ident in out:
            ident, k = f"{base}_{k}", k + 1
        out.append(ident)
    return out


def _materials(stage, mesh, surface: Surface) -> None:
    """One bound ``GeomSubset`` (family materialBind) per material that has faces."""
    from pxr import Sdf, UsdGeom, UsdShade
    fm = np.asarray(surface.face_materials, dtype=np.int64)
    UsdGeom.Scope.Define(stage, "/famc/materials")
    family = "partition" if (fm >= 0).all() else "nonOverlapping"
    for k, ident in enumerate(_identifiers(surface.materials)):
        material = UsdShade.Material.Define(stage, f"/famc/materials/{ident}")
        if ident != surface.materials[k]:
            material.GetPrim().SetDisplayName(surface.materials[k])
        shader = UsdShade.Shader.Define(stage, f"/famc/materials/{ident}/surface")
        shader.CreateIdAttr("UsdPreviewSurface")
        shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
        material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        faces = np.flatnonzero(fm == k).tolist()
        if not faces:
            continue
        subset = UsdGeom.Subset.CreateGeomSubset(mesh, ident, UsdGeom.Tokens.face, faces,
                                                 "materialBind", family)
        UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(material)


def _topology(mesh, faces: np.ndarray, surface: Surface | None) -> None:
    """faceVertexCounts/Indices, orientation, subdivision scheme and ``primvars:st``."""
    from pxr import Sdf, UsdGeom, Vt
    if surface is None:
        counts, corners = np.full(len(faces), 3, dtype=np.int32), np.asarray(faces).reshape(-1)
    else:
        counts, corners = surface.polygons.degrees, surface.polygons.corners
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(counts, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(corners, dtype=np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if surface is not None and surface.has_texcoords:
        st = UsdGeom.PrimvarsAPI(mesh.GetPrim()).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(surface.texcoords, dtype=np.float32)))
        st.SetIndices(Vt.IntArray.FromNumpy(np.asarray(surface.corner_texcoords, dtype=np.int32)))


def _animate(stage, mesh, a: np.ndarray, fps: float, first_frame: int) -> None:
    """Points and extent at time codes ``first_frame + t``; the stage's rate and time range."""
    from pxr import Vt
    points, extent = mesh.CreatePointsAttr(), mesh.CreateExtentAttr()
    for t in range(a.shape[0]):
        code = float(first_frame + t)
        points.Set(Vt.Vec3fArray.FromNumpy(a[t]), code)
        extent.Set(Vt.Vec3fArray.FromNumpy(np.stack([a[t].min(axis=0), a[t].max(axis=0)])), code)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(float(first_frame))
    stage.SetEndTimeCode(float(first_frame + a.shape[0] - 1))


def _stage(path: str, a: np.ndarray, faces: np.ndarray, fps: float, surface: Surface | None,
           first_frame: int):
    """The new stage at ``path`` (a temporary file) holding the animation, not yet saved."""
    from pxr import Usd, UsdGeom
    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    # One unit = one metre, as glTF and as Blender's OBJ import: USD's unauthored 0.01 made
    # Blender show the decoded USD 100x smaller than the GLB or OBJ of the same stream.
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/famc")
    stage.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/famc/mesh")
    _topology(mesh, faces, surface)
    _animate(stage, mesh, a, fps, first_frame)
    if surface is not None and surface.has_materials:
        _materials(stage, mesh, surface)
    return stage


def write_usd(path: str | os.PathLike, frames: object, faces: object, fps: float | None = None, *,
              surface: Surface | None = None, first_frame: int = 0) -> None:
    """Write the animation as a USD layer at ``path`` (atomically; see the module docstring).

    ``frames`` (F, V, 3) are written as float32; ``surface`` (Asset profile)
    replaces ``faces`` (its fan triangles) by its polygons, UVs and materials.
    Raises :class:`OutputError` for a missing usd-core, an extension USD
    does not write, or an animation that is not a valid mesh.
    """
    name = os.fspath(path)
    ext = os.path.splitext(name)[1].lower()
    if ext not in USD_EXTENSIONS:
        raise OutputError(f"{name!r}: a USD output must end in {', '.join(USD_EXTENSIONS)}")
    require_usd(name)
    a = np.ascontiguousarray(frames, dtype=np.float32)
    if a.ndim != 3 or a.shape[2] != 3 or 0 in a.shape[:2] or not np.isfinite(a).all():
        raise OutputError(f"{name}: frames must be a non-empty finite (F, V, 3) array, got {a.shape}")
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if surface is not None:
        check_surface(surface, a.shape[1], name)
    elif f.size and (f.min() < 0 or f.max() >= a.shape[1]):
        raise OutputError(f"{name}: faces must be (T, 3) indices of the {a.shape[1]} vertices")
    with tempfile.TemporaryDirectory(prefix="famc-usd-") as folder:
        tmp = os.path.join(folder, "stage" + ext)
        _stage(tmp, a, f, 25.0 if not fps else float(fps), surface, first_frame).Save()
        with open(tmp, "rb") as src, atomic_write(name, "wb") as dst:
            while chunk := src.read(1 << 20):
                dst.write(chunk)
