"""glTF 2.0 binary (``.glb``) of a decoded animation: morph targets driven by one animation.

The layout is described in ``docs/gltf.md``; in short:

* the frames are cut into *chunks* of at most ``max_targets`` (256) morph
  targets, one mesh and one node each (three.js keeps a mesh's targets in
  one texture array and WebGL 2 guarantees 256 layers).  Consecutive chunks
  share a frame; with several chunks a STEP animation of each node's
  ``scale`` shows exactly one at a time (0 hides a node);
* quantised (default): ``KHR_mesh_quantization`` targets in grid units of
  ``S = 2 · max_error``, the node's ``scale`` and ``translation`` being the
  dequantisation (:mod:`famc.decoder.formats.gltf_quant`); every coordinate
  stays within ``max_error`` of the decoded one;
* float (``quantize=False``): one float32 target per frame, the displacement
  from the chunk's first frame, core glTF only;
* one LINEAR sampler per chunk drives the mesh's morph ``weights``; key ``k``
  is at ``(first_frame + k) / fps`` seconds (fps from the stream, else 25), so
  the animation lasts what the frames do and viewers blend neighbouring
  frames between keys; the weights are a sparse accessor when that is
  smaller (glTF 2.0 "Animations" recommends it for morph weights);
* ``mesh.extras.targetNames`` names every target after its frame;
* ``meshopt=True`` (``famc-decode --gltf-meshopt``) adds the lossless
  ``EXT_meshopt_compression`` (:mod:`famc.decoder.formats.gltf_meshopt`);
* with a ``surface`` (the Asset profile's polygons, texture coordinates and
  materials, :mod:`famc.decoder.formats.gltf_surface`): ``TEXCOORD_0``, the
  polygons as their fan triangles, one primitive per material (glTF
  materials named as in the OBJ, no textures).  glTF has one UV per vertex,
  so a vertex whose corners have different UVs is split: **the GLB may have
  more vertices than the stream**, the copies moving together.

No normals are written (viewers compute them).
"""
from __future__ import annotations

import math
import os

import numpy as np

from famc.bitstream.fileio import OutputError, atomic_write
from famc.bitstream.surface import Surface
from famc.decoder.formats.gltf_buffer import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, GLB_MAGIC, Builder, pack_glb
from famc.decoder.formats.gltf_meshopt import compress
from famc.decoder.formats.gltf_quant import Chunk, float_chunks, quantised_chunks
from famc.decoder.formats.gltf_surface import Layout, layout, materials_json, split_chunk
from famc.decoder.formats.obj import check_surface, check_triangulation

__all__ = ["write_glb", "build_glb", "default_max_error", "stream_max_error", "GLB_MAGIC"]

QUANTIZATION = "KHR_mesh_quantization"
DEFAULT_MAX_TARGETS = 256
_DEFAULT_REL_ERROR = 2.0 ** -14      # half a grid step of a 13-bit grid over the first frame's box


def default_max_error(frames: np.ndarray) -> float:
    """``2^-14`` of the largest side of the first frame's box: the bound when no stream grid is known.

    That is half the grid step of a 13-bit famc grid, a quarter of the
    12-bit grid of the default ``--qp 30``.
    """
    extent = float(np.ptp(frames[0], axis=0).max()) if frames.shape[1] else 0.0
    return _DEFAULT_REL_ERROR * (extent if extent > 0 else max(1.0, float(np.abs(frames[0]).max())))


def stream_max_error(data: bytes) -> float:
    """Half the geometry grid step of a famc stream: the first frame's own rounding error.

    ``famc-decode`` quantises the GLB to this bound, so no coordinate moves by
    more than the stream's own grid rounding (``step`` of mesh_payload,
    clause 7.2.1 of docs/mesh.md).
    """
    from famc.bitstream import payloads  # noqa: F401  (registers the unit syntaxes)
    from famc.bitstream.process import float32_from_bits
    from famc.bitstream.stream import DecodingContext, parse_payload
    from famc.bitstream.units import UnitType, split_units
    ctx = DecodingContext()
    for unit in split_units(data):
        if unit.unit_type in (UnitType.SEQUENCE_HEADER, UnitType.MESH):
            obj, _ = parse_payload(data, unit, ctx)
            ctx.remember(unit.unit_type, obj)
            if unit.unit_type == UnitType.MESH:
                return 0.5 * float(float32_from_bits(obj.step))
    raise OutputError("the stream has no mesh unit")


def _checked(frames: object, faces: object, surface: Surface | None) -> tuple[np.ndarray, Layout]:
    """The frames as float32 and the glTF vertices and primitives of ``faces`` or ``surface``."""
    a = np.asarray(frames, dtype=np.float32)
    if a.ndim != 3 or a.shape[2] != 3 or 0 in a.shape[:2]:
        raise OutputError(f"frames must be a non-empty (F, V, 3) array, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise OutputError("frames contain NaN or infinite values (glTF forbids them)")
    V = a.shape[1]
    if surface is not None:
        check_surface(surface, V, "glTF surface")
        if faces is not None:       # any triangulation: the GLB is built from the polygons
            check_triangulation(faces, surface, "glTF surface")
        return a, layout(surface, V)
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= V)):
        raise OutputError(f"faces must be (T, 3) indices of the {V} vertices")
    return a, Layout(np.arange(V), None, [(-1, f)] if len(f) else [])


def _times(count: int, first_frame: int, fps: float | None) -> np.ndarray:
    rate = 25.0 if not fps else float(fps)
    times = ((first_frame + np.arange(count, dtype=np.float64)) / rate).astype(np.float32)
    if count > 1 and not np.all(np.diff(times) > 0):
        raise OutputError(f"frame times {first_frame}/{rate} s onwards are not increasing in float32")
    return times


def _chunks(a: np.ndarray, quantize: bool, max_error: float | None, max_targets: int,
            names: list[str]) -> list[Chunk]:
    if not isinstance(max_targets, (int, np.integer)) or max_targets < 2:
        raise OutputError(f"max_targets must be an integer >= 2, got {max_targets!r}")
    if not quantize or len(a) == 1:             # one frame: nothing to quantise
        return float_chunks(a, int(max_targets), names)
    tol = default_max_error(a) if max_error is None else float(max_error)
    span = float((a.max(axis=(0, 1)).astype(np.float64) - a.min(axis=(0, 1))).max())
    if not (math.isfinite(tol) and tol > 0) or span / tol > 2.0 ** 23:
        # Positions are float32 in grid units (2 max_error): past 2^22 units float32's spacing
        # reaches half a unit and a viewer's morph sum would round by the bound itself.
        raise OutputError(f"max_error must be positive and at least 2^-23 of the animation's extent "
                          f"({span:.6g}), got {max_error!r}; use quantize=False for raw float32")
    return quantised_chunks(a, tol, int(max_targets), names)


def _mesh(b: Builder, ch: Chunk, primitives: list[tuple[int, int]], texcoords: int | None) -> dict:
    """The chunk's mesh: base POSITION, its targets, their names (glTF "Morph Targets").

    ``primitives`` are (material or -1, index accessor); they all share the
    attributes and targets.  Without them the vertices are drawn as points
    (TRIANGLES would need a multiple of 3 of them).
    """
    V = len(ch.base)
    attributes = {"POSITION": b.dense(ch.base, ARRAY_BUFFER, True)}
    if texcoords is not None:
        attributes["TEXCOORD_0"] = texcoords
    targets = [{"POSITION": b.dense(t.values, ARRAY_BUFFER, True) if t.indices is None
                else b.sparse(V, t.indices, t.values, True)} for t in ch.targets]
    prims = []
    for material, indices in primitives or [(-1, None)]:
        prim: dict = {"attributes": dict(attributes), "mode": 0 if indices is None else 4}
        if indices is not None:
            prim["indices"] = indices
        if material >= 0:
            prim["material"] = material
        if targets:
            prim["targets"] = targets
        prims.append(prim)
    mesh: dict = {"name": f"famc_{ch.first}", "primitives": prims}
    if ch.targets:
        mesh["weights"] = [0.0] * len(ch.targets)
        mesh["extras"] = {"targetNames": [t.name for t in ch.targets]}
    return mesh


def _node(c: int, ch: Chunk, visible: bool) -> dict:
    node: dict = {"mesh": c, "name": f"famc_{ch.first}"}
    if np.any(ch.translation):
        node["translation"] = [float(v) for v in ch.translation]
    if ch.scale != 1.0 or not visible:
        node["scale"] = [float(ch.scale) if visible else 0.0] * 3
    return node


def _visibility(b: Builder, times: np.ndarray, chunks: list[Chunk], c: int) -> dict:
    """STEP keys of chunk ``c``'s node scale: ``S`` from its first frame to the next chunk's, else 0."""
    ch = chunks[c]
    keys, values = [0], [0.0]
    if ch.first > 0:
        keys.append(ch.first); values.append(ch.scale)
    else:
        values[0] = ch.scale
    if c + 1 < len(chunks):
        keys.append(chunks[c + 1].first); values.append(0.0)
    out = np.repeat(np.asarray(values, dtype=np.float32), 3).reshape(-1, 3)
    return {"input": b.dense(times[keys], minmax=True), "output": b.dense(out), "interpolation": "STEP"}


def _animation(b: Builder, times: np.ndarray, chunks: list[Chunk]) -> dict:
    samplers, channels = [], []
    for c, ch in enumerate(chunks):
        span = times[ch.first:ch.first + ch.count]
        samplers.append({"input": b.dense(span, minmax=True), "output": b.sparse_or_dense(ch.weights),
                         "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": c, "path": "weights"}})
        if len(chunks) > 1:
            samplers.append(_visibility(b, times, chunks, c))
            channels.append({"sampler": len(samplers) - 1, "target": {"node": c, "path": "scale"}})
    return {"name": "famc", "samplers": samplers, "channels": channels}


def build_glb(frames: object, faces: object, fps: float | None = None, *, quantize: bool = True,
              max_error: float | None = None, max_targets: int = DEFAULT_MAX_TARGETS,
              first_frame: int = 0, meshopt: bool = False, surface: Surface | None = None) -> bytes:
    """The ``.glb`` bytes of ``frames`` (F, V, 3) over ``faces`` (T, 3) (see the module doc).

    ``max_error`` bounds every coordinate's difference from ``frames`` in the
    quantised layout (default :func:`default_max_error`); ``first_frame``
    numbers the frames (target names and key times); ``meshopt`` adds the
    lossless ``EXT_meshopt_compression`` (:mod:`famc.decoder.formats.gltf_meshopt`).
    ``surface`` (polygons, texture coordinates, materials) is drawn instead of
    ``faces``, which may then be ``None`` or must be its polygons' fans.
    """
    a, lay = _checked(frames, faces, surface)
    F = a.shape[0]
    names = [f"frame_{first_frame + t:04d}" for t in range(F)]
    chunks = _chunks(a, quantize, max_error, max_targets, names)
    if lay.is_split:
        chunks = [split_chunk(ch, lay.source) for ch in chunks]
    times = _times(F, first_frame, fps)
    b = Builder()
    itype = np.uint16 if len(lay.source) <= 65535 else np.uint32   # 65535 is primitive restart ("Meshes")
    primitives = [(m, b.dense(t.astype(itype).reshape(-1), ELEMENT_ARRAY_BUFFER)) for m, t in lay.primitives]
    texcoords = None if lay.texcoords is None else b.dense(lay.texcoords, ARRAY_BUFFER)
    meshes = [_mesh(b, ch, primitives, texcoords) for ch in chunks]
    nodes = [_node(c, ch, c == 0) for c, ch in enumerate(chunks)]
    gltf: dict = {"asset": {"version": "2.0", "generator": "famc-decode"}, "scene": 0,
                  "scenes": [{"nodes": list(range(len(nodes)))}], "nodes": nodes, "meshes": meshes}
    if surface is not None and surface.materials:
        gltf["materials"] = materials_json(surface.materials)
    if surface is not None and surface.mtllib is not None:
        gltf["scenes"][0]["extras"] = {"mtllib": surface.mtllib}
    if F > 1:
        gltf["animations"] = [_animation(b, times, chunks)]
    if any(t.values.dtype != np.float32 for ch in chunks for t in ch.targets):
        gltf["extensionsUsed"] = gltf["extensionsRequired"] = [QUANTIZATION]
    gltf["accessors"], gltf["bufferViews"] = b.accessors, b.views
    gltf["buffers"] = [{"byteLength": len(b.blob)}]
    blob = bytes(b.blob)
    if meshopt:
        gltf, blob = compress(gltf, blob)
    return pack_glb(gltf, blob)


def write_glb(path: str | os.PathLike, frames: object, faces: object, fps: float | None = None,
              **options: object) -> None:
    """Write :func:`build_glb` of the animation to ``path`` (atomically); ``options`` as there."""
    data = build_glb(frames, faces, fps, **options)
    with atomic_write(path) as fh:
        fh.write(data)
