"""glTF/GLB as encoder input: skinned and morph animations against hand-computed frames, bad files,
and famc's own GLB read back (docs/gltf.md, "glTF input")."""
from __future__ import annotations

import base64
import json
import math
import struct

import numpy as np
import pytest

from famc.encoder.errors import InputError, OptionError
from famc.encoder.formats import read_animation
from famc.encoder.formats.gltf_input import read_gltf

_CTYPE = {np.dtype("int8"): 5120, np.dtype("uint8"): 5121, np.dtype("int16"): 5122,
          np.dtype("uint16"): 5123, np.dtype("uint32"): 5125, np.dtype("float32"): 5126}
_TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


class Writer:
    """A minimal glTF writer for the tests: accessors over one buffer, then GLB or .gltf + .bin."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.doc: dict = {"asset": {"version": "2.0"}, "accessors": [], "bufferViews": [],
                          "buffers": [{"byteLength": 0}]}

    def view(self, raw: bytes, stride: int | None = None) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(raw)}
        if stride:
            view["byteStride"] = stride
        self.blob += raw
        self.doc["bufferViews"].append(view)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, values: object, dtype: str = "float32", normalized: bool = False, **extra) -> int:
        a = np.asarray(values, dtype=dtype)
        a = a.reshape(len(a), -1)
        acc = {"bufferView": self.view(a.tobytes()), "componentType": _CTYPE[a.dtype],
               "count": len(a), "type": _TYPE[a.shape[1]], **extra}
        if normalized:
            acc["normalized"] = True
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def interleaved(self, *arrays: np.ndarray) -> list[int]:
        """Float32 VEC arrays sharing one strided bufferView (byteStride = the row's size + 4 padding)."""
        rows = np.concatenate([np.asarray(a, np.float32) for a in arrays]
                              + [np.zeros((len(arrays[0]), 1), np.float32)], axis=1)
        v = self.view(rows.tobytes(), stride=4 * rows.shape[1])
        out, offset = [], 0
        for a in arrays:
            n = a.shape[1]
            self.doc["accessors"].append({"bufferView": v, "byteOffset": offset, "componentType": 5126,
                                          "count": len(a), "type": _TYPE[n]})
            out.append(len(self.doc["accessors"]) - 1)
            offset += 4 * n
        return out

    def glb(self, binary: bool = True) -> bytes:
        self.doc["buffers"][0]["byteLength"] = len(self.blob)
        text = json.dumps(self.doc).encode()
        text += b" " * (-len(text) % 4)
        blob = bytes(self.blob) + b"\0" * (-len(self.blob) % 4)
        chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
        if binary:
            chunks += struct.pack("<II", len(blob), 0x004E4942) + blob
        return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks

    def gltf(self, folder, uri: str | None = "anim.bin", name: str = "anim.gltf"):
        """Write ``folder/name`` with the buffer in ``uri`` (a file), or a data: URI when ``None``."""
        self.doc["buffers"][0]["byteLength"] = len(self.blob)
        if uri is None:
            self.doc["buffers"][0]["uri"] = ("data:application/octet-stream;base64,"
                                             + base64.b64encode(bytes(self.blob)).decode())
        else:
            self.doc["buffers"][0]["uri"] = uri
            (folder / uri).write_bytes(bytes(self.blob))
        (folder / name).write_text(json.dumps(self.doc))
        return folder / name


def write(tmp_path, w: Writer, name: str = "anim.glb"):
    path = tmp_path / name
    path.write_bytes(w.glb())
    return path


# ---- a two-bone skinned strip, against a skin computed by hand -------------------------------

STRIP = np.array([[0, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0], [2, 0, 0], [2, 1, 0]], float)
STRIP_FACES = [0, 2, 1, 1, 2, 3, 2, 4, 3, 3, 4, 5]


def skinned_strip(tmp_path, degrees: float = 90.0):
    """Bone 0 at the origin, bone 1 its child at x = 1 rotating about z by 0, ``degrees``/2, ``degrees``
    (LINEAR, keys 0, 0.5, 1 s); column x = 0 follows bone 0, x = 1 both halves, x = 2 bone 1."""
    w = Writer()
    pos, uv = w.interleaved(STRIP, STRIP[:, :2] / 2)           # byteStride 24, UVs interleaved
    joints = w.accessor([[0, 1, 0, 0]] * 6, "uint8")
    weights = w.accessor([[1, 0, 0, 0]] * 2 + [[0.5, 0.5, 0, 0]] * 2 + [[0, 1, 0, 0]] * 2)
    ibm_values = np.stack([np.eye(4), np.eye(4)])
    ibm_values[1, 0, 3] = -1.0                                  # bone 1 rests at x = 1
    ibm = w.accessor(ibm_values.transpose(0, 2, 1).reshape(2, 16))   # column-major MAT4
    half = math.radians(degrees) / 2
    quats = [[0, 0, 0, 1], [0, 0, math.sin(half / 2), math.cos(half / 2)], [0, 0, math.sin(half), math.cos(half)]]
    times, rot = w.accessor([0.0, 0.5, 1.0], min=[0.0], max=[1.0]), w.accessor(quats)
    w.doc.update(
        meshes=[{"name": "strip", "primitives": [{"attributes": {"POSITION": pos, "TEXCOORD_0": uv,
                 "JOINTS_0": joints, "WEIGHTS_0": weights}, "indices": w.accessor(STRIP_FACES, "uint16")}]}],
        # The mesh node's own transform must be ignored (glTF 3.8.2): it would move x by 100.
        nodes=[{"name": "root", "children": [1, 2]}, {"mesh": 0, "skin": 0, "translation": [100, 0, 0]},
               {"name": "bone0", "children": [3]}, {"name": "bone1", "translation": [1, 0, 0]}],
        skins=[{"joints": [2, 3], "inverseBindMatrices": ibm}], scenes=[{"nodes": [0]}], scene=0,
        animations=[{"name": "bend", "samplers": [{"input": times, "output": rot}],
                     "channels": [{"sampler": 0, "target": {"node": 3, "path": "rotation"}}]}])
    return write(tmp_path, w)


def test_skinned_strip_matches_the_hand_computed_skin(tmp_path):
    a = read_animation(skinned_strip(tmp_path))
    assert a.frames.shape == (3, 6, 3) and a.fps == pytest.approx(2.0)
    np.testing.assert_allclose(a.frames[0], STRIP, atol=1e-12)
    c = math.sqrt(0.5)
    # 45°: bone 1 maps (x, y) to (1, 0) + R45 (x - 1, y); the middle column is the mean of both bones.
    mid = [[0, 0, 0], [0, 1, 0], [1, 0, 0], [(1 + 1 - c) / 2, (1 + c) / 2, 0],
           [1 + c, c, 0], [1, 2 * c, 0]]
    np.testing.assert_allclose(a.frames[1], mid, atol=1e-12)
    # 90°: (2, 0) -> (1, 1); (2, 1) -> (0, 1); (1, 1) -> mean of (1, 1) and (0, 0).
    end = [[0, 0, 0], [0, 1, 0], [1, 0, 0], [0.5, 0.5, 0], [1, 1, 0], [0, 1, 0]]
    np.testing.assert_allclose(a.frames[2], end, atol=1e-12)
    assert a.surface is not None
    np.testing.assert_allclose(a.surface.texcoords[a.surface.corner_texcoords],
                               np.stack([STRIP[:, 0] / 2, 1 - STRIP[:, 1] / 2], 1)[STRIP_FACES], atol=1e-7)


def test_a_named_animation(tmp_path):
    path = skinned_strip(tmp_path)                          # its one animation is named "bend"
    np.testing.assert_array_equal(read_animation(path, gltf_animation="bend").frames,
                                  read_animation(path, gltf_animation=0).frames)
    with pytest.raises(OptionError, match="--gltf-animation 'walk': .* no animation of that name"):
        read_animation(path, gltf_animation="walk")


def test_fps_resamples_the_skin_with_slerp(tmp_path):
    a = read_animation(skinned_strip(tmp_path, degrees=90.0), fps=8)
    assert a.frames.shape[0] == 9 and a.fps == 8
    angle = math.radians(11.25)       # t = 1/8 s: a quarter of the way from 0° to 45° (nlerp: 11.0°)
    np.testing.assert_allclose(a.frames[1, 4], [1 + math.cos(angle), math.sin(angle), 0], atol=1e-12)


# ---- morph-target animations ------------------------------------------------------------------

QUAD = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)


def morph_quad(w: Writer, weights_channel: dict, extra_channels: tuple = (), quantised: bool = False,
               node: dict | None = None) -> Writer:
    """A quad with two targets: 0 lifts every vertex by 1 in z, 1 (sparse) moves vertex 2 by 2 in x."""
    if quantised:   # KHR_mesh_quantization: SHORT positions, normalized BYTE target (127 -> 1.0)
        pos = w.accessor(QUAD * 1000, "int16")
        lift = w.accessor([[0, 0, 127]] * 4, "int8", normalized=True)
        w.doc["extensionsUsed"] = w.doc["extensionsRequired"] = ["KHR_mesh_quantization"]
    else:
        pos, lift = w.accessor(QUAD), w.accessor([[0, 0, 1]] * 4)
    idx, val = w.view(np.array([2], np.uint16).tobytes()), w.view(np.array([2, 0, 0], np.float32).tobytes())
    w.doc["accessors"].append({"componentType": 5126, "count": 4, "type": "VEC3", "sparse": {
        "count": 1, "indices": {"bufferView": idx, "componentType": 5123}, "values": {"bufferView": val}}})
    sparse = len(w.doc["accessors"]) - 1
    w.doc.update(meshes=[{"primitives": [{"attributes": {"POSITION": pos}, "indices": w.accessor(
        [0, 1, 2, 2, 1, 3], "uint8"), "targets": [{"POSITION": lift}, {"POSITION": sparse}]}]}],
        nodes=[node or {"mesh": 0}], animations=[{"samplers": [], "channels": []}])
    for ch in (weights_channel,) + tuple(extra_channels):
        anim = w.doc["animations"][0]
        anim["samplers"].append({"input": w.accessor(ch["times"]), "output": w.accessor(ch["values"]),
                                 "interpolation": ch["interpolation"]})
        anim["channels"].append({"sampler": len(anim["samplers"]) - 1,
                                 "target": {"node": 0, "path": ch["path"]}})
    return w


def expected_quad(weights: np.ndarray) -> np.ndarray:
    out = QUAD[None].repeat(len(weights), 0)
    out[:, :, 2] += weights[:, :1]
    out[:, 2, 0] += 2 * weights[:, 1]
    return out


@pytest.mark.parametrize("quantised", [False, True])
def test_linear_weights_and_the_node_transform(tmp_path, quantised):
    keys = np.array([[0, 0], [1, 0.5], [0.5, 1]], float)
    node = {"mesh": 0, "translation": [0, 0, 10], "scale": [1e-3] * 3 if quantised else [2] * 3}
    w = morph_quad(Writer(), {"path": "weights", "times": [0, 1, 2], "values": keys.reshape(-1),
                              "interpolation": "LINEAR"}, quantised=quantised, node=node)
    a = read_animation(write(tmp_path, w))
    assert a.fps == pytest.approx(1.0) and a.frames.shape == (3, 4, 3) and a.surface is None
    # Targets are in the node's units: world = scale · (base + Σ w · target) + translation.
    scale, units = (1e-3, 1000.0) if quantised else (2.0, 1.0)
    want = scale * (expected_quad(keys) + QUAD * (units - 1)) + [0, 0, 10]
    np.testing.assert_allclose(a.frames, want, atol=1e-9)
    b = read_animation(write(tmp_path, w), fps=2)       # halfway between keys: linear
    assert b.frames.shape[0] == 5
    np.testing.assert_allclose(b.frames[::2], a.frames, atol=1e-9)
    np.testing.assert_allclose(b.frames[1], (a.frames[0] + a.frames[1]) / 2, atol=1e-9)


def hermite(t: float, times, a, v, b) -> np.ndarray:
    """glTF Appendix C cubic spline, written out for one time."""
    k = max(i for i in range(len(times) - 1) if times[i] <= t)
    td = times[k + 1] - times[k]
    s = (t - times[k]) / td
    return ((2 * s**3 - 3 * s**2 + 1) * v[k] + td * (s**3 - 2 * s**2 + s) * b[k]
            + (-2 * s**3 + 3 * s**2) * v[k + 1] + td * (s**3 - s**2) * a[k + 1])


def test_cubicspline_weights_and_a_step_translation(tmp_path):
    times = [0.0, 0.25, 1.0]                               # uneven: sampled at 25 fps
    v = np.array([[0, 0], [1, 0.5], [0.2, 1]], float)
    tin, tout = np.array([[0, 0], [2, -1], [1, 1]], float), np.array([[1, 3], [-2, 0.5], [0, 0]], float)
    values = np.stack([tin, v, tout], axis=1).reshape(-1)   # per key: in-tangent, value, out-tangent
    step = {"path": "translation", "times": [0.0, 0.5], "values": [[0, 0, 0], [0, 0, 5]],
            "interpolation": "STEP"}
    w = morph_quad(Writer(), {"path": "weights", "times": times, "values": values,
                              "interpolation": "CUBICSPLINE"}, (step,))
    a = read_animation(write(tmp_path, w))
    assert a.fps == 25 and a.frames.shape[0] == 26
    t = np.arange(26) / 25
    weights = np.array([hermite(x, times, tin, v, tout) for x in t])
    want = expected_quad(weights)
    want[t >= 0.5, :, 2] += 5
    np.testing.assert_allclose(a.frames, want, atol=1e-9)
    np.testing.assert_allclose(weights[[0, 25]], v[[0, 2]], atol=1e-12)   # the keys themselves


# ---- primitives, named meshes, .gltf files ------------------------------------------------------

def test_primitives_merge_with_materials_strips_and_fans(tmp_path):
    w = Writer()
    shared = {"POSITION": w.accessor(QUAD), "TEXCOORD_0": w.accessor(QUAD[:, :2] * 65535, "uint16", True)}
    own = {"POSITION": w.accessor(QUAD + [5, 0, 0])}
    w.doc.update(materials=[{"name": "red"}, {}], nodes=[{"mesh": 0}], meshes=[{"primitives": [
        {"attributes": shared, "indices": w.accessor([0, 1, 2], "uint8"), "material": 1},
        {"attributes": shared, "indices": w.accessor([2, 1, 3], "uint8"), "material": 0},
        {"attributes": own, "mode": 5, "indices": w.accessor([0, 1, 2, 3], "uint16")},   # strip
        {"attributes": own, "mode": 6, "indices": w.accessor([3, 2, 0], "uint32")}]}])  # fan
    a = read_animation(write(tmp_path, w))
    assert a.frames.shape == (1, 8, 3) and a.fps is None
    np.testing.assert_array_equal(a.faces, [[0, 1, 2], [2, 1, 3], [4, 5, 6], [5, 7, 6], [6, 4, 7]])
    s = a.surface
    assert s.materials == ["material_1", "red"]
    np.testing.assert_array_equal(s.face_materials, [0, 1, -1, -1, -1])
    uv = s.texcoords[s.corner_texcoords].reshape(-1, 3, 2)
    np.testing.assert_allclose(uv[1], [[0, 0], [1, 1], [1, 0]], atol=1e-7)    # v flipped: 1 - v
    np.testing.assert_array_equal(uv[2:], np.broadcast_to([0, 1], uv[2:].shape))  # none: glTF (0, 0)


def two_meshes(w: Writer) -> Writer:
    tri = w.accessor(QUAD[:3])
    w.doc.update(meshes=[{"name": "first", "primitives": [{"attributes": {"POSITION": tri}}]},
                         {"name": "second", "primitives": [{"attributes": {"POSITION": w.accessor(QUAD)},
                                                           "indices": w.accessor([0, 1, 2, 2, 1, 3], "uint8")}]}],
                 nodes=[{"mesh": 0}, {"mesh": 1, "translation": [0, 0, 3]}])
    return w


def test_a_named_mesh_by_name_or_index(tmp_path):
    path = write(tmp_path, two_meshes(Writer()))
    assert read_animation(path).n_vertices == 3
    for choice in ("second", 1, "1"):
        a = read_animation(path, gltf_mesh=choice)
        np.testing.assert_allclose(a.frames[0], QUAD + [0, 0, 3])
        assert "second" in a.source
    with pytest.raises(OptionError, match="no mesh of that name.*'first', 'second'"):
        read_animation(path, gltf_mesh="third")
    with pytest.raises(OptionError, match="has 2 meshes"):
        read_gltf(str(path), mesh=2)
    with pytest.raises(InputError, match="has no animations"):
        read_gltf(str(path), animation=0)


def test_gltf_with_external_and_data_uri_buffers(tmp_path):
    w = two_meshes(Writer())
    want = read_animation(write(tmp_path, w)).frames
    np.testing.assert_array_equal(read_animation(w.gltf(tmp_path)).frames, want)
    np.testing.assert_array_equal(read_animation(w.gltf(tmp_path, uri=None, name="b.gltf")).frames, want)


# ---- refusals: one line naming the file and the JSON path ---------------------------------------

def broken(tmp_path, change) -> str:
    w = two_meshes(Writer())
    change(w)
    return str(write(tmp_path, w))


@pytest.mark.parametrize("change, message", [
    (lambda w: w.doc["meshes"][0]["primitives"][0].update(mode=1), r"mode: 1 \(LINES\) is not supported"),
    (lambda w: w.doc["meshes"][0]["primitives"][0].update(indices=w.accessor([0, 1, 7], "uint8")),
     r"indices: index 7 \(element 2\) out of range: POSITION has 3 vertices"),
    (lambda w: w.doc["meshes"][0]["primitives"][0]["attributes"].update(POSITION=99),
     r"attributes.POSITION: index 99 out of range: the file has \d+ accessors"),
    (lambda w: w.doc.update(extensionsRequired=["KHR_draco_mesh_compression"]),
     "uses KHR_draco_mesh_compression, which famc does not decode; re-export it uncompressed"),
    (lambda w: w.doc.update(extensionsRequired=["EXT_unknown"]),
     "requires the extension 'EXT_unknown', which famc does not implement"),
    (lambda w: w.doc["accessors"][0].update(count=1000), "need 12000 bytes of its bufferView"),
    (lambda w: w.doc["buffers"].append({"byteLength": 4, "uri": "missing.bin"}) or
     w.doc["bufferViews"][0].update(buffer=1), "missing.bin: no such file"),
])
def test_bad_inputs_are_refused_in_one_line(tmp_path, change, message):
    with pytest.raises(InputError, match=message) as info:
        read_animation(broken(tmp_path, change))
    assert "\n" not in str(info.value) and str(tmp_path) in str(info.value)


def test_glb_without_its_binary_chunk(tmp_path):
    path = tmp_path / "nobin.glb"
    path.write_bytes(two_meshes(Writer()).glb(binary=False))
    with pytest.raises(InputError, match=r"buffers\[0\]: has no uri and is not the GLB's binary chunk"):
        read_animation(path)


def test_cli_refuses_a_bad_glb_with_exit_1(tmp_path, capsys):
    from famc.encoder.cli import main
    path = broken(tmp_path, lambda w: w.doc["meshes"][0]["primitives"][0].update(mode=3))
    assert main(["-i", path, "-b", str(tmp_path / "x.famc")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "LINE_STRIP" in err
    assert not (tmp_path / "x.famc").exists()
    with pytest.raises(SystemExit) as exit_:
        main(["-i", str(tmp_path / "mesh.obj"), "--gltf-mesh", "0", "-b", "y.famc"])
    assert exit_.value.code == 2


# ---- end to end: famc-encode on a GLB, and famc's own GLB read back -----------------------------

def test_encode_a_skinned_glb_and_decode_it(tmp_path, capsys):
    from famc.decoder import decode
    from famc.encoder.cli import main
    path, stream = skinned_strip(tmp_path), tmp_path / "strip.famc"
    assert main(["-i", str(path), "-b", str(stream), "--qp", "42"]) == 0
    assert "timing: 2 fps (from the input)" in capsys.readouterr().err
    dec = decode(stream.read_bytes())
    want = read_animation(path)
    assert dec.frames.shape == want.frames.shape
    assert np.abs(dec.frames - want.frames).max() < 1e-3


def test_famc_decode_glb_reads_back_within_its_quantisation(tmp_path):
    """famc-decode -o x.glb (quantised morph targets on a node transform) -> the glTF reader."""
    from famc.decoder import decode
    from famc.decoder.cli import main as decode_main
    from famc.decoder.formats.gltf import stream_max_error
    from famc.encoder import encode
    from famc.encoder.samples import make_sample
    s = make_sample("articulated_chain", frames=12)
    stream = tmp_path / "chain.famc"
    stream.write_bytes(encode(s.frames, s.faces, qp=24, fps=24))
    glb = tmp_path / "chain.glb"
    assert decode_main(["-b", str(stream), "-o", str(glb), "-q", "--frames", "2:12"]) == 0
    dec = decode(stream.read_bytes()).frames[2:]
    back = read_animation(glb)
    assert back.fps == pytest.approx(24) and back.start_frame == pytest.approx(2)
    np.testing.assert_array_equal(back.faces, decode(stream.read_bytes()).faces)
    bound = stream_max_error(stream.read_bytes())        # what famc-decode quantises the GLB to
    err = np.abs(back.frames - dec).max()
    assert err <= bound * (1 + 1e-6) + 4 * np.finfo(np.float32).eps * np.abs(dec).max()
    assert err > 0                                     # the GLB is quantised, not a copy
    packed = tmp_path / "packed.glb"           # EXT_meshopt_compression: the same values, losslessly
    assert decode_main(["-b", str(stream), "-o", str(packed), "-q", "--frames", "2:12", "--gltf-meshopt"]) == 0
    assert b"EXT_meshopt_compression" in packed.read_bytes()
    again = read_animation(packed)
    np.testing.assert_array_equal(again.frames, back.frames)
    np.testing.assert_array_equal(again.faces, back.faces)


def meshopt_view(data: bytes, **ext) -> tuple:
    from famc.encoder.formats.gltf_container import Gltf
    gltf = Gltf("t.glb", {"buffers": [{"byteLength": len(data)}]}, [data])
    return gltf, {"buffer": 0, "byteLength": len(data), **ext}


def test_meshopt_indices_with_both_baselines_and_long_varints():
    from famc.encoder.formats.gltf_meshopt import decode_view
    # 5 (baseline 0), 3 (baseline 1), 10 (baseline 0: +5), 310 (baseline 0: +300, a 2-byte varint)
    data = bytes([0xD1, 20, 13, 20, 0xB0, 0x09, 0, 0, 0, 0])
    gltf, view = meshopt_view(data, count=4, byteStride=4, mode="INDICES")
    out = decode_view(gltf, 0, view)
    np.testing.assert_array_equal(np.frombuffer(out, "<u4"), [5, 3, 10, 310])


@pytest.mark.parametrize("ext, message", [
    ({"mode": "ATTRIBUTES", "filter": "OCTAHEDRAL"}, "filter 'OCTAHEDRAL': famc decodes ATTRIBUTES"),
    ({"mode": "TRIANGLES"}, "mode 'TRIANGLES'"),
])
def test_meshopt_modes_famc_does_not_decode_are_refused(ext, message):
    from famc.encoder.formats.gltf_meshopt import decode_view
    gltf, view = meshopt_view(bytes(40), count=4, byteStride=4, **ext)
    with pytest.raises(InputError, match=message):
        decode_view(gltf, 0, view)


def test_meshopt_truncated_attributes_are_refused():
    from famc.encoder.formats.gltf_meshopt import decode_view
    gltf, view = meshopt_view(bytes([0xA0, 0xFF]) + bytes(32), count=16, byteStride=4, mode="ATTRIBUTES")
    with pytest.raises(InputError, match="ATTRIBUTES data is truncated"):
        decode_view(gltf, 0, view)


def test_no_output_may_overwrite_a_gltf_buffer(tmp_path, capsys):
    from famc.encoder.cli import main
    path = two_meshes(Writer()).gltf(tmp_path, uri="anim.bin")
    assert main(["-i", str(path), "-b", str(tmp_path / "anim.bin")]) == 1
    assert "anim.bin' is the same file as input" in capsys.readouterr().err
    assert read_animation(path).n_vertices == 3          # the buffer is intact


def test_hostile_counts_are_refused_before_allocating(tmp_path):
    w = morph_quad(Writer(), {"path": "weights", "times": [0, 1e6], "values": [0, 0, 1, 1],
                              "interpolation": "LINEAR"})
    path = write(tmp_path, w)
    with pytest.raises(InputError, match="1e\\+06 s: 25000001 frames at 25 fps, more than the 65536"):
        read_animation(path, fps=25)
    w = two_meshes(Writer())                               # zeros without a bufferView, then sparse
    w.doc["accessors"].append({"componentType": 5126, "count": 10**15, "type": "VEC3"})
    w.doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = len(w.doc["accessors"]) - 1
    with pytest.raises(InputError, match=r"accessors\[\d+\]: count 1000000000000000 is too large"):
        read_animation(write(tmp_path, w))
