"""famc's GLB output through the Khronos glTF validator (npm ``gltf-validator``): 0 errors, 0 warnings;
and its ``EXT_meshopt_compression`` views through meshoptimizer's own decoder (npm ``meshoptimizer``).

Both are JavaScript libraries; the tests run them with node on GLBs written
to a temporary folder.  They are taken from ``.cache/node`` (where
``.ci/run`` installs them), installed there with npm when missing, and the
tests skip only when node or npm is not on the PATH.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from famc.decoder.formats.gltf import build_glb, stream_max_error

_ROOT = Path(__file__).resolve().parent.parent
_PREFIX = Path(os.environ.get("FAMC_NODE_PREFIX", _ROOT / ".cache" / "node"))
_PACKAGE = _PREFIX / "node_modules" / "gltf-validator"
_MESHOPT = _PREFIX / "node_modules" / "meshoptimizer"

# One node process validates every file given; it prints one JSON report per file.
_SCRIPT = """
const fs = require('fs');
const validator = require(process.argv[2]);
(async () => {
  const reports = [];
  for (const file of process.argv.slice(3)) {
    const r = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)),
                                            {uri: file, maxIssues: 0, writeTimestamp: false});
    reports.push({file: file, version: validator.version(), issues: r.issues});
  }
  console.log(JSON.stringify(reports));
})().catch((e) => { console.error(String(e)); process.exit(1); });
"""


# meshoptimizer's decoder (what three.js's GLTFLoader.setMeshoptDecoder takes) on every compressed view.
_MESHOPT_SCRIPT = """
import fs from 'fs';
const { MeshoptDecoder } = await import(process.argv[2] + '/meshopt_decoder.mjs');
await MeshoptDecoder.ready;
const data = fs.readFileSync(process.argv[3]);
const jlen = data.readUInt32LE(12);
const gltf = JSON.parse(data.subarray(20, 20 + jlen).toString());
const bin = data.subarray(28 + jlen);
const out = {};
gltf.bufferViews.forEach((view, i) => {
  const e = (view.extensions || {}).EXT_meshopt_compression;
  if (!e) return;
  const dst = new Uint8Array(e.count * e.byteStride);
  MeshoptDecoder.decodeGltfBuffer(dst, e.count, e.byteStride,
                                  bin.subarray(e.byteOffset || 0, (e.byteOffset || 0) + e.byteLength), e.mode, e.filter);
  out[i] = Buffer.from(dst).toString('base64');
});
console.log(JSON.stringify(out));
"""


def _node() -> str:
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not on the PATH: the Khronos glTF validator and meshoptimizer are JavaScript libraries")
    return node


def _install(package: Path) -> None:
    """``npm install`` the package into ``.cache/node`` unless it is there."""
    if package.is_dir():
        return
    npm = shutil.which("npm")
    if npm is None:
        pytest.skip(f"npm is not on the PATH: cannot install {package.name} (npm install {package.name})")
    _PREFIX.mkdir(parents=True, exist_ok=True)
    done = subprocess.run([npm, "install", "--no-audit", "--no-fund", "--prefix", str(_PREFIX), package.name],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and package.is_dir(), f"npm install {package.name} failed:\n{done.stderr}"


@pytest.fixture(scope="module")
def validate(tmp_path_factory):
    """``validate({name: glb_bytes}) -> {name: issues}`` through one node run."""
    node = _node()
    _install(_PACKAGE)
    folder = tmp_path_factory.mktemp("gltf_validator")
    script = folder / "validate.js"
    script.write_text(_SCRIPT)

    def run(files: dict[str, bytes]) -> dict[str, dict]:
        paths = []
        for name, data in files.items():
            (folder / name).write_bytes(data)
            paths.append(str(folder / name))
        done = subprocess.run([node, str(script), str(_PACKAGE), *paths], capture_output=True, text=True,
                              timeout=600)
        assert done.returncode == 0, done.stderr
        return {Path(r["file"]).name: r["issues"] for r in json.loads(done.stdout)}
    return run


def assert_clean(reports: dict[str, dict]) -> None:
    for name, issues in reports.items():
        bad = [m for m in issues["messages"] if m["severity"] <= 1]          # 0 error, 1 warning
        assert issues["numErrors"] == issues["numWarnings"] == 0, f"{name}: {json.dumps(bad, indent=1)}"


def _chain(frames: int):
    from famc.encoder.samples import make_sample
    s = make_sample("articulated_chain", segments=2, around=6, along=9, frames=frames)
    return s.frames.astype(np.float32), s.faces


def test_small_glbs_are_clean(validate):
    frames, faces = _chain(12)
    tol = 1e-3 * np.ptp(frames[0], axis=0).max()
    assert_clean(validate({
        "quantised.glb": build_glb(frames, faces, fps=24.0, max_error=tol),
        "fine.glb": build_glb(frames, faces, fps=24.0, max_error=1e-3 * tol),        # SHORT and FLOAT targets
        "float.glb": build_glb(frames, faces, fps=24.0, quantize=False),
        "still.glb": build_glb(np.repeat(frames[:1], 4, axis=0), faces),
        "one_frame.glb": build_glb(frames[:1], faces),
    }))


def test_long_animation_split_is_clean(validate):
    frames, faces = _chain(60)
    tol = 1e-3 * np.ptp(frames[0], axis=0).max()
    assert_clean(validate({
        "split_quantised.glb": build_glb(frames, faces, max_error=tol, max_targets=8),
        "split_float.glb": build_glb(frames, faces, quantize=False, max_targets=8),
    }))


def test_conformance_streams_are_clean(validate):
    """Every conformance stream as famc-decode writes it (grid bound, fps, no faces, one frame)."""
    from famc.conformance.runner import package_streams
    from famc.decoder.api import decode
    files = {}
    for path in sorted(package_streams().glob("*.famc")):
        data = path.read_bytes()
        anim = decode(data)
        files[path.stem + ".glb"] = build_glb(anim.frames, anim.faces, anim.fps, max_error=stream_max_error(data))
    assert len(files) >= 10
    assert_clean(validate(files))


def test_validator_sees_errors(validate):
    """A GLB with a wrong accessor bound is reported: the check is not vacuous."""
    frames, faces = _chain(5)
    data = bytearray(build_glb(frames, faces, quantize=False))
    at = data.index(b'"max":[') + len(b'"max":[')
    data[at] = ord("9") if data[at] != ord("9") else ord("8")
    (issues,) = validate({"broken.glb": bytes(data)}).values()
    assert issues["numErrors"] > 0


def test_real_animation_is_clean(validate):
    from conftest import shared_sequence

    from famc.encoder.formats import read_animation
    obj, pc2 = shared_sequence("horse-gallop")
    anim = read_animation(str(obj), str(pc2))
    frames = np.asarray(anim.frames, dtype=np.float32)
    tol = 0.5 * np.ptp(frames[0], axis=0).max() / (2 ** 12 - 1)           # half the qp-30 grid step
    assert_clean(validate({"horse.glb": build_glb(frames, anim.faces, max_error=tol)}))


def test_meshopt_glbs_are_clean(validate):
    """The validator checks the JSON of EXT_meshopt_compression files (not inside the compressed views)."""
    frames, faces = _chain(40)
    tol = 1e-3 * np.ptp(frames[0], axis=0).max()
    reports = validate({"meshopt.glb": build_glb(frames, faces, max_error=tol, max_targets=8, meshopt=True),
                        "meshopt_float.glb": build_glb(frames, faces, quantize=False, meshopt=True)})
    assert_clean(reports)
    for issues in reports.values():
        assert {m["code"] for m in issues["messages"]} <= {"UNSUPPORTED_EXTENSION"}


def test_meshopt_views_decode_with_meshoptimizer(tmp_path):
    """meshoptimizer's decoder gives back every compressed view byte for byte."""
    import base64

    from famc.decoder.formats.gltf_read import parse_glb
    node = _node()
    _install(_MESHOPT)
    script = tmp_path / "decode.mjs"
    script.write_text(_MESHOPT_SCRIPT)
    frames, faces = _chain(40)
    tol = 1e-3 * np.ptp(frames[0], axis=0).max()
    for options in ({"max_error": tol, "max_targets": 8}, {"max_error": 1e-3 * tol}, {"quantize": False}):
        plain = parse_glb(build_glb(frames, faces, **options))
        packed = build_glb(frames, faces, meshopt=True, **options)
        (tmp_path / "m.glb").write_bytes(packed)
        done = subprocess.run([node, str(script), str(_MESHOPT), str(tmp_path / "m.glb")], capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        decoded = {int(k): base64.b64decode(v) for k, v in json.loads(done.stdout).items()}
        assert decoded, "no view was compressed"
        for i, raw in decoded.items():
            view = plain[0]["bufferViews"][i]
            assert raw == plain[1][view["byteOffset"]:view["byteOffset"] + view["byteLength"]], f"view {i}"
