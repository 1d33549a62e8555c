"""The encoder's reconstruction as USD: ``famc-encode -o REC.usdc`` (``.usda``, ``.usd``).

The file is the one ``famc-decode -o DEC.usdc`` writes for the same stream,
byte for byte (tests/test_usd_reconstruction.py compares them): the same
stage (docs/usd.md; :mod:`famc.decoder.formats.usd`) built in the same
order from the same values:

* the positions are the reconstruction (the decoder's output, bit for bit);
* the connectivity, polygons, texture coordinates and materials are read
  back from the stream's mesh unit through :mod:`famc.bitstream` (what the
  decoder reads: faces in coded order and rotation, UVs as quantised), not
  taken from the input;
* the rate is the stream's (``DEFAULT_FPS``, 25, when it records none), the time codes start
  at 0 (the whole animation, as ``famc-decode`` without ``--frames``).

The encoder and the decoder share only :mod:`famc.bitstream` (BRIEF §6), so
this writer is the decoder's, kept beside the encoder; the byte comparison is
what keeps the two equal.  Needs Pixar's usd-core (``famc[usd]``).
"""
from __future__ import annotations

import os
import tempfile

import numpy as np

from famc.bitstream.fileio import OutputError, atomic_write
from famc.bitstream.surface import Surface
from famc.encoder.formats.timing import DEFAULT_FPS

__all__ = ["USD_EXTENSIONS", "require_usd", "stream_mesh", "write_usd_reconstruction"]

USD_EXTENSIONS = (".usd", ".usda", ".usdc")


def require_usd(name: str) -> None:
    """Raise :class:`OutputError` (one line, with the install command) when usd-core is missing."""
    try:
        import pxr.Usd  # noqa: F401
    except ImportError:
        raise OutputError(f"{name}: writing USD needs Pixar's usd-core, which is not installed: "
                          "pip install 'famc[usd]'") from None


def stream_mesh(data: bytes) -> tuple[float | None, np.ndarray, Surface | None]:
    """``(fps, faces (T, 3), surface)`` of a famc stream, as the decoder reads them (7.1, 7.2).

    Only the sequence header and the mesh unit are parsed; ``faces`` index
    the output vertices, ``surface`` is ``None`` for a Main-profile stream.
    """
    from famc.bitstream import payloads  # noqa: F401  (registers the unit syntaxes)
    from famc.bitstream.stream import DecodingContext, parse_payload
    from famc.bitstream.units import UnitType, split_units
    ctx = DecodingContext()
    for unit in split_units(data):
        if unit.unit_type in (UnitType.SEQUENCE_HEADER, UnitType.MESH):
            payload, _ = parse_payload(data, unit, ctx)
            ctx.remember(unit.unit_type, payload)
            if unit.unit_type == UnitType.MESH:
                return ctx.seq.fps, payload.faces, payload.surface()
    raise OutputError("the stream has no mesh unit")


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


def _animate(stage, mesh, a: np.ndarray, fps: float) -> None:
    """Points and extent at time codes ``t``; the stage's rate and time range."""
    from pxr import Vt
    points, extent = mesh.CreatePointsAttr(), mesh.CreateExtentAttr()
    for t in range(a.shape[0]):
        points.Set(Vt.Vec3fArray.FromNumpy(a[t]), float(t))
        extent.Set(Vt.Vec3fArray.FromNumpy(np.stack([a[t].min(axis=0), a[t].max(axis=0)])), float(t))
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(0.0)
    stage.SetEndTimeCode(float(a.shape[0] - 1))


def _stage(path: str, a: np.ndarray, faces: np.ndarray, fps: float, surface: Surface | None):
    """The new stage at ``path`` (a temporary file) holding the animation, not yet saved."""
    from pxr import Usd, UsdGeom
    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)       # as famc-decode: the GLB's and OBJ's size
    root = UsdGeom.Xform.Define(stage, "/famc")
    stage.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/famc/mesh")
    _topology(mesh, faces, surface)
    _animate(stage, mesh, a, fps)
    if surface is not None and surface.has_materials:
        _materials(stage, mesh, surface)
    return stage


def write_usd_reconstruction(path: str | os.PathLike, data: bytes, frames: object) -> None:
    """Write the reconstruction ``frames`` (F, V, 3) of the stream ``data`` as USD, atomically.

    The layer format follows the extension (``.usd`` is binary crate), as
    ``famc-decode -o`` chooses it.
    """
    name = os.fspath(path)
    ext = os.path.splitext(name)[1].lower()
    if ext not in USD_EXTENSIONS:
        raise OutputError(f"{name!r}: a USD output must end in {', '.join(USD_EXTENSIONS)}")
    require_usd(name)
    fps, faces, surface = stream_mesh(data)
    a = np.ascontiguousarray(frames, dtype=np.float32)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    with tempfile.TemporaryDirectory(prefix="famc-usd-") as folder:
        tmp = os.path.join(folder, "stage" + ext)
        _stage(tmp, a, f, DEFAULT_FPS if not fps else float(fps), surface).Save()
        with open(tmp, "rb") as src, atomic_write(name, "wb") as dst:
            while chunk := src.read(1 << 20):
                dst.write(chunk)
