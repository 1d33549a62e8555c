"""glTF input, ``EXT_meshopt_compression``: decoding of the ATTRIBUTES and INDICES modes.

From the extension's specification (Khronos glTF registry, Vendor
extension EXT_meshopt_compression, Appendix A "Bitstream"), for a
bufferView whose ``extensions.EXT_meshopt_compression`` gives ``buffer``,
``byteOffset``, ``byteLength`` (the compressed bytes), ``count``,
``byteStride``, ``mode`` and ``filter``:

* mode ``ATTRIBUTES``, version 0 (header byte ``0xa0``): ``count`` elements
  of ``byteStride`` bytes in blocks of ``min((8192 / byteStride) & ~15, 256)``
  elements; in a block, for each byte position of the element, a header of
  2-bit group modes (group ``g`` in bits ``2 (g % 4)`` of byte ``g / 4``)
  for the groups of 16 elements, then each group: nothing (mode 0, all
  deltas 0), 4 bytes of 2-bit values (1), 8 bytes of 4-bit values (2), the
  first value in the high bits, each value equal to its maximum (3 or 15)
  followed in order by the real one in a byte, or 16 bytes (3).  The values
  are zigzagged byte deltas from the previous element (``d = (z >> 1) ^
  -(z & 1)`` mod 256); the first element's predecessor is the *baseline*,
  the last ``byteStride`` bytes of a tail of ``max(32, byteStride)`` bytes;
* mode ``INDICES`` (header ``0xd1``): ``count`` LEB128 varints ``v``, each
  index ``last[v & 1] + unzigzag(v >> 1)``, updating ``last[v & 1]`` (two
  baselines, both 0 at the start);
* ``filter`` ``NONE`` only.

Version 1 of ATTRIBUTES, mode ``TRIANGLES`` and the OCTAHEDRAL, QUATERNION
and EXPONENTIAL filters are refused (other writers, gltfpack among them, use
them): famc's own ``--gltf-meshopt`` uses ATTRIBUTES v0 and INDICES only.
"""
from __future__ import annotations

import numpy as np

from famc.encoder.formats.gltf_container import Gltf, buffer_bytes

__all__ = ["EXTENSION", "decode_view"]

EXTENSION = "EXT_meshopt_compression"
_ATTRIBUTES_V0, _INDICES_V1 = 0xA0, 0xD1
# Unpacked 2- and 4-bit values of one byte, the first value in the high bits.
_UNPACK2 = np.array([[(b >> s) & 3 for s in (6, 4, 2, 0)] for b in range(256)], np.uint8)
_UNPACK4 = np.array([[(b >> s) & 15 for s in (4, 0)] for b in range(256)], np.uint8)


def _group(data: bytes, pos: int, mode: int) -> tuple[np.ndarray, int]:
    """The 16 zigzagged deltas of one group of ``mode`` 1..3 at ``pos``, and the next position."""
    if mode == 3:
        return np.frombuffer(data, np.uint8, 16, pos), pos + 16
    table, size, top = (_UNPACK2, 4, 3) if mode == 1 else (_UNPACK4, 8, 15)
    values = table[np.frombuffer(data, np.uint8, size, pos)].reshape(16).copy()
    pos += size
    escaped = np.flatnonzero(values == top)
    if len(escaped):
        values[escaped] = np.frombuffer(data, np.uint8, len(escaped), pos)
    return values, pos + len(escaped)


def _attributes(gltf: Gltf, data: bytes, count: int, stride: int, where: str) -> bytes:
    """Decode mode ATTRIBUTES (version 0): ``count`` x ``stride`` bytes."""
    if not data or data[0] != _ATTRIBUTES_V0:
        raise gltf.fail(where, f"ATTRIBUTES header {data[:1].hex() or 'missing'}: famc decodes "
                        "version 0 (0xa0) only")
    tail = max(32, stride)
    end = len(data) - tail
    per_block = min((8192 // stride) & ~15, 256)
    z = np.zeros((count, stride), np.uint8)
    pos = 1
    try:
        for first in range(0, count, per_block):
            n = min(per_block, count - first)
            groups = -(-n // 16)
            for k in range(stride):
                header = np.frombuffer(data, np.uint8, -(-groups // 4), pos)
                pos += len(header)
                modes = ((header[:, None] >> np.array([0, 2, 4, 6], np.uint8)) & 3).reshape(-1)[:groups]
                lane = np.zeros(groups * 16, np.uint8)
                for g in np.flatnonzero(modes).tolist():
                    lane[16 * g:16 * g + 16], pos = _group(data, pos, int(modes[g]))
                z[first:first + n, k] = lane[:n]
            if pos > end:
                raise ValueError
    except ValueError:                   # np.frombuffer past the end of the data
        raise gltf.fail(where, "the compressed ATTRIBUTES data is truncated") from None
    baseline = np.frombuffer(data, np.uint8, stride, len(data) - stride).astype(np.int64)
    delta = (z >> 1).astype(np.int64) ^ -(z & 1).astype(np.int64)
    return ((baseline + np.cumsum(delta, axis=0)) & 0xFF).astype(np.uint8).tobytes()


def _varints(gltf: Gltf, data: bytes, count: int, where: str) -> np.ndarray:
    """The first ``count`` LEB128 varints of ``data`` (uint64)."""
    b = np.frombuffer(data, np.uint8)
    ends = np.flatnonzero(b < 0x80)[:count]
    if len(ends) < count:
        raise gltf.fail(where, f"the compressed INDICES data holds {len(ends)} of {count} indices")
    used = b[:ends[-1] + 1]
    starts = np.concatenate([[0], ends[:-1] + 1])
    shift = np.arange(len(used)) - np.repeat(starts, np.diff(np.append(starts, len(used))))
    if shift.max() > 4:
        raise gltf.fail(where, "an INDICES varint is longer than 5 bytes")
    parts = (used & 0x7F).astype(np.uint64) << (7 * shift).astype(np.uint64)
    return np.add.reduceat(parts, starts)


def _indices(gltf: Gltf, data: bytes, count: int, stride: int, where: str) -> bytes:
    """Decode mode INDICES: ``count`` indices of ``stride`` (2 or 4) bytes."""
    if not data or data[0] != _INDICES_V1:
        raise gltf.fail(where, f"INDICES header {data[:1].hex() or 'missing'}: expected 0xd1")
    if stride not in (2, 4):
        raise gltf.fail(where, f"INDICES byteStride must be 2 or 4, got {stride}")
    v = _varints(gltf, data[1:], count, where).astype(np.int64)
    d = v >> 1
    delta = (d >> 1) ^ -(d & 1)
    out = np.zeros(count, np.int64)
    for b in (0, 1):                      # each baseline is a running sum of its own deltas
        sel = (v & 1) == b
        out[sel] = np.cumsum(delta[sel])
    return (out & (0xFFFF if stride == 2 else 0xFFFFFFFF)).astype("<u2" if stride == 2 else "<u4").tobytes()


def decode_view(gltf: Gltf, index: int, ext: object) -> bytes:
    """The decoded bytes of ``bufferViews[index]`` from its ``EXT_meshopt_compression`` object."""
    where = f"bufferViews[{index}].extensions.{EXTENSION}"
    if not isinstance(ext, dict):
        raise gltf.fail(where, "must be an object")
    mode, filt = ext.get("mode"), ext.get("filter", "NONE")
    if mode not in ("ATTRIBUTES", "INDICES") or filt != "NONE":
        raise gltf.fail(where, f"mode {mode!r} with filter {filt!r}: famc decodes ATTRIBUTES and "
                        "INDICES without filter only (famc-decode --gltf-meshopt writes those); "
                        "re-export the file uncompressed")
    buf = gltf.integer(ext, "buffer", where)
    raw = buffer_bytes(gltf, buf, f"{where}.buffer")
    start = gltf.integer(ext, "byteOffset", where, default=0)
    length = gltf.integer(ext, "byteLength", where, minimum=1)
    if start + length > len(raw):
        raise gltf.fail(where, f"bytes {start}..{start + length} run past buffers[{buf}] ({len(raw)} bytes)")
    count = gltf.integer(ext, "count", where, minimum=1)
    stride = gltf.integer(ext, "byteStride", where, minimum=1)
    data = raw[start:start + length]
    if mode == "INDICES":
        return _indices(gltf, data, count, stride, where)
    if stride % 4 or stride > 256:
        raise gltf.fail(where, f"ATTRIBUTES byteStride must be a multiple of 4 up to 256, got {stride}")
    return _attributes(gltf, data, count, stride, where)
