"""Animated assets modelled, unwrapped and exported by Blender itself, for experiments/asset18_measure.py (issue 11).

Run with Blender's Python module (bpy, its own venv; famc is not needed)::

    /tmp/usd16_bpyvenv/bin/python experiments/asset18_blender.py [OUT_DIR]   # default /tmp/asset18

Every asset is built from script: a base mesh, Blender's Catmull-Clark
subdivision applied where named, a UV unwrap by Blender (Smart UV Project, or
seams marked + Unwrap), two materials, and an animation over FRAMES frames by
an armature (vertex groups of smooth weights along the bones) or by shape keys.

* ``suzanne``: Suzanne, subdivided once (all quads), bent and turned by a 3-bone armature;
* ``arm``: a 32-sided cylinder of 48 rings (quads, the two caps 32-gons as Blender's
  cylinder has them), seams along one side and round the caps, 2 bones (shoulder, elbow);
* ``blob``: a cube subdivided 4 times (a Catmull-Clark "character"), 3 animated shape keys;
* ``globe``: a UV sphere (quads, triangle fans at the poles: the mix), 2 bones.

For each NAME it writes to OUT_DIR:

1. ``NAME.glb``: ``export_scene.gltf`` (GLB, skin or morph targets, animation sampled
   at every frame; glTF splits the vertices at UV seams);
2. ``NAME.obj`` (+ ``.mtl``): ``wm.obj_export`` of the object at the first frame,
   polygons kept, UVs, materials, no normals, axes as Blender's (forward Y, up Z);
   ``NAME.pc2``: the depsgraph's evaluated vertex positions at every frame, in the
   mesh's vertex order (checked here against the OBJ's ``v`` lines);
3. ``NAME_tri.obj`` + the same ``NAME.pc2``: the welded triangle twin, the evaluated
   mesh triangulated by Blender's Triangulate modifier (BEAUTY for quads and n-gons),
   no UVs: the baseline.

Prints one line per asset (vertices, polygons by degree, UV islands, frames).
"""
from __future__ import annotations

import math
import os
import struct
import sys

import bpy  # noqa: I001 (bpy first: it puts bmesh on the path)
import bmesh
import numpy as np

FRAMES = 60


def _reset() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    s = bpy.context.scene
    s.frame_start, s.frame_end, s.render.fps = 1, FRAMES, 24


def _activate(obj) -> None:
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)


def _subdivide(obj, levels: int) -> None:
    """Apply a Catmull-Clark Subdivision Surface modifier (what a modeller does before rigging)."""
    _activate(obj)
    m = obj.modifiers.new("Subsurf", "SUBSURF")
    m.levels = m.render_levels = levels
    bpy.ops.object.modifier_apply(modifier=m.name)


def _smart_uv(obj) -> None:
    _activate(obj)
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.uv.smart_project(angle_limit=math.radians(66.0), island_margin=0.01)
    bpy.ops.object.mode_set(mode="OBJECT")


def _seam_unwrap(obj, is_seam) -> None:
    """Mark the edges ``is_seam(co_a, co_b)`` says as seams, then Unwrap (angle based)."""
    _activate(obj)
    bpy.ops.object.mode_set(mode="EDIT")
    bm = bmesh.from_edit_mesh(obj.data)
    for e in bm.edges:
        e.seam = bool(is_seam(e.verts[0].co, e.verts[1].co))
    bmesh.update_edit_mesh(obj.data)
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.uv.unwrap(method="ANGLE_BASED", margin=0.01)
    bpy.ops.object.mode_set(mode="OBJECT")


def _materials(obj, second) -> None:
    """Two materials; polygon p gets the second when ``second(centre)``."""
    for name in ("Skin", "Cloth"):
        obj.data.materials.append(bpy.data.materials.new(name))
    for p in obj.data.polygons:
        p.material_index = 1 if second(p.center) else 0


def _rig(obj, joints: list[tuple[float, float, float]], keys: dict[int, list[tuple[float, float, float]]]):
    """A bone chain through ``joints`` with smooth weights along it; ``keys``: frame -> per-bone XYZ Euler."""
    arm = bpy.data.objects.new(obj.name + "_rig", bpy.data.armatures.new(obj.name + "_rig"))
    bpy.context.scene.collection.objects.link(arm)
    _activate(arm)
    bpy.ops.object.mode_set(mode="EDIT")
    bones = []
    for i in range(len(joints) - 1):
        b = arm.data.edit_bones.new(f"b{i}")
        b.head, b.tail = joints[i], joints[i + 1]
        if bones:
            b.parent, b.use_connect = bones[-1], True
        bones.append(b)
    bpy.ops.object.mode_set(mode="OBJECT")
    # Weights: each vertex's projection on the chain, blended over a quarter bone around each joint.
    co = np.array([v.co[:] for v in obj.data.vertices])
    J = np.array(joints, dtype=np.float64)
    n = len(J) - 1
    axis = J[-1] - J[0]
    t = (co - J[0]) @ axis / (axis @ axis)                  # 0..1 along the chain
    bounds = ((J - J[0]) @ axis / (axis @ axis))
    w = np.zeros((len(co), n))
    for i in range(n):
        lo, hi = bounds[i], bounds[i + 1]
        width = 0.25 * (hi - lo)
        up = np.clip((t - lo + width) / (2 * width), 0, 1) if i else np.ones(len(co))
        down = np.clip((hi + width - t) / (2 * width), 0, 1) if i < n - 1 else np.ones(len(co))
        w[:, i] = np.minimum(up, down)
    w /= np.maximum(w.sum(axis=1, keepdims=True), 1e-9)
    for i in range(n):
        g = obj.vertex_groups.new(name=f"b{i}")
        for v in np.nonzero(w[:, i] > 1e-4)[0]:
            g.add([int(v)], float(w[v, i]), "REPLACE")
    mod = obj.modifiers.new("Armature", "ARMATURE")
    mod.object = arm
    obj.parent = arm
    for frame, rots in keys.items():
        for i, r in enumerate(rots):
            pb = arm.pose.bones[f"b{i}"]
            pb.rotation_mode = "XYZ"
            pb.rotation_euler = [math.radians(a) for a in r]
            pb.keyframe_insert("rotation_euler", frame=frame)
    return arm


def _suzanne():
    bpy.ops.mesh.primitive_monkey_add(size=2.0)
    obj = bpy.context.active_object
    obj.name = "suzanne"
    _subdivide(obj, 1)
    _smart_uv(obj)
    _materials(obj, lambda c: c.z < -0.2)
    _rig(obj, [(0, 0, -1.2), (0, 0, -0.3), (0, 0, 0.4), (0, 0, 1.2)],
         {1: [(0, 0, 0)] * 3, 20: [(25, 0, 10), (20, 10, 0), (15, 0, -20)],
          40: [(-20, 5, -15), (-25, -10, 5), (-10, 0, 25)], FRAMES: [(0, 0, 0)] * 3})
    return obj


def _arm():
    seg, rings, radius, length = 32, 48, 0.35, 4.0
    verts, faces = [], []
    for r in range(rings + 1):
        z = length * r / rings
        for s in range(seg):
            a = 2 * math.pi * s / seg
            verts.append((radius * math.cos(a), radius * math.sin(a), z))
    for r in range(rings):
        for s in range(seg):
            a, b = r * seg + s, r * seg + (s + 1) % seg
            faces.append((a, b, b + seg, a + seg))
    faces.append(tuple(reversed(range(seg))))                          # bottom cap, a 32-gon
    faces.append(tuple(rings * seg + s for s in range(seg)))          # top cap
    me = bpy.data.meshes.new("arm")
    me.from_pydata(verts, [], faces)
    obj = bpy.data.objects.new("arm", me)
    bpy.context.scene.collection.objects.link(obj)
    # Seams: the line at angle 0 along the arm, and both cap rims (the caps become their own islands).
    def seam(p, q):
        along = abs(p.y) < 1e-6 and p.x > 0 and abs(q.y) < 1e-6 and q.x > 0
        rim = (abs(p.z) < 1e-6 and abs(q.z) < 1e-6) or (abs(p.z - length) < 1e-6 and abs(q.z - length) < 1e-6)
        return along or rim
    _seam_unwrap(obj, seam)
    _materials(obj, lambda c: c.z > length / 2)
    _rig(obj, [(0, 0, 0), (0, 0, 2.0), (0, 0, length)],
         {1: [(0, 0, 0), (0, 0, 0)], 25: [(30, 0, 20), (70, 0, 0)], 45: [(-15, 20, -10), (10, 30, 0)],
          FRAMES: [(0, 0, 0), (0, 0, 0)]})
    return obj


def _blob():
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    obj = bpy.context.active_object
    obj.name = "blob"
    _subdivide(obj, 4)
    _smart_uv(obj)
    _materials(obj, lambda c: c.z < -0.3)
    basis = obj.shape_key_add(name="Basis")
    co = np.array([v.co[:] for v in obj.data.vertices])
    shapes = {
        "squash": co * np.array([1.25, 1.25, 0.65]),
        "twist": np.stack([co[:, 0] * np.cos(co[:, 2]) - co[:, 1] * np.sin(co[:, 2]),
                           co[:, 0] * np.sin(co[:, 2]) + co[:, 1] * np.cos(co[:, 2]), co[:, 2]], 1),
        "bulge": co + 0.4 * np.exp(-((co[:, 0] - 0.8) ** 2 + co[:, 2] ** 2) * 3)[:, None] * np.array([1, 0, 0]),
    }
    for name, p in shapes.items():
        k = obj.shape_key_add(name=name, from_mix=False)
        for i, v in enumerate(p):
            k.data[i].co = v
    keys = obj.data.shape_keys.key_blocks
    for frame, vals in {1: (0, 0, 0), 15: (1, 0, 0.3), 30: (0.2, 1, 0), 45: (0, 0.4, 1), FRAMES: (0, 0, 0)}.items():
        for name, val in zip(shapes, vals):
            keys[name].value = val
            keys[name].keyframe_insert("value", frame=frame)
    del basis
    return obj


def _globe():
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=32, radius=1.0)
    obj = bpy.context.active_object
    obj.name = "globe"
    _smart_uv(obj)
    _materials(obj, lambda c: c.x > 0.3)
    _rig(obj, [(0, 0, -1.0), (0, 0, 0.0), (0, 0, 1.0)],
         {1: [(0, 0, 0), (0, 0, 0)], 20: [(0, 35, 0), (40, 0, 30)], 40: [(20, -20, 0), (-30, 10, 0)],
          FRAMES: [(0, 0, 0), (0, 0, 0)]})
    return obj


def _positions(obj, frame: int) -> np.ndarray:
    """The evaluated (deformed) vertices in world space at ``frame`` (the OBJ exporter writes world space)."""
    bpy.context.scene.frame_set(frame)
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    me = ev.to_mesh()
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    m = np.array(ev.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


def _write_pc2(path: str, frames: np.ndarray) -> None:
    with open(path, "wb") as f:
        f.write(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, frames.shape[1], 1.0, 1.0, frames.shape[0]))
        f.write(frames.astype("<f4").tobytes())


def _obj_vertices(path: str) -> np.ndarray:
    with open(path) as f:
        return np.array([[float(x) for x in line.split()[1:4]] for line in f if line.startswith("v ")])


def _triangle_twin(obj, path: str, frames: np.ndarray) -> int:
    """Blender's own triangulation (Triangulate modifier, BEAUTY) of the evaluated mesh at frame 1, no UVs."""
    _activate(obj)
    tri = obj.modifiers.new("Triangulate", "TRIANGULATE")
    tri.quad_method, tri.ngon_method = "BEAUTY", "BEAUTY"
    bpy.context.scene.frame_set(1)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    me = ev.to_mesh()
    assert len(me.vertices) == frames.shape[1], "the Triangulate modifier changed the vertex count"
    faces = [tuple(p.vertices) for p in me.polygons]
    ev.to_mesh_clear()
    obj.modifiers.remove(tri)
    assert all(len(f) == 3 for f in faces)
    with open(path + ".tmp", "w") as f:
        f.write("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in frames[0]))
        f.write("".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    os.replace(path + ".tmp", path)
    return len(faces)


def export(obj, out: str) -> None:
    name = obj.name
    base = os.path.join(out, name)
    frames = np.stack([_positions(obj, k) for k in range(1, FRAMES + 1)])
    _write_pc2(base + ".pc2", frames)
    bpy.context.scene.frame_set(1)
    _activate(obj)
    bpy.ops.wm.obj_export(filepath=base + ".obj", export_selected_objects=True, apply_modifiers=True,
                          export_uv=True, export_normals=False, export_materials=True,
                          export_triangulated_mesh=False, forward_axis="Y", up_axis="Z")
    gap = np.abs(_obj_vertices(base + ".obj") - frames[0]).max()
    assert gap < 2e-6 * max(1.0, np.abs(frames).max()), f"{name}: OBJ v lines are not PC2 frame 0 ({gap})"
    triangles = _triangle_twin(obj, base + "_tri.obj", frames)
    # glTF: select the mesh and its armature; animation sampled at every frame.
    _activate(obj)
    if obj.parent is not None:
        obj.parent.select_set(True)
    bpy.ops.export_scene.gltf(filepath=base + ".glb", export_format="GLB", use_selection=True,
                              export_animations=True, export_force_sampling=True, export_frame_step=1,
                              export_morph=True, export_skins=True, export_apply=False,
                              export_normals=False, export_texcoords=True, export_materials="EXPORT")
    me = obj.data
    degrees = np.bincount([len(p.vertices) for p in me.polygons])
    deg = ", ".join(f"{d}-gons {n}" for d, n in enumerate(degrees) if n)
    uv = np.empty(len(me.loops) * 2)
    me.uv_layers.active.data.foreach_get("uv", uv)
    corners = {(v, round(a, 6), round(b, 6)) for v, a, b in
               zip((l.vertex_index for l in me.loops), uv[0::2], uv[1::2])}
    print(f"{name}: {len(me.vertices)} vertices, {len(me.polygons)} polygons ({deg}), "
          f"{len(corners)} (vertex, uv) pairs = glTF vertices, {triangles} twin triangles, {FRAMES} frames; "
          f"OBJ v = PC2 frame 0 within {gap:.1e}", flush=True)


def main() -> int:
    out = sys.argv[1] if len(sys.argv) > 1 else "/tmp/asset18"
    os.makedirs(out, exist_ok=True)
    names = sys.argv[2:] or ["suzanne", "arm", "blob", "globe"]
    for name in names:
        _reset()
        export({"suzanne": _suzanne, "arm": _arm, "blob": _blob, "globe": _globe}[name](), out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
