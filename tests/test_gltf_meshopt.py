"""EXT_meshopt_compression encoder against a decoder written here from the extension's Appendix A.

(meshoptimizer's own decoder checks the same files in tests/test_gltf_validator.py when node is there.)
"""
from __future__ import annotations

import numpy as np
import pytest

from famc.decoder.formats.gltf import build_glb
from famc.decoder.formats.gltf_meshopt import EXTENSION, encode_attributes, encode_indices
from famc.decoder.formats.gltf_read import parse_glb
from famc.encoder.samples import make_sample


def _group(src: bytes, pos: int, mode: int) -> tuple[list[int], int]:
    """16 zigzagged deltas of one group: mode 0 zeros, 1/2 2-/4-bit with sentinel escapes, 3 raw bytes."""
    if mode == 0:
        return [0] * 16, pos
    if mode == 3:
        return list(src[pos:pos + 16]), pos + 16
    bits = 2 if mode == 1 else 4
    packed, pos = src[pos:pos + 2 * bits], pos + 2 * bits
    out = []
    for j in range(16):
        v = (packed[j * bits // 8] >> (8 - bits - j * bits % 8)) & ((1 << bits) - 1)   # first delta in the MSBs
        if v == (1 << bits) - 1:
            v, pos = src[pos], pos + 1
        out.append(v)
    return out, pos


def decode_attributes(src: bytes, count: int, stride: int) -> bytes:
    assert src[0] == 0xA0
    per_block = min((8192 // stride) & ~15, 256)
    last = bytearray(src[-stride:])                 # the tail's baseline element
    out, pos = bytearray(), 1
    for first in range(0, count, per_block):
        n = min(count - first, per_block)
        G = -(-n // 16)
        z = np.zeros((G * 16, stride), dtype=np.int64)
        for k in range(stride):
            header, pos = src[pos:pos + -(-G // 4)], pos + -(-G // 4)
            for g in range(G):
                z[16 * g:16 * g + 16, k], pos = _group(src, pos, (header[g // 4] >> 2 * (g % 4)) & 3)
        for i in range(n):
            for k in range(stride):
                d = (z[i, k] >> 1) ^ (-(z[i, k] & 1) & 0xFF)
                last[k] = (last[k] + d) & 0xFF
            out += last
    assert len(src) - pos == max(32, stride)        # what is left is the tail
    return bytes(out)


def decode_indices(src: bytes, count: int) -> list[int]:
    assert src[0] == 0xD1
    last, out, pos = [0, 0], [], 1
    for _ in range(count):
        v = shift = 0
        while True:
            byte, pos = src[pos], pos + 1
            v |= (byte & 0x7F) << shift
            shift += 7
            if byte < 0x80:
                break
        delta = ~(v >> 2) if v & 2 else v >> 2
        last[v & 1] += delta
        out.append(last[v & 1])
    assert src[pos:] == bytes(4)
    return out


@pytest.mark.parametrize("count", [1, 15, 16, 17, 300, 1000])
@pytest.mark.parametrize("stride", [4, 8, 12, 64])
def test_attributes_round_trip(count, stride):
    rng = np.random.default_rng(count * stride)
    smooth = np.cumsum(rng.integers(-3, 4, (count, stride)), axis=0)        # 2-bit and 4-bit groups
    data = np.where(rng.random((count, stride)) < 0.1, rng.integers(0, 256, (count, stride)), smooth)
    data[:, -1] = 0                                                          # padding bytes: all-zero groups
    data = (data & 0xFF).astype(np.uint8)
    assert decode_attributes(encode_attributes(data), count, stride) == data.tobytes()


def test_attributes_compress_smooth_data():
    data = (np.arange(4096)[:, None] // 64 + np.zeros(4, int)).astype(np.uint8)
    assert len(encode_attributes(data)) < 0.1 * data.nbytes


@pytest.mark.parametrize("dtype", [np.uint16, np.uint32])
def test_indices_round_trip(dtype):
    rng = np.random.default_rng(1)
    top = np.iinfo(dtype).max
    idx = np.concatenate([rng.integers(0, top, 50), np.arange(100), [top, 0, top]]).astype(dtype)
    assert decode_indices(encode_indices(idx), len(idx)) == idx.tolist()


def test_bad_stride():
    with pytest.raises(ValueError):
        encode_attributes(np.zeros((4, 6), np.uint8))


def test_glb_views_round_trip():
    s = make_sample("articulated_chain", segments=2, around=6, along=9, frames=20)
    frames = s.frames.astype(np.float32)
    tol = 1e-3 * np.ptp(frames[0], axis=0).max()
    for options in ({"max_error": tol, "max_targets": 8}, {"quantize": False}):
        plain, blob = parse_glb(build_glb(frames, s.faces, **options))
        gltf, packed = parse_glb(build_glb(frames, s.faces, meshopt=True, **options))
        assert EXTENSION in gltf["extensionsUsed"] and EXTENSION in gltf["extensionsRequired"]
        fallback = gltf["buffers"][1]
        assert fallback["extensions"] == {EXTENSION: {"fallback": True}} and "uri" not in fallback
        compressed = 0
        for view, orig in zip(gltf["bufferViews"], plain["bufferViews"]):
            raw = blob[orig["byteOffset"]:orig["byteOffset"] + orig["byteLength"]]
            ext = view.get("extensions", {}).get(EXTENSION)
            if ext is None:
                assert view["buffer"] == 0 and packed[view["byteOffset"]:][:len(raw)] == raw
                continue
            compressed += 1
            assert view["buffer"] == 1 and view["byteLength"] == ext["byteStride"] * ext["count"] == len(raw)
            assert view["byteOffset"] + view["byteLength"] <= fallback["byteLength"]
            src = packed[ext["byteOffset"]:ext["byteOffset"] + ext["byteLength"]]
            if ext["mode"] == "ATTRIBUTES":
                assert decode_attributes(src, ext["count"], ext["byteStride"]) == raw
            else:
                assert ext["mode"] == "INDICES"
                dtype = np.uint16 if ext["byteStride"] == 2 else np.uint32
                assert decode_indices(src, ext["count"]) == np.frombuffer(raw, dtype).tolist()
        assert compressed > 0 and len(packed) < len(blob)
