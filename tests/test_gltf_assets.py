"""Issue 11 items 2-3, glTF side: a decoded asset's polygons, UVs and materials in famc's GLB.

``build_glb(..., surface=)`` splits the vertices whose corners have different
UVs, writes ``TEXCOORD_0`` = (u, 1 - v), one primitive per material and the
morph targets over the split vertices.  Checked here: every polygon corner
finds its stream vertex's positions (within the bound, in every frame) and
its own UV; the Khronos validator reports nothing; meshoptimizer decodes the
compressed views; three.js plays it with the named materials.
"""
from __future__ import annotations

import base64
import json
import subprocess

import numpy as np
import pytest
from test_gltf_validator import (_MESHOPT, _MESHOPT_SCRIPT, _PREFIX, _install, _node, assert_clean,  # noqa: F401
                                 validate)

from famc.bitstream.fileio import OutputError
from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import merge_quads
from famc.decoder.formats.gltf import build_glb
from famc.decoder.formats.gltf_read import parse_glb, positions, read_accessor
from famc.encoder.samples import make_sample

NAMES = ["skin", "cloth", "métal"]


def asset(frames: int = 9, uv: bool = True, materials: bool = True):
    """The bending tube as quads and triangles, a planar UV chart per polygon class, three materials."""
    s = make_sample("articulated_chain", segments=2, around=6, along=9, frames=frames)
    polygons = Polygons.from_lists(merge_quads(s.faces, seed=1))
    chart = np.arange(polygons.count) % 3
    surface = Surface(polygons)
    if uv:
        axes = np.random.default_rng(2).normal(size=(3, 2, 3))
        corner_chart = np.repeat(chart, polygons.degrees)
        values = np.einsum("ck,cjk->cj", s.frames[0][polygons.corners], axes[corner_chart])
        surface.texcoords = values.astype(np.float32)
        surface.corner_texcoords = np.arange(len(values))
    if materials:
        surface.materials = list(NAMES)
        surface.face_materials = np.where(np.arange(polygons.count) % 5 == 0, -1, chart)
        surface.mtllib = "tube.mtl"
    return s.frames.astype(np.float32), surface


def key_times(gltf: dict, blob: bytes) -> list[float]:
    anim = gltf.get("animations")
    if not anim:
        return [None]
    times = [read_accessor(gltf, blob, anim[0]["samplers"][c["sampler"]]["input"])[:, 0]
             for c in anim[0]["channels"] if c["target"]["path"] == "weights"]
    return [float(t) for t in np.unique(np.concatenate(times))]


def check_corners(data: bytes, frames: np.ndarray, surface: Surface, bound: float) -> int:
    """Every primitive's triangles are its material's fans, each corner with its UV and its vertex's
    positions in every frame; returns the glTF vertex count."""
    gltf, blob = parse_glb(data)
    p = surface.polygons
    fans = Polygons(p.offsets, np.arange(len(p.corners))).fans()[0]        # over corner positions
    per_tri = (np.repeat(surface.face_materials, p.degrees - 2) if surface.face_materials is not None
               else np.full(len(fans), -1))
    prims = gltf["meshes"][0]["primitives"]
    assert [q.get("material", -1) for q in prims] == sorted(set(per_tri.tolist()))
    assert [m["name"] for m in gltf.get("materials", [])] == (surface.materials if surface.face_materials is not None
                                                             else [])
    source = {}
    for prim in prims:
        assert prim["attributes"] == prims[0]["attributes"] and prim.get("targets") == prims[0].get("targets")
        tris = read_accessor(gltf, blob, prim["indices"]).reshape(-1, 3)
        expected = fans[per_tri == prim.get("material", -1)]
        assert tris.shape == expected.shape
        for g, c in zip(tris.ravel().tolist(), expected.ravel().tolist()):
            assert source.setdefault(g, int(p.corners[c])) == p.corners[c], "a glTF vertex of two vertices"
        if surface.texcoords is not None:
            uv = read_accessor(gltf, blob, prim["attributes"]["TEXCOORD_0"])
            want = surface.texcoords[surface.corner_texcoords[expected.ravel()]].copy()
            want[:, 1] = np.float32(1) - want[:, 1]
            assert np.array_equal(uv[tris.ravel()].view(np.uint32), want.view(np.uint32))
        else:
            assert "TEXCOORD_0" not in prim["attributes"]
    used = np.array(sorted(source))
    stream = np.array([source[g] for g in used.tolist()])
    for k, t in enumerate(key_times(gltf, blob)):
        shown = positions(gltf, blob, t)
        assert np.abs(shown[used] - frames[k][stream]).max() <= bound
    return gltf["accessors"][prims[0]["attributes"]["POSITION"]]["count"]


@pytest.mark.parametrize("options", [{}, {"quantize": False}, {"max_targets": 4}],
                         ids=["quantised", "float", "chunks"])
def test_every_corner_has_its_uv_and_positions(options):
    frames, surface = asset(frames=12)
    tol = 1e-3 * np.ptp(frames[0], axis=0).max()
    data = build_glb(frames, surface.polygons.fans()[0], 24.0, max_error=tol, surface=surface, **options)
    bound = tol * (1 + 1e-6) if options.get("quantize", True) else 1e-5
    count = check_corners(data, frames, surface, bound)
    # One glTF vertex per distinct (vertex, UV): here the charts split the shared vertices.
    pairs = {(int(v), surface.texcoords[t].tobytes()) for v, t in zip(surface.polygons.corners,
                                                                       surface.corner_texcoords)}
    assert count == len(pairs) > frames.shape[1]
    gltf, _ = parse_glb(data)
    assert gltf["scenes"][0]["extras"] == {"mtllib": "tube.mtl"}
    assert gltf["materials"][2] == {"name": "métal", "pbrMetallicRoughness": {"metallicFactor": 0.0}}


@pytest.mark.parametrize("uv, materials", [(False, True), (True, False), (False, False)])
def test_partial_surfaces(uv, materials):
    frames, surface = asset(uv=uv, materials=materials)
    data = build_glb(frames, None, surface=surface, max_error=1e-3)
    count = check_corners(data, frames, surface, 1e-3 * (1 + 1e-6))
    if not uv:
        assert count == frames.shape[1]                     # nothing to split


def test_equal_uvs_under_different_indices_do_not_split():
    frames, surface = asset(materials=False)
    # Every corner its own vt entry, the values of its vertex only: one glTF vertex per vertex.
    surface.texcoords = frames[0][surface.polygons.corners][:, :2].copy()
    data = build_glb(frames, None, surface=surface, quantize=False)
    assert check_corners(data, frames, surface, 1e-5) == frames.shape[1]


def test_vertices_no_corner_uses_are_kept():
    frames, surface = asset(frames=3)
    extra = np.concatenate([frames, frames[:, :2] + 5], axis=1)      # two vertices in no face
    gltf, blob = parse_glb(build_glb(extra, None, surface=surface, quantize=False))
    p = read_accessor(gltf, blob, gltf["meshes"][0]["primitives"][0]["attributes"]["POSITION"])
    for row in extra[0, -2:]:
        assert (p == row).all(axis=1).any()


def test_surface_errors():
    frames, surface = asset(frames=2)
    # Any triangulation of the polygons is accepted (a stream's polygon_diagonals( ) are not the
    # fans); one with a triangle missing is not a triangulation.
    with pytest.raises(OutputError, match="not a triangulation of the surface's polygons"):
        build_glb(frames, surface.polygons.fans()[0][:-1], surface=surface)
    with pytest.raises(OutputError, match="polygon corners span"):
        build_glb(frames[:, :10], None, surface=surface)


def test_validator_is_clean(validate):  # noqa: F811
    frames, surface = asset(frames=30)
    tol = 1e-3 * np.ptp(frames[0], axis=0).max()
    faces = surface.polygons.fans()[0]
    files = {
        "asset.glb": build_glb(frames, faces, 24.0, max_error=tol, surface=surface),
        "asset_float.glb": build_glb(frames, faces, 24.0, quantize=False, surface=surface),
        "asset_chunks.glb": build_glb(frames, faces, 24.0, max_error=tol, max_targets=6, surface=surface),
        "asset_meshopt.glb": build_glb(frames, faces, 24.0, max_error=tol, meshopt=True, surface=surface),
        "asset_one_frame.glb": build_glb(frames[:1], faces, surface=surface),
    }
    for uv, materials in ((False, True), (True, False), (False, False)):
        f, s = asset(frames=5, uv=uv, materials=materials)
        files[f"partial_{uv:d}{materials:d}.glb"] = build_glb(f, None, surface=s, max_error=tol)
    reports = validate(files)
    assert_clean(reports)
    for name, issues in reports.items():
        # Infos only: meshopt is not decoded by the validator, and with no texture nothing reads the UVs.
        for m in issues["messages"]:
            unused_uv = m["code"] == "UNUSED_OBJECT" and m["pointer"].endswith("/attributes/TEXCOORD_0")
            assert unused_uv or (m["code"] == "UNSUPPORTED_EXTENSION" and "meshopt" in name), (name, m)


def test_meshopt_views_decode(tmp_path):
    node = _node()
    _install(_MESHOPT)
    script = tmp_path / "decode.mjs"
    script.write_text(_MESHOPT_SCRIPT)
    frames, surface = asset(frames=20)
    options = {"max_error": 1e-3 * np.ptp(frames[0], axis=0).max(), "surface": surface}
    plain = parse_glb(build_glb(frames, None, **options))
    (tmp_path / "m.glb").write_bytes(build_glb(frames, None, meshopt=True, **options))
    done = subprocess.run([node, str(script), str(_MESHOPT), str(tmp_path / "m.glb")], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    decoded = {int(k): base64.b64decode(v) for k, v in json.loads(done.stdout).items()}
    texcoord_view = plain[0]["accessors"][plain[0]["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]]
    assert texcoord_view["bufferView"] in decoded
    for i, raw in decoded.items():
        view = plain[0]["bufferViews"][i]
        assert raw == plain[1][view["byteOffset"]:view["byteOffset"] + view["byteLength"]], f"view {i}"


_THREE = """
import fs from 'fs';
const root = process.argv[2];
const THREE = await import(root + '/build/three.module.js');
const { GLTFLoader } = await import(root + '/examples/jsm/loaders/GLTFLoader.js');
const data = fs.readFileSync(process.argv[3]);
new GLTFLoader().parse(data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength), '', (gltf) => {
  const scene = gltf.scene, mixer = new THREE.AnimationMixer(scene);
  const action = mixer.clipAction(gltf.animations[0]);
  action.setLoop(THREE.LoopOnce); action.clampWhenFinished = true; action.play();
  const out = [];
  for (const t of JSON.parse(process.argv[4])) {
    mixer.setTime(t);
    scene.updateMatrixWorld(true);
    const meshes = [];
    scene.traverse((o) => {
      if (!o.isMesh || o.matrixWorld.determinant() === 0) return;
      const g = o.geometry, morphs = g.morphAttributes.position || [], inf = o.morphTargetInfluences || [];
      const v = new THREE.Vector3(), p = [];
      for (let i = 0; i < g.attributes.position.count; i++) {
        v.fromBufferAttribute(g.attributes.position, i);
        morphs.forEach((m, k) => {
          if (inf[k]) { v.x += m.getX(i) * inf[k]; v.y += m.getY(i) * inf[k]; v.z += m.getZ(i) * inf[k]; }
        });
        v.applyMatrix4(o.matrixWorld);
        p.push(v.x, v.y, v.z);
      }
      meshes.push({ material: o.material.name, uv: Array.from(g.attributes.uv.array),
                    index: Array.from(g.index.array), positions: p });
    });
    out.push(meshes);
  }
  console.log(JSON.stringify(out));
}, (e) => { console.error(String(e)); process.exit(1); });
"""


def test_threejs_shows_materials_uvs_and_motion(tmp_path):
    node = _node()
    package = _PREFIX / "node_modules" / "three"
    _install(package)
    frames, surface = asset(frames=10)
    fps = 10.0
    tol = 1e-3 * np.ptp(frames[0], axis=0).max()
    data = build_glb(frames, None, fps, max_error=tol, max_targets=4, surface=surface)
    gltf, blob = parse_glb(data)
    prim = gltf["meshes"][0]["primitives"][0]
    uv = read_accessor(gltf, blob, prim["attributes"]["TEXCOORD_0"])
    (tmp_path / "a.glb").write_bytes(data)
    (tmp_path / "play.mjs").write_text(_THREE)
    times = [float(t) for t in (np.arange(len(frames)) / fps).astype(np.float32)]
    times[-1] -= 1e-6                       # the mixer stops the action at the clip's very end
    done = subprocess.run([node, str(tmp_path / "play.mjs"), str(package), str(tmp_path / "a.glb"),
                           json.dumps(times)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    played = json.loads(done.stdout)
    expected_names = sorted(["", *NAMES])                  # "" is glTF's default material
    for k, meshes in enumerate(played):
        assert sorted(m["material"] for m in meshes) == expected_names
        for m in meshes:
            assert np.array_equal(np.float32(m["uv"]).reshape(-1, 2), uv)
            shown = np.asarray(m["positions"]).reshape(-1, 3)
            assert np.abs(shown - positions(gltf, blob, times[k])).max() <= 1e-3 * tol
