"""glTF 2.0 binary export of decoded animations: structure, bounds, and the frames it plays back."""
from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from famc.bitstream.fileio import OutputError
from famc.decoder.formats import write_animation
from famc.decoder.formats.gltf import GLB_MAGIC, build_glb
from famc.encoder.samples import make_sample

_SIZES = {5126: 4, 5125: 4, 5123: 2, 5121: 1}
_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def parse_glb(data: bytes) -> tuple[dict, bytes]:
    """Check the GLB container (header, chunk order, alignment); return (json, bin chunk)."""
    magic, version, length = struct.unpack_from("<III", data, 0)
    assert (magic, version, length) == (GLB_MAGIC, 2, len(data))
    jlen, jtype = struct.unpack_from("<II", data, 12)
    assert jtype == 0x4E4F534A and jlen % 4 == 0
    gltf = json.loads(data[20:20 + jlen])
    blen, btype = struct.unpack_from("<II", data, 20 + jlen)
    assert btype == 0x004E4942 and blen % 4 == 0 and 28 + jlen + blen == len(data)
    return gltf, data[28 + jlen:]


def accessor(gltf: dict, blob: bytes, index: int) -> np.ndarray:
    """An accessor's data, after checking it lies inside its bufferView and the buffer."""
    acc = gltf["accessors"][index]
    view = gltf["bufferViews"][acc["bufferView"]]
    n = _COMPONENTS[acc["type"]]
    size = _SIZES[acc["componentType"]] * n * acc["count"]
    offset = acc.get("byteOffset", 0)
    assert offset + size <= view["byteLength"]
    assert view["byteOffset"] + view["byteLength"] <= gltf["buffers"][0]["byteLength"] <= len(blob)
    assert view["byteOffset"] % 4 == 0
    dtype = {5126: "<f4", 5125: "<u4"}[acc["componentType"]]
    arr = np.frombuffer(blob, dtype=dtype, count=n * acc["count"], offset=view["byteOffset"] + offset)
    return arr.reshape(acc["count"], n) if n > 1 else arr


def play(gltf: dict, blob: bytes, key: int) -> np.ndarray:
    """The positions a viewer shows at sampler key ``key``: base + Σ weight · target."""
    prim = gltf["meshes"][0]["primitives"][0]
    base = accessor(gltf, blob, prim["attributes"]["POSITION"]).astype(np.float64)
    if "animations" not in gltf:
        return base
    sampler = gltf["animations"][0]["samplers"][0]
    T = len(prim["targets"])
    w = accessor(gltf, blob, sampler["output"]).reshape(-1, T)[key]
    for t, weight in enumerate(w):
        if weight:
            base = base + weight * accessor(gltf, blob, prim["targets"][t]["POSITION"])
    return base


def test_structure_and_playback():
    s = make_sample("articulated_chain", segments=2, around=6, along=9, frames=7)
    F, V, _ = s.frames.shape
    gltf, blob = parse_glb(build_glb(s.frames, s.faces, fps=30.0))
    assert gltf["asset"]["version"] == "2.0"
    assert gltf["nodes"][gltf["scenes"][gltf["scene"]]["nodes"][0]]["mesh"] == 0
    prim = gltf["meshes"][0]["primitives"][0]
    assert prim["mode"] == 4
    idx = accessor(gltf, blob, prim["indices"])
    assert idx.shape == (3 * len(s.faces),) and np.array_equal(idx.reshape(-1, 3), s.faces)
    pos = gltf["accessors"][prim["attributes"]["POSITION"]]
    assert pos["count"] == V and pos["type"] == "VEC3"
    assert len(prim["targets"]) == F - 1 == len(gltf["meshes"][0]["weights"])
    for acc in [pos] + [gltf["accessors"][t["POSITION"]] for t in prim["targets"]]:
        assert acc["count"] == V                     # every target has the base's vertex count
        data = accessor(gltf, blob, gltf["accessors"].index(acc))
        assert np.allclose(acc["min"], data.min(axis=0)) and np.allclose(acc["max"], data.max(axis=0))
    anim = gltf["animations"][0]
    sampler = anim["samplers"][anim["channels"][0]["sampler"]]
    assert anim["channels"][0]["target"] == {"node": 0, "path": "weights"}
    times = accessor(gltf, blob, sampler["input"])
    assert times.shape == (F,) and np.all(np.diff(times) > 0)
    assert np.allclose(times, np.arange(F) / 30.0)
    assert gltf["accessors"][sampler["input"]]["min"] == [0.0]
    # LINEAR weights: output has (targets) values per key.
    assert gltf["accessors"][sampler["output"]]["count"] == F * (F - 1)
    for t in range(F):
        assert np.allclose(play(gltf, blob, t), s.frames[t], atol=1e-5)


def test_single_frame_has_no_animation():
    s = make_sample("single_triangle", frames=2)
    gltf, blob = parse_glb(build_glb(s.frames[:1], s.faces))
    assert "animations" not in gltf and "targets" not in gltf["meshes"][0]["primitives"][0]
    assert np.allclose(play(gltf, blob, 0), s.frames[0])


def test_write_animation_dispatches_glb(tmp_path):
    s = make_sample("single_triangle", frames=5)
    out = tmp_path / "dec.glb"
    assert write_animation(out, s.frames, s.faces, fps=24.0) == [str(out)]
    gltf, blob = parse_glb(out.read_bytes())
    assert np.allclose(accessor(gltf, blob, gltf["animations"][0]["samplers"][0]["input"])[-1], 4 / 24)


def test_decoder_cli_writes_glb(tmp_path):
    from famc.decoder.cli import main
    from famc.encoder.pipeline import encode_animation
    s = make_sample("rigid_parts", parts=2, resolution=6, frames=6, seed=0)
    r = encode_animation(s.frames, s.faces)
    (tmp_path / "a.famc").write_bytes(r.data)
    assert main(["-b", str(tmp_path / "a.famc"), "-o", str(tmp_path / "a.glb")]) == 0
    gltf, blob = parse_glb((tmp_path / "a.glb").read_bytes())
    assert np.allclose(play(gltf, blob, 5), r.reconstruction[5], atol=1e-5)


def test_bad_input():
    with pytest.raises(OutputError):
        build_glb(np.zeros((2, 3, 2)), np.zeros((1, 3), dtype=int))
    with pytest.raises(OutputError):
        build_glb(np.zeros((2, 3, 3)), np.array([[0, 1, 3]]))
