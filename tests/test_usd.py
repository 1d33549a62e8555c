"""USD input and output (issue 16): famc-encode -i anim.usda, famc-decode -o anim.usdc.

A small stage made here (quads and triangles, faceVarying indexed ``st``,
two material subsets, 24 fps from time code 101) is encoded and decoded to
USD; the file read back has the same polygons, UVs within the texcoord
precision, the materials, the rate, the stream's frame numbers and the
decoder's positions bit for bit.  The reader's refusals are checked on
stages that break one rule each.  Needs Pixar's usd-core (``famc[usd]``).
"""
from __future__ import annotations

import sys

import numpy as np
import pytest

pytest.importorskip("pxr", reason="usd-core is not installed (pip install 'famc[usd]')")

from pxr import Sdf, Usd, UsdGeom, UsdShade, Vt  # noqa: E402

from famc.decoder import decode  # noqa: E402
from famc.decoder.cli import main as decode_main  # noqa: E402
from famc.encoder.cli import main as encode_main  # noqa: E402
from famc.encoder.errors import InputError  # noqa: E402
from famc.encoder.formats import read_animation  # noqa: E402

NX, NY, FRAMES, START = 5, 4, 6, 101


def _grid() -> tuple[np.ndarray, list[int], list[int]]:
    """Points of a NX x NY grid, its faces: the first row as triangle pairs, the rest quads."""
    xs, ys = np.meshgrid(np.arange(NX, dtype=np.float64), np.arange(NY, dtype=np.float64))
    base = np.stack([xs.ravel(), ys.ravel(), np.zeros(NX * NY)], axis=1)
    counts, idx = [], []
    for j in range(NY - 1):
        for i in range(NX - 1):
            a = j * NX + i
            q = [a, a + 1, a + NX + 1, a + NX]
            if j == 0:
                counts += [3, 3]
                idx += [q[0], q[1], q[2], q[0], q[2], q[3]]
            else:
                counts.append(4)
                idx += q
    return base, counts, idx


def _wave(base: np.ndarray, t: int) -> np.ndarray:
    p = base.copy()
    p[:, 2] = 0.3 * np.sin(0.7 * p[:, 0] + 0.5 * t)
    return p.astype(np.float32)


def make_stage(path, *, times=None, left=False, st="faceVarying", materials=True,
               counts_change=False, points_change=False, start_end=True):
    """Write the test stage at ``path``; the keywords break or vary one thing each."""
    times = [START + t for t in range(FRAMES)] if times is None else times
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    if start_end:
        stage.SetStartTimeCode(times[0])
        stage.SetEndTimeCode(times[-1])
    UsdGeom.Xform.Define(stage, "/Root")
    mesh = UsdGeom.Mesh.Define(stage, "/Root/grid")
    base, counts, idx = _grid()
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(idx)
    if counts_change:                        # the first two triangles swap at the third sample
        mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray(idx), times[0])
        mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray(idx[3:6] + idx[:3] + idx[6:]), times[2])
    if left:
        mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
    for k, t in enumerate(times):
        p = _wave(base, k)
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p[:-1] if points_change and k == 3 else p), t)
    uv = (base[:, :2] / [NX - 1, NY - 1]).astype(np.float32)
    if st:
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, st)
        pv.Set(Vt.Vec2fArray.FromNumpy(uv))
        if st == "faceVarying":
            pv.SetIndices(Vt.IntArray(idx))
    if materials:
        P = len(counts)
        for name, faces in (("Skin", range(P // 2)), ("Cloth", range(P // 2, P))):
            material = UsdShade.Material.Define(stage, f"/Root/materials/{name}")
            subset = UsdGeom.Subset.CreateGeomSubset(mesh, name + "Faces", "face", list(faces),
                                                     "materialBind", "partition")
            UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(material)
    stage.Save()
    return path


def _corners(counts, idx) -> list[list[int]]:
    out, k = [], 0
    for c in counts:
        out.append(list(idx[k:k + c]))
        k += c
    return out


def _key(p: list[int]) -> tuple[int, ...]:
    """A polygon up to rotation of its corners (orientation kept)."""
    i = p.index(min(p))
    return tuple(p[i:] + p[:i])


def _surface_of(path) -> tuple[dict, dict, Usd.Stage]:
    """{polygon key: {vertex: uv}} and {polygon key: material name} of the file's first mesh."""
    stage = Usd.Stage.Open(str(path))
    mesh = next(UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    at = stage.GetStartTimeCode()
    polys = _corners(list(mesh.GetFaceVertexCountsAttr().Get(at)), list(mesh.GetFaceVertexIndicesAttr().Get(at)))
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    flat = np.asarray(st.ComputeFlattened(at)).reshape(-1, 2)
    uvs, k = {}, 0
    for p in polys:
        uvs[_key(p)] = {v: flat[k + j] for j, v in enumerate(p)}
        k += len(p)
    names = {}
    for subset in UsdGeom.Subset.GetGeomSubsets(mesh, "face", "materialBind"):
        bound = UsdShade.MaterialBindingAPI(subset.GetPrim()).GetDirectBinding().GetMaterialPath().name
        for f in subset.GetIndicesAttr().Get():
            names[_key(polys[f])] = bound
    return uvs, names, stage


@pytest.fixture(scope="module")
def coded(tmp_path_factory):
    """The test stage, its stream (famc-encode) and the decoded .usdc (famc-decode)."""
    d = tmp_path_factory.mktemp("usd")
    src = make_stage(d / "in.usda")
    assert encode_main(["-q", "-i", str(src), "-b", str(d / "s.famc")]) == 0
    assert decode_main(["-q", "-b", str(d / "s.famc"), "-o", str(d / "out.usdc")]) == 0
    return src, (d / "s.famc").read_bytes(), d / "out.usdc"


def test_round_trip_keeps_polygons_uvs_materials_timing_and_positions(coded):
    src, data, out = coded
    uv_in, mat_in, stage_in = _surface_of(src)
    uv_out, mat_out, stage = _surface_of(out)
    assert sorted(uv_out) == sorted(uv_in)                    # same polygons, same orientation
    for key, corners in uv_in.items():
        for v, uv in corners.items():
            assert np.abs(uv_out[key][v] - uv).max() <= 1e-4
    assert mat_out == mat_in and set(mat_in.values()) == {"Skin", "Cloth"}
    assert stage.GetTimeCodesPerSecond() == 24 and stage.GetFramesPerSecond() == 24
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, FRAMES - 1)   # the stream's numbers
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0   # the same size as the GLB and OBJ in Blender
    points = UsdGeom.Mesh(stage.GetPrimAtPath("/famc/mesh")).GetPointsAttr()
    assert points.GetTimeSamples() == list(range(FRAMES))
    decoded = decode(data).frames
    got = np.stack([np.asarray(points.Get(t)) for t in range(FRAMES)])
    assert np.array_equal(got, decoded)                       # the decoder's output, bit for bit
    original = np.stack([_wave(_grid()[0], t) for t in range(FRAMES)])
    diagonal = np.linalg.norm(original.max(axis=(0, 1)) - original.min(axis=(0, 1)))
    assert np.abs(got - original).max() < 2e-3 * diagonal
    extent = UsdGeom.Mesh(stage.GetPrimAtPath("/famc/mesh")).GetExtentAttr()
    assert np.array_equal(np.asarray(extent.Get(3)), np.stack([got[3].min(0), got[3].max(0)]))


def test_decoded_usd_reads_back_as_the_same_animation(coded, tmp_path):
    """famc's own reader on famc's output: rate, frames and surface come back (and --frames keeps numbers)."""
    _, data, out = coded
    anim = read_animation(out)
    assert anim.fps == 24 and anim.start_frame == 0 and anim.source.endswith(":/famc/mesh")
    assert np.array_equal(anim.frames, decode(data).frames.astype(np.float64))
    part = tmp_path / "part.usda"
    assert decode_main(["-q", "-b", str(coded[0].with_name("s.famc")), "-o", str(part), "--frames", "2:5"]) == 0
    stage = Usd.Stage.Open(str(part))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (2, 4)
    assert read_animation(part).start_frame == 2


def test_reader_takes_rate_start_and_surface(tmp_path):
    anim = read_animation(make_stage(tmp_path / "a.usda"))
    assert anim.fps == 24 and anim.start_frame == START and anim.frames.shape == (FRAMES, NX * NY, 3)
    s = anim.surface
    assert s.materials == ["Skin", "Cloth"] and s.polygons.count == 16
    _, counts, idx = _grid()
    assert s.polygons.to_lists() == _corners(counts, idx)
    half = read_animation(make_stage(tmp_path / "b.usda", times=[0, 2, 4, 6]))
    assert half.fps == 12 and half.start_frame == 0           # 24 time codes/s, a sample every 2


def test_left_handed_faces_are_reversed_with_their_uvs(tmp_path):
    right = read_animation(make_stage(tmp_path / "r.usda")).surface
    left = read_animation(make_stage(tmp_path / "l.usda", left=True)).surface
    for pr, pl in zip(right.polygons.to_lists(), left.polygons.to_lists()):
        assert pl == [pr[0]] + pr[:0:-1]
    uv = lambda s: s.texcoords[s.corner_texcoords]             # noqa: E731
    lists = right.polygons.to_lists()
    by_vertex = {v: uv(right)[k] for k, v in enumerate(np.concatenate(lists))}
    assert all(np.array_equal(u, by_vertex[v]) for u, v in zip(uv(left), left.polygons.corners))


def test_vertex_interpolated_st_becomes_per_corner(tmp_path):
    fv = read_animation(make_stage(tmp_path / "fv.usda")).surface
    vx = read_animation(make_stage(tmp_path / "vx.usda", st="vertex")).surface
    assert np.array_equal(fv.texcoords[fv.corner_texcoords], vx.texcoords[vx.corner_texcoords])


def test_static_mesh_is_one_frame(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "s.usda"))
    mesh = UsdGeom.Mesh.Define(stage, "/tri")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    stage.Save()
    anim = read_animation(tmp_path / "s.usda")
    assert anim.frames.shape == (1, 3, 3) and anim.fps is None and anim.surface is None


def test_samples_outside_the_time_range_are_not_frames(tmp_path):
    path = make_stage(tmp_path / "r.usda", materials=False)
    stage = Usd.Stage.Open(str(path))
    stage.SetEndTimeCode(START + 3)
    stage.Save()
    assert read_animation(path).n_frames == 4


@pytest.mark.parametrize("kind, message", [
    ("uneven", "not evenly spaced"),
    ("topology", "faceVertexIndices changes at time 103"),
    ("vertices", "vertices at time 104"),
    ("prim", "/Root is a Xform prim, not a Mesh; the stage's meshes: /Root/grid"),
])
def test_refusals_are_one_line(tmp_path, kind, message):
    options = {"uneven": {"times": [1, 2, 4]}, "topology": {"counts_change": True},
               "vertices": {"points_change": True}}.get(kind, {})
    path = make_stage(tmp_path / "x.usda", **options)
    with pytest.raises(InputError, match=message) as err:
        read_animation(path, usd_prim="/Root" if kind == "prim" else None)
    assert "\n" not in str(err.value)


def test_no_mesh_is_refused_by_famc_encode(tmp_path, capsys):
    stage = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    UsdGeom.Xform.Define(stage, "/Root")
    stage.Save()
    assert encode_main(["-i", str(tmp_path / "empty.usda"), "-b", str(tmp_path / "x.famc")]) == 1
    err = capsys.readouterr().err.strip()
    assert "the stage has no UsdGeomMesh prim" in err and "\n" not in err
    assert not (tmp_path / "x.famc").exists()


def test_without_usd_core_both_ways_name_the_extra(tmp_path, monkeypatch, coded):
    monkeypatch.setitem(sys.modules, "pxr", None)          # import pxr now raises ImportError
    with pytest.raises(InputError, match=r"pip install 'famc\[usd\]'"):
        read_animation(coded[0])
    from famc.decoder.formats import output_files
    from famc.bitstream.fileio import OutputError
    with pytest.raises(OutputError, match=r"pip install 'famc\[usd\]'"):
        output_files(tmp_path / "x.usdc", 3)


def test_writer_keeps_material_names_and_faces_without_one(tmp_path):
    """Names that are no USD identifiers come back through displayName; -1 faces stay without."""
    from famc.bitstream.surface import Polygons, Surface
    from famc.decoder.formats import write_animation
    polygons = Polygons.from_lists([[0, 1, 2, 3], [1, 4, 2], [2, 4, 5]])
    surface = Surface(polygons, materials=["Material.001", "Material_001"],
                      face_materials=np.array([0, -1, 1]))
    frames = np.random.default_rng(1).random((2, 6, 3)).astype(np.float32)
    out = tmp_path / "m.usda"
    assert write_animation(out, frames, polygons.fans()[0], fps=30, surface=surface) == [str(out)]
    back = read_animation(out)
    assert back.surface.materials == surface.materials
    assert back.surface.face_materials.tolist() == [0, -1, 1]
    assert back.fps == 30 and np.array_equal(back.frames, frames)
    assert not [p for p in tmp_path.iterdir() if p.name != "m.usda"]     # no temporary left


def test_usd_prim_with_another_input_is_refused(tmp_path):
    from famc.encoder.errors import OptionError
    obj = tmp_path / "t.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(OptionError, match="is not a USD file"):
        read_animation(obj, usd_prim="/mesh")


def test_a_file_usd_cannot_open_is_one_line(tmp_path):
    bad = tmp_path / "bad.usda"
    bad.write_text("not a layer\n")
    with pytest.raises(InputError, match=r"bad.usda: USD cannot open it: Failed to open layer") as err:
        read_animation(bad)
    assert "pxrInternal" not in str(err.value)


def _skinned_stage(path):
    """Two quads on a two-joint skeleton; joint b (pivot (0, 1, 0)) turns 20 t degrees about z at
    time t = 1..4; the skeleton is moved by (0, 0, 2) and the mesh by (5, 0, 0)."""
    from pxr import Gf, UsdSkel
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(4)
    UsdSkel.Root.Define(stage, "/Root")
    skel = UsdSkel.Skeleton.Define(stage, "/Root/skel")
    skel.CreateJointsAttr(["a", "a/b"])
    pose = Vt.Matrix4dArray([Gf.Matrix4d(1), Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 1, 0))])
    skel.CreateBindTransformsAttr(pose)
    skel.CreateRestTransformsAttr(pose)
    skel.AddTranslateOp().Set(Gf.Vec3d(0, 0, 2))
    anim = UsdSkel.Animation.Define(stage, "/Root/skel/anim")
    anim.CreateJointsAttr(["a", "a/b"])
    anim.CreateTranslationsAttr(Vt.Vec3fArray([(0, 0, 0), (0, 1, 0)]))
    anim.CreateScalesAttr(Vt.Vec3hArray([(1, 1, 1), (1, 1, 1)]))
    for t in range(1, 5):
        turn = Gf.Quatf(Gf.Rotation(Gf.Vec3d(0, 0, 1), 20 * t).GetQuat())
        anim.GetRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(1), turn]), t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    mesh = UsdGeom.Mesh.Define(stage, "/Root/mesh")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), (0, 2, 0), (1, 2, 0)])
    mesh.CreateFaceVertexCountsAttr([4, 4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 3, 2, 2, 3, 5, 4])
    mesh.AddTranslateOp().Set(Gf.Vec3d(5, 0, 0))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointIndicesPrimvar(False, 1).Set([0, 0, 0, 0, 1, 1])
    binding.CreateJointWeightsPrimvar(False, 1).Set([1.0] * 6)
    stage.Save()
    return path


def test_usdskel_skinning_is_evaluated_per_frame_in_the_mesh_space(tmp_path):
    from pxr import Gf, UsdSkel
    path = _skinned_stage(tmp_path / "skin.usda")
    anim = read_animation(path)
    assert anim.frames.shape == (4, 6, 3) and anim.start_frame == 1 and anim.fps == 24
    theta = np.radians(20 * np.arange(1, 5))
    by_hand = np.stack([-np.sin(theta), 1 + np.cos(theta), np.zeros(4)], axis=1) + [-5, 0, 2]
    assert np.abs(anim.frames[:, 4] - by_hand).max() < 1e-6
    assert np.abs(anim.frames[:, 0] - [-5, 0, 2]).max() < 1e-6             # joint a does not move
    stage = Usd.Stage.Open(str(path))                       # USD's own baking agrees
    assert UsdSkel.BakeSkinning(UsdSkel.Root(stage.GetPrimAtPath("/Root")), Gf.Interval(1, 4))
    points = UsdGeom.Mesh(stage.GetPrimAtPath("/Root/mesh")).GetPointsAttr()
    baked = np.stack([np.asarray(points.Get(t)) for t in range(1, 5)])
    assert np.abs(anim.frames - baked).max() < 1e-6
