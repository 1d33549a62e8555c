"""glTF 2.0 binary export of decoded animations: structure, bounds, error bound and the frames it plays back."""
from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from famc.bitstream.fileio import OutputError
from famc.decoder.formats import write_animation
from famc.decoder.formats.gltf import GLB_MAGIC, build_glb, default_max_error, stream_max_error
from famc.decoder.formats.gltf_read import parse_glb, positions, read_accessor, visible_nodes
from famc.encoder.samples import make_sample


def container(data: bytes) -> tuple[dict, bytes]:
    """Check the GLB container by hand (header, chunk order, alignment); return (json, bin chunk)."""
    magic, version, length = struct.unpack_from("<III", data, 0)
    assert (magic, version, length) == (GLB_MAGIC, 2, len(data))
    jlen, jtype = struct.unpack_from("<II", data, 12)
    assert jtype == 0x4E4F534A and jlen % 4 == 0
    gltf = json.loads(data[20:20 + jlen])
    blen, btype = struct.unpack_from("<II", data, 20 + jlen)
    assert btype == 0x004E4942 and blen % 4 == 0 and 28 + jlen + blen == len(data)
    return gltf, data[28 + jlen:]


def key_times(gltf: dict, blob: bytes) -> np.ndarray:
    """Every chunk's weight keys, in order, without the frame two chunks share."""
    anim = gltf["animations"][0]
    times = [read_accessor(gltf, blob, anim["samplers"][c["sampler"]]["input"])[:, 0]
             for c in anim["channels"] if c["target"]["path"] == "weights"]
    return np.unique(np.concatenate(times))


def worst_error(data: bytes, frames: np.ndarray, dtype: type = np.float64) -> float:
    """The largest coordinate difference between what the GLB shows at each key and ``frames``."""
    gltf, blob = parse_glb(data)
    if "animations" not in gltf:
        return float(np.abs(positions(gltf, blob, None, dtype) - frames[0]).max())
    times = key_times(gltf, blob)
    assert len(times) == len(frames)
    return max(float(np.abs(positions(gltf, blob, float(t), dtype) - frames[k]).max())
               for k, t in enumerate(times))


def active_targets(gltf: dict, blob: bytes) -> tuple[int, int]:
    """Most non-zero weights in one key row, and in the union of two neighbouring rows."""
    anim, one, two = gltf["animations"][0], 0, 0
    for c in anim["channels"]:
        if c["target"]["path"] == "weights":
            s = anim["samplers"][c["sampler"]]
            n = gltf["accessors"][s["input"]]["count"]
            w = read_accessor(gltf, blob, s["output"]).reshape(n, -1) != 0
            one = max(one, int(w.sum(axis=1).max()))
            two = max(two, int((w[1:] | w[:-1]).sum(axis=1).max()))
    return one, two


def chain(frames: int = 7):
    """A small bending tube, float32 like decoded frames (the bound is relative to those)."""
    s = make_sample("articulated_chain", segments=2, around=6, along=9, frames=frames)
    s.frames = s.frames.astype(np.float32)
    return s


def test_float_layout_structure_and_playback():
    s = chain()
    F, V, _ = s.frames.shape
    data = build_glb(s.frames, s.faces, fps=30.0, quantize=False)
    gltf, blob = container(data)
    assert gltf["asset"]["version"] == "2.0" and "extensionsUsed" not in gltf
    assert gltf["nodes"][gltf["scenes"][gltf["scene"]]["nodes"][0]]["mesh"] == 0
    prim = gltf["meshes"][0]["primitives"][0]
    assert prim["mode"] == 4
    idx = read_accessor(gltf, blob, prim["indices"])[:, 0]
    assert gltf["accessors"][prim["indices"]]["componentType"] == 5123      # V < 65535: uint16
    assert np.array_equal(idx.reshape(-1, 3), s.faces)
    assert len(prim["targets"]) == F - 1 == len(gltf["meshes"][0]["weights"])
    assert gltf["meshes"][0]["extras"]["targetNames"] == [f"frame_{t:04d}" for t in range(1, F)]
    for index in [prim["attributes"]["POSITION"]] + [t["POSITION"] for t in prim["targets"]]:
        acc, data_ = gltf["accessors"][index], read_accessor(gltf, blob, index)
        assert acc["count"] == V and acc["componentType"] == 5126
        assert acc["min"] == data_.min(axis=0).tolist() and acc["max"] == data_.max(axis=0).tolist()
    anim = gltf["animations"][0]
    sampler = anim["samplers"][anim["channels"][0]["sampler"]]
    assert anim["channels"][0]["target"] == {"node": 0, "path": "weights"}
    times = read_accessor(gltf, blob, sampler["input"])[:, 0]
    assert np.array_equal(times, (np.arange(F) / 30.0).astype(np.float32))
    assert gltf["accessors"][sampler["input"]]["min"] == [0.0]
    assert gltf["accessors"][sampler["output"]]["count"] == F * (F - 1)     # LINEAR: targets per key
    assert worst_error(data, s.frames) <= 1e-6 * np.abs(s.frames).max()


def test_quantised_error_bound_and_extension():
    s = chain(12)
    tol = 1e-3 * np.ptp(s.frames[0], axis=0).max()
    data = build_glb(s.frames, s.faces, fps=24.0, max_error=tol)
    gltf, blob = container(data)
    assert gltf["extensionsUsed"] == gltf["extensionsRequired"] == ["KHR_mesh_quantization"]
    node = gltf["nodes"][0]
    assert node["scale"] == [2 * tol] * 3                                    # the dequantisation
    types = {gltf["accessors"][t["POSITION"]]["componentType"] for t in gltf["meshes"][0]["primitives"][0]["targets"]}
    assert types <= {5120, 5122, 5126} and types & {5120, 5122}             # BYTE / SHORT, not normalised
    assert worst_error(data, s.frames) <= tol * (1 + 1e-9)                   # exact arithmetic
    assert worst_error(data, s.frames, np.float32) <= tol * 1.01             # what a GPU computes
    raw = parse_glb(build_glb(s.frames, s.faces, quantize=False))[1]
    assert len(blob) < 0.6 * len(raw)                        # the binary part (JSON dominates tiny meshes)


def test_quantised_is_linear_between_keys():
    s = chain(9)
    tol = 1e-3 * np.ptp(s.frames[0], axis=0).max()
    gltf, blob = parse_glb(build_glb(s.frames, s.faces, fps=10.0, max_error=tol))
    times = key_times(gltf, blob)
    for k in range(len(times) - 1):
        mid = positions(gltf, blob, float(times[k] + times[k + 1]) / 2)
        ends = positions(gltf, blob, float(times[k])), positions(gltf, blob, float(times[k + 1]))
        assert np.allclose(mid, (ends[0] + ends[1]) / 2, atol=1e-4 * tol)


def test_long_animation_is_split_into_chunks():
    s = chain(40)
    tol = 1e-3 * np.ptp(s.frames[0], axis=0).max()
    for quantize in (True, False):
        data = build_glb(s.frames, s.faces, fps=25.0, quantize=quantize, max_error=tol, max_targets=8)
        gltf, blob = parse_glb(data)
        counts = [len(m["primitives"][0]["targets"]) for m in gltf["meshes"]]
        assert len(counts) > 2 and max(counts) <= 8
        for m in gltf["meshes"]:
            assert len(m["extras"]["targetNames"]) == len(m["primitives"][0]["targets"])
        assert worst_error(data, s.frames) <= (tol * (1 + 1e-9) if quantize else 1e-5)
        times = key_times(gltf, blob)
        assert len(times) == 40 and np.isclose(times[-1], 39 / 25.0)       # the whole duration
        assert all(len(visible_nodes(gltf, blob, float(t))) == 1 for t in times)
        assert visible_nodes(gltf, blob, None) == [0]                        # still pose: the first chunk


def test_at_most_eight_active_targets():
    s = chain(30)
    tol = 1e-4 * np.ptp(s.frames[0], axis=0).max()
    gltf, blob = parse_glb(build_glb(s.frames, s.faces, max_error=tol))
    one, two = active_targets(gltf, blob)
    assert one <= 6 and two <= 8


def test_default_bound_and_stream_bound():
    s = chain()
    assert default_max_error(s.frames) == 2.0 ** -14 * np.ptp(s.frames[0], axis=0).max()
    data = build_glb(s.frames, s.faces)
    assert worst_error(data, s.frames) <= default_max_error(s.frames)
    from famc.encoder.pipeline import encode_animation
    r = encode_animation(s.frames, s.faces)
    step = 2 * stream_max_error(r.data)
    extent = np.ptp(r.reconstruction[0], axis=0).max()
    assert 0.99 * extent / (2 ** 12 - 1) < step < 1.01 * extent / (2 ** 12 - 1)    # qp 30: a 12-bit grid


def test_single_frame_has_no_animation():
    s = make_sample("single_triangle", frames=2)
    for quantize in (True, False):
        gltf, blob = container(build_glb(s.frames[:1], s.faces, quantize=quantize))
        assert "animations" not in gltf and "targets" not in gltf["meshes"][0]["primitives"][0]
        assert np.allclose(positions(gltf, blob, None), s.frames[0])


def test_still_frames_keep_one_zero_target_and_the_duration():
    s = chain(5)
    still = np.repeat(s.frames[:1], 5, axis=0)
    data = build_glb(still, s.faces, fps=10.0)
    gltf, blob = parse_glb(data)
    (target,) = gltf["meshes"][0]["primitives"][0]["targets"]
    assert not read_accessor(gltf, blob, target["POSITION"]).any()
    assert np.isclose(key_times(gltf, blob)[-1], 0.4) and worst_error(data, still) <= default_max_error(still)


def test_write_animation_dispatches_glb(tmp_path):
    s = make_sample("single_triangle", frames=5)
    out = tmp_path / "dec.glb"
    assert write_animation(out, s.frames, s.faces, fps=24.0) == [str(out)]
    gltf, blob = parse_glb(out.read_bytes())
    assert np.isclose(key_times(gltf, blob)[-1], 4 / 24)


def test_decoder_cli_writes_glb(tmp_path):
    from famc.decoder.cli import main
    from famc.encoder.pipeline import encode_animation
    s = make_sample("rigid_parts", parts=2, resolution=6, frames=6, seed=0)
    r = encode_animation(s.frames, s.faces)
    (tmp_path / "a.famc").write_bytes(r.data)
    tol = stream_max_error(r.data)
    assert main(["-b", str(tmp_path / "a.famc"), "-o", str(tmp_path / "a.glb")]) == 0
    assert main(["-b", str(tmp_path / "a.famc"), "-o", str(tmp_path / "f.glb"), "--gltf-float"]) == 0
    quant, raw = (tmp_path / "a.glb").read_bytes(), (tmp_path / "f.glb").read_bytes()
    assert "KHR_mesh_quantization" in parse_glb(quant)[0]["extensionsUsed"]
    assert "extensionsUsed" not in parse_glb(raw)[0]
    assert worst_error(quant, r.reconstruction) <= tol * (1 + 1e-9)
    assert worst_error(raw, r.reconstruction) <= 1e-5


def test_bad_input():
    with pytest.raises(OutputError):
        build_glb(np.zeros((2, 3, 2)), np.zeros((1, 3), dtype=int))
    with pytest.raises(OutputError):
        build_glb(np.zeros((2, 3, 3)), np.array([[0, 1, 3]]))
    with pytest.raises(OutputError):
        build_glb(np.full((2, 3, 3), np.nan), np.array([[0, 1, 2]]))
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(OutputError):
            build_glb(np.ones((2, 3, 3)), np.array([[0, 1, 2]]), max_error=bad)
    with pytest.raises(OutputError):
        build_glb(np.ones((2, 3, 3)), np.array([[0, 1, 2]]), max_targets=1)


@pytest.mark.parametrize("name", ["chicken", "cow", "dance", "horse-gallop"])
def test_real_animations_size_and_error(name):
    """On the test animations at half the qp-30 grid step: GLB <= 0.55 of the PC2, <= 0.30 with meshopt."""
    from conftest import shared_sequence

    from famc.encoder.formats import read_animation
    obj, pc2 = shared_sequence(name)
    anim = read_animation(str(obj), str(pc2))
    frames = np.asarray(anim.frames, dtype=np.float32)
    tol = 0.5 * np.ptp(frames[0], axis=0).max() / (2 ** 12 - 1)
    data = build_glb(frames, anim.faces, max_error=tol)
    assert len(data) <= 0.55 * pc2.stat().st_size
    assert len(build_glb(frames, anim.faces, max_error=tol, meshopt=True)) <= 0.30 * pc2.stat().st_size
    assert worst_error(data, frames) <= tol * (1 + 1e-9)
    gltf, blob = parse_glb(data)
    assert max(len(m["primitives"][0]["targets"]) for m in gltf["meshes"]) <= 256
