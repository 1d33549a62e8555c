"""famc's glTF input against three.js: a random skinned and morphed rig, positions compared per frame.

Independent check of ``famc.encoder.formats.gltf_input`` (issue 16): the
script writes a GLB with a random chain of bones under a transformed
armature node (LINEAR rotations, CUBICSPLINE translations, STEP scales,
inverse bind matrices of the rest pose, 4 influences per vertex, two morph
targets with CUBICSPLINE weights), reads it with famc, and plays it with
three.js (``GLTFLoader``, ``AnimationMixer``, ``SkinnedMesh.getVertexPosition``,
which applies morph targets and the skin on the CPU as the shader does).
It prints the largest difference relative to the mesh's size at the key
times and at resampled times (``--fps``).  The skinned mesh node is left at
identity: three.js draws a skinned mesh through its node's world matrix
(``GLTFLoader`` binds the skeleton with the identity), where glTF 3.8.2 says
the skinned mesh node's transform is ignored.

    python experiments/gltf_input_threejs.py [THREE_PACKAGE_DIR] [SEED]

THREE_PACKAGE_DIR defaults to ``.cache/node/node_modules/three`` (what
``tests/test_gltf_threejs.py`` installs).
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_gltf_input import Writer  # noqa: E402  (the tests' minimal glTF writer)

from famc.encoder.formats.gltf_input import read_gltf  # noqa: E402

_SCRIPT = """
import fs from 'fs';
const root = process.argv[2];
const THREE = await import(root + '/build/three.module.js');
const { GLTFLoader } = await import(root + '/examples/jsm/loaders/GLTFLoader.js');
const data = fs.readFileSync(process.argv[3]);
new GLTFLoader().parse(data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength), '', (gltf) => {
  const scene = gltf.scene, mixer = new THREE.AnimationMixer(scene);
  const action = mixer.clipAction(gltf.animations[0]);
  action.setLoop(THREE.LoopOnce); action.clampWhenFinished = true; action.play();
  let mesh = null;
  scene.traverse((o) => { if (o.isSkinnedMesh && !mesh) mesh = o; });
  const out = [], v = new THREE.Vector3();
  for (const t of JSON.parse(process.argv[4])) {
    mixer.setTime(t); scene.updateMatrixWorld(true);
    const p = [];
    for (let i = 0; i < mesh.geometry.attributes.position.count; i++) {
      mesh.getVertexPosition(i, v); v.applyMatrix4(mesh.matrixWorld); p.push(v.x, v.y, v.z);
    }
    out.push(p);
  }
  console.log(JSON.stringify(out));
}, (e) => { console.error(String(e)); process.exit(1); });
"""


def _quat(axis: np.ndarray, angle: float) -> list[float]:
    axis = axis / np.linalg.norm(axis)
    return [*(axis * math.sin(angle / 2)), math.cos(angle / 2)]


def _trs(t, q, s) -> np.ndarray:
    x, y, z, w = q
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r * np.asarray(s), t
    return m


def rig(seed: int, bones: int = 5, vertices: int = 240, keys: int = 6) -> bytes:
    """The random rig's GLB (module docstring)."""
    rng = np.random.default_rng(seed)
    w = Writer()
    pos = np.column_stack([rng.uniform(-0.5, 0.5, vertices), rng.uniform(0, bones, vertices),
                           rng.uniform(-0.5, 0.5, vertices)])
    joints = np.argsort(rng.random((vertices, bones)), axis=1)[:, :4]     # 4 distinct bones each
    weights = rng.random((vertices, 4)) ** 2
    weights /= weights.sum(axis=1, keepdims=True)
    arm = ([0.3, -0.2, 0.1], _quat(np.array([1.0, 0.2, 0]), 0.4), [1.5, 1.5, 1.5])
    # Bones: node 1 + b, each a child of the previous one, one unit up; node 1 under the armature (0).
    rest = [([0, 0 if b == 0 else 1, 0], _quat(np.array([0, 0, 1.0]), 0.1 * b), [1, 1, 1]) for b in range(bones)]
    world, bind = _trs(*arm), []
    for b in range(bones):
        world = world @ _trs(*rest[b])
        bind.append(world)
    ibm = np.stack([np.linalg.inv(m) for m in bind]).transpose(0, 2, 1).reshape(bones, 16)
    times = w.accessor(np.arange(keys) / 10.0)
    samplers, channels = [], []

    def channel(node: int, path: str, values: np.ndarray, interp: str) -> None:
        samplers.append({"input": times, "output": w.accessor(values), "interpolation": interp})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})

    for b in range(bones):
        channel(1 + b, "rotation", np.array([_quat(rng.normal(size=3), rng.uniform(-1.2, 1.2))
                                             for _ in range(keys)]), "LINEAR")
    tangents = rng.normal(scale=0.5, size=(keys, 3, 3))
    tangents[:, 1] = np.asarray(rest[1][0]) + rng.normal(scale=0.2, size=(keys, 3))
    channel(2, "translation", tangents.reshape(-1, 3), "CUBICSPLINE")
    scales = rng.uniform(0.7, 1.3, size=(keys, 3))
    scales[-1] = scales[-2]            # three.js is read just before the end, where STEP holds key -2
    channel(3, "scale", scales, "STEP")
    morph = rng.normal(scale=0.3, size=(keys, 3, 2))
    morph[:, 1] = rng.uniform(0, 1, size=(keys, 2))
    channel(1 + bones, "weights", morph.reshape(-1), "CUBICSPLINE")
    targets = [{"POSITION": w.accessor(rng.normal(scale=0.1, size=(vertices, 3)))} for _ in range(2)]
    faces = np.arange(vertices - vertices % 3, dtype=np.uint16)
    w.doc.update(
        nodes=[{"translation": arm[0], "rotation": arm[1], "scale": arm[2], "children": [1]}]
        + [{"translation": rest[b][0], "rotation": rest[b][1], **({"children": [2 + b]} if b + 1 < bones else {})}
           for b in range(bones)] + [{"mesh": 0, "skin": 0}],
        meshes=[{"primitives": [{"attributes": {"POSITION": w.accessor(pos), "JOINTS_0": w.accessor(joints, "uint8"),
                                                "WEIGHTS_0": w.accessor(weights)},
                                 "indices": w.accessor(faces, "uint16"), "targets": targets}]}],
        skins=[{"joints": list(range(1, 1 + bones)), "inverseBindMatrices": w.accessor(ibm)}],
        scenes=[{"nodes": [0, 1 + bones]}], scene=0, animations=[{"samplers": samplers, "channels": channels}])
    return w.glb()


def main(argv: list[str]) -> None:
    three = Path(argv[1] if len(argv) > 1 else ".cache/node/node_modules/three").resolve()
    seed = int(argv[2]) if len(argv) > 2 else 1
    folder = Path(tempfile.mkdtemp())
    (folder / "rig.glb").write_bytes(rig(seed))
    (folder / "play.mjs").write_text(_SCRIPT)
    for fps in (None, 37.0):
        ours = read_gltf(str(folder / "rig.glb"), fps=fps)
        # At the keys: the file's float32 key times themselves (a STEP channel jumps exactly there).
        grid = np.arange(len(ours.frames)) / (10.0 if fps is None else fps)
        times = [float(t) for t in (grid.astype(np.float32) if fps is None else grid)]
        times[-1] -= 1e-9                  # the mixer stops a LoopOnce action at the very end
        done = subprocess.run(["node", str(folder / "play.mjs"), str(three), str(folder / "rig.glb"),
                               json.dumps(times)], capture_output=True, text=True, check=True)
        theirs = np.asarray(json.loads(done.stdout)).reshape(ours.frames.shape)
        size = float(np.ptp(ours.frames.reshape(-1, 3), axis=0).max())
        err = np.abs(theirs - ours.frames).max(axis=(1, 2)) / size
        print(f"seed {seed}, {'keys' if fps is None else f'{fps:g} fps'}: {len(times)} frames at "
              f"{ours.fps:g} fps, largest |three.js - famc| / size {err.max():.2e} (frame {int(err.argmax())})")


if __name__ == "__main__":
    main(sys.argv)
