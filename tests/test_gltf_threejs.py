"""famc's GLB as three.js plays it: GLTFLoader (with its meshopt decoder) and AnimationMixer under node.

The script loads the file, sets the mixer to each key time and computes the
positions as three.js's morph shader does (base + Σ influence · target,
then the node's world matrix), for the one mesh whose world matrix is not
singular (the chunks not shown have scale 0).  npm ``three`` is taken from
``.cache/node`` (installed there when missing); skipped without node/npm.
"""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from famc.decoder.formats.gltf import build_glb

_SCRIPT = """
import fs from 'fs';
const root = process.argv[2];
const THREE = await import(root + '/build/three.module.js');
const { GLTFLoader } = await import(root + '/examples/jsm/loaders/GLTFLoader.js');
const { MeshoptDecoder } = await import(root + '/examples/jsm/libs/meshopt_decoder.module.js');
const data = fs.readFileSync(process.argv[3]);
const loader = new GLTFLoader();
loader.setMeshoptDecoder(MeshoptDecoder);
loader.parse(data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength), '', (gltf) => {
  const scene = gltf.scene, clip = gltf.animations[0];
  const mixer = new THREE.AnimationMixer(scene);
  const action = mixer.clipAction(clip);
  action.setLoop(THREE.LoopOnce);
  action.clampWhenFinished = true;
  action.play();
  const out = { duration: clip.duration, frames: [] };
  for (const t of JSON.parse(process.argv[4])) {
    mixer.setTime(t);
    scene.updateMatrixWorld(true);
    const shown = [];
    scene.traverse((o) => { if (o.isMesh && o.matrixWorld.determinant() !== 0) shown.push(o); });
    const mesh = shown[0], g = mesh.geometry, morphs = g.morphAttributes.position || [];
    const inf = mesh.morphTargetInfluences || [], v = new THREE.Vector3(), p = [];
    for (let i = 0; i < g.attributes.position.count; i++) {
      v.fromBufferAttribute(g.attributes.position, i);
      morphs.forEach((m, k) => { if (inf[k]) { v.x += m.getX(i) * inf[k]; v.y += m.getY(i) * inf[k]; v.z += m.getZ(i) * inf[k]; } });
      v.applyMatrix4(mesh.matrixWorld);
      p.push(v.x, v.y, v.z);
    }
    out.frames.push({ shown: shown.length, names: Object.keys(mesh.morphTargetDictionary || {}).length,
                      active: inf.filter((w) => w !== 0).length, positions: p });
  }
  console.log(JSON.stringify(out));
}, (e) => { console.error(String(e)); process.exit(1); });
"""


@pytest.fixture(scope="module")
def play(tmp_path_factory):
    """``play(glb, times) -> report`` through three.js."""
    from test_gltf_validator import _PREFIX, _install, _node
    node = _node()
    package = _PREFIX / "node_modules" / "three"
    _install(package)
    folder = tmp_path_factory.mktemp("threejs")
    script = folder / "play.mjs"
    script.write_text(_SCRIPT)

    def run(glb: bytes, times: list[float]) -> dict:
        (folder / "a.glb").write_bytes(glb)
        done = subprocess.run([node, str(script), str(package), str(folder / "a.glb"), json.dumps(times)],
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)
    return run


@pytest.mark.parametrize("options", [{}, {"meshopt": True}, {"quantize": False}], ids=["quantised", "meshopt", "float"])
def test_threejs_plays_every_frame(play, options):
    from famc.encoder.samples import make_sample
    s = make_sample("articulated_chain", segments=2, around=6, along=9, frames=40)
    frames = s.frames.astype(np.float32)
    tol = 1e-3 * np.ptp(frames[0], axis=0).max()
    fps = 20.0
    glb = build_glb(frames, s.faces, fps, max_error=tol, max_targets=8, **options)
    keys = (np.arange(len(frames)) / fps).astype(np.float32).astype(float)
    # At the clip's very end the mixer stops the action: read the last frame just before it.
    times = list(keys[:-1]) + [keys[-1] - 1e-6]
    report = play(glb, times)
    assert np.isclose(report["duration"], keys[-1])
    bound = 1.01 * tol if options.get("quantize", True) else 1e-5
    for k, frame in enumerate(report["frames"]):
        assert frame["shown"] == 1 and frame["names"] > 0 and frame["active"] <= 8
        p = np.asarray(frame["positions"]).reshape(-1, 3)
        assert np.abs(p - frames[k]).max() <= bound + (1e-3 * tol if k == len(frames) - 1 else 0), k
