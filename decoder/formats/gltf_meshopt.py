"""``EXT_meshopt_compression`` of famc's GLB: a numpy encoder of the extension's documented bitstream.

The extension (Khronos glTF registry, EXT_meshopt_compression, Appendix A)
compresses whole bufferViews losslessly:

* mode 0, ``ATTRIBUTES`` (version 0, header ``0xa0``): elements split into
  blocks of ``min((8192 / stride) & ~15, 256)``; per block and per byte of
  the element, the zigzagged byte deltas from the previous element in groups
  of 16, each group stored with 0, 2, 4 or 8 bits per delta (2-bit header per
  group, sentinel values escaping to a full byte); the tail is the baseline
  element (here the first one), padded to 32 bytes;
* mode 2, ``INDICES`` (header ``0xd1``): each index as a LEB128 varint of its
  zigzagged delta from the previous one (baseline 0), then 4 zero bytes.

:func:`compress` moves every compressible bufferView into the extension: the
parent view then points into a *fallback* buffer with no data (glTF
"Fallback buffers"), the compressed bytes stay in the GLB's BIN chunk.
Views with an element size that is not a multiple of 4 (the tightly packed
sparse values) stay as they are.
"""
from __future__ import annotations

import numpy as np

__all__ = ["encode_attributes", "encode_indices", "compress", "EXTENSION"]

EXTENSION = "EXT_meshopt_compression"
_ATTR_HEADER, _INDEX_HEADER, _TAIL = 0xA0, 0xD1, 32


def _zigzag8(data: np.ndarray) -> np.ndarray:
    """Byte deltas from the previous element (the first from itself), zigzag encoded (Appendix A, mode 0)."""
    prev = np.concatenate([data[:1], data[:-1]])
    d = (data.astype(np.int16) - prev).astype(np.uint8).view(np.int8).astype(np.int16)
    return (((d << 1) ^ (d >> 7)) & 0xFF).astype(np.uint8)


def _left_align(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per row, the masked values moved to the front in order (the escaped bytes of each group)."""
    out = np.zeros_like(values)
    rows = np.nonzero(mask)[0]
    out[rows, (np.cumsum(mask, axis=1) - 1)[mask]] = values[mask]
    return out


def _groups(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mode (0-3), payload (N, 24) and payload length of each group ``z`` (N, 16) of zigzagged deltas."""
    c2, c4 = np.minimum(z, 3), np.minimum(z, 15)
    packed2 = (c2[:, 0::4] << 6) | (c2[:, 1::4] << 4) | (c2[:, 2::4] << 2) | c2[:, 3::4]
    packed4 = (c4[:, 0::2] << 4) | c4[:, 1::2]
    esc2, esc4 = z >= 3, z >= 15
    sizes = np.stack([np.where(z.any(axis=1), 99, 0), 4 + esc2.sum(axis=1), 8 + esc4.sum(axis=1),
                      np.full(len(z), 16)], axis=1)
    mode = sizes.argmin(axis=1)
    payload = np.zeros((len(z), 24), dtype=np.uint8)
    for m, head, body in ((1, packed2, _left_align(z, esc2)), (2, packed4, _left_align(z, esc4))):
        rows = mode == m
        payload[rows, :head.shape[1]] = head[rows]
        payload[rows, head.shape[1]:head.shape[1] + 16] = body[rows]
    payload[mode == 3, :16] = z[mode == 3]
    return mode, payload, sizes[np.arange(len(z)), mode]


def _block(z: np.ndarray) -> np.ndarray:
    """One attribute block: for each byte of the element, header bits then the groups' payloads."""
    n, stride = z.shape
    G = -(-n // 16)
    padded = np.zeros((G * 16, stride), dtype=np.uint8)
    padded[:n] = z                      # the rounded-up group's extra elements are ignored when decoding
    groups = padded.T.reshape(stride * G, 16)
    mode, payload, length = _groups(groups)
    mode = np.concatenate([mode.reshape(stride, G), np.zeros((stride, -G % 4), np.int64)], axis=1)
    m4 = mode.reshape(stride, -1, 4)
    header = (m4[..., 0] | m4[..., 1] << 2 | m4[..., 2] << 4 | m4[..., 3] << 6).astype(np.uint8)
    body = payload.reshape(stride, G * 24)
    keep = (np.arange(24) < length[:, None]).reshape(stride, G * 24)
    rows = np.concatenate([header, body], axis=1)
    mask = np.concatenate([np.ones(header.shape, bool), keep], axis=1)
    return rows[mask]


def encode_attributes(data: np.ndarray) -> bytes:
    """Mode 0 (``ATTRIBUTES``) of ``data`` (count, stride) uint8; stride a multiple of 4 up to 256."""
    count, stride = data.shape
    if stride % 4 or not 0 < stride <= 256 or count == 0:
        raise ValueError(f"ATTRIBUTES needs a stride in 4..256 divisible by 4 and elements, got {data.shape}")
    z = _zigzag8(data)
    per_block = min((8192 // stride) & ~15, 256)
    parts = [np.array([_ATTR_HEADER], np.uint8)]
    parts += [_block(z[a:a + per_block]) for a in range(0, count, per_block)]
    parts += [np.zeros(max(0, _TAIL - stride), np.uint8), data[0]]
    return np.concatenate(parts).tobytes()


def encode_indices(indices: np.ndarray) -> bytes:
    """Mode 2 (``INDICES``): LEB128 varints of the zigzagged deltas, baseline 0 (``v = zz << 2 | sign``)."""
    i = indices.astype(np.int64)
    delta = np.diff(np.concatenate([[0], i]))
    v = np.where(delta < 0, ((~delta) << 2) | 2, delta << 2).astype(np.uint64)
    shifts = np.arange(5, dtype=np.uint64) * np.uint64(7)
    chunks = ((v[:, None] >> shifts) & np.uint64(0x7F)).astype(np.uint8)
    nbytes = 1 + sum((v >= np.uint64(1) << np.uint64(7 * k)).astype(np.int64) for k in range(1, 5))
    more = np.arange(5) < (nbytes - 1)[:, None]
    chunks |= (more * 0x80).astype(np.uint8)
    body = chunks[np.arange(5) < nbytes[:, None]]
    return bytes([_INDEX_HEADER]) + body.tobytes() + bytes(4)


def _usage(gltf: dict) -> dict[int, tuple[str, int]]:
    """For each bufferView: ``(mode, element size)`` it can be compressed with, from its accessors."""
    sizes = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
    comps = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
    index_views = {gltf["accessors"][p["indices"]]["bufferView"] for m in gltf["meshes"]
                   for p in m["primitives"] if "indices" in p}
    use: dict[int, tuple[str, int]] = {}
    for acc in gltf["accessors"]:
        if "bufferView" in acc:
            v = acc["bufferView"]
            size = gltf["bufferViews"][v].get("byteStride", sizes[acc["componentType"]] * comps[acc["type"]])
            use[v] = ("INDICES" if v in index_views else "ATTRIBUTES", size)
        if "sparse" in acc:
            idx = acc["sparse"]["indices"]
            use[idx["bufferView"]] = ("INDICES", sizes[idx["componentType"]])
    return {v: (m, s) for v, (m, s) in use.items() if (s % 4 == 0 if m == "ATTRIBUTES" else s in (2, 4))}


def compress(gltf: dict, blob: bytes) -> tuple[dict, bytes]:
    """``gltf`` and its new BIN chunk with every compressible view in ``EXT_meshopt_compression``."""
    out, fallback = bytearray(), 0
    use = _usage(gltf)
    for v, view in enumerate(gltf["bufferViews"]):
        raw = blob[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]
        packed = None
        if v in use:
            mode, size = use[v]
            data = np.frombuffer(raw, np.uint8)
            packed = (encode_attributes(data.reshape(-1, size)) if mode == "ATTRIBUTES"
                      else encode_indices(data.view(np.uint16 if size == 2 else np.uint32)))
        if packed is not None and len(packed) < len(raw):
            view["extensions"] = {EXTENSION: {"buffer": 0, "byteOffset": len(out), "byteLength": len(packed),
                                              "byteStride": size, "count": len(raw) // size, "mode": mode}}
            view["buffer"], view["byteOffset"] = 1, fallback
            fallback += len(raw) + (-len(raw) % 4)
            out += packed + bytes(-len(packed) % 4)
        else:
            view["byteOffset"] = len(out)
            out += raw + bytes(-len(raw) % 4)
    gltf["buffers"] = [{"byteLength": len(out)}]
    if fallback:
        gltf["buffers"].append({"byteLength": fallback, "extensions": {EXTENSION: {"fallback": True}}})
        for key in ("extensionsUsed", "extensionsRequired"):
            gltf[key] = gltf.get(key, []) + [EXTENSION]
    return gltf, bytes(out)
