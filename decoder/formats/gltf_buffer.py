"""The binary side of famc's GLB: accessors, buffer views and the container (glTF 2.0 spec).

:class:`Builder` appends data to the one binary buffer and writes the
matching ``bufferViews`` and ``accessors``: dense vertex attributes padded to
4-byte elements ("Data Alignment"), sparse accessors ("Sparse Accessors"),
and exact ``min``/``max`` ("Accessor Bounds").  :func:`pack_glb` wraps the
JSON and the buffer in the GLB container ("GLB File Format Specification").
"""
from __future__ import annotations

import json
import struct

import numpy as np

__all__ = ["Builder", "pack_glb", "GLB_MAGIC", "COMPONENT", "ARRAY_BUFFER", "ELEMENT_ARRAY_BUFFER"]

GLB_MAGIC = 0x46546C67          # "glTF"
_JSON, _BIN = 0x4E4F534A, 0x004E4942
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
COMPONENT = {np.dtype(np.int8): 5120, np.dtype(np.uint8): 5121, np.dtype(np.int16): 5122,
             np.dtype(np.uint16): 5123, np.dtype(np.uint32): 5125, np.dtype(np.float32): 5126}
_KIND = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}


def _pad4(b: bytes, fill: bytes) -> bytes:
    return b + fill * (-len(b) % 4)


def _bounds(data: np.ndarray) -> tuple[list, list]:
    """Per-component min and max as JSON numbers: integers for integer types ("Accessor Bounds")."""
    cast = float if data.dtype.kind == "f" else int
    return [cast(v) for v in data.min(axis=0)], [cast(v) for v in data.max(axis=0)]


class Builder:
    """bufferViews and accessors over one binary buffer; every view starts 4-byte aligned."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, data: bytes, target: int | None = None, stride: int | None = None) -> int:
        """A bufferView of ``data`` (``target`` and ``byteStride`` only where the spec wants them)."""
        v = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if stride is not None:
            v["byteStride"] = stride
        if target is not None:
            v["target"] = target
        self.blob += _pad4(data, b"\0")
        self.views.append(v)
        return len(self.views) - 1

    def _accessor(self, acc: dict) -> int:
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def dense(self, array: np.ndarray, target: int | None = None, minmax: bool = False) -> int:
        """An accessor of ``array`` (N,) or (N, C); rows padded to a multiple of 4 bytes for vertex data.

        glTF "Data Alignment": each element of a vertex attribute starts on a
        4-byte boundary, so a BYTE VEC3 takes 4 bytes and a SHORT VEC3 8
        (``byteStride``); tightly packed data needs no stride.
        """
        a = np.ascontiguousarray(array)
        rows = a.reshape(len(a), -1)
        width = rows.shape[1] * a.dtype.itemsize
        stride = None
        if target == ARRAY_BUFFER and width % 4:
            stride = width + (-width % 4)
            padded = np.zeros((len(rows), stride), dtype=np.uint8)
            padded[:, :width] = rows.view(np.uint8).reshape(len(rows), width)
            data = padded.tobytes()
        else:
            data = a.tobytes()
        acc = {"bufferView": self.view(data, target, stride), "componentType": COMPONENT[a.dtype],
               "count": len(a), "type": _KIND[rows.shape[1]]}
        if minmax:
            acc["min"], acc["max"] = _bounds(rows)
        return self._accessor(acc)

    def sparse(self, count: int, indices: np.ndarray, values: np.ndarray, minmax: bool = False) -> int:
        """A sparse accessor of ``count`` elements, zero except ``values`` at ``indices`` ("Sparse Accessors").

        No ``bufferView``: the elements not listed are zeros.  The index and
        value views are tightly packed and have no ``target`` or ``byteStride``.
        """
        rows = values.reshape(len(values), -1)
        itype = np.uint16 if count <= 65536 else np.uint32
        acc = {"componentType": COMPONENT[values.dtype], "count": int(count), "type": _KIND[rows.shape[1]],
               "sparse": {"count": len(indices),
                          "indices": {"bufferView": self.view(indices.astype(itype).tobytes()),
                                      "componentType": COMPONENT[np.dtype(itype)]},
                          "values": {"bufferView": self.view(np.ascontiguousarray(values).tobytes())}}}
        if minmax:
            lo, hi = _bounds(rows)
            if len(indices) < count:            # the implicit zeros count too
                lo, hi = [min(v, 0) for v in lo], [max(v, 0) for v in hi]
            acc["min"], acc["max"] = lo, hi
        return self._accessor(acc)

    def sparse_or_dense(self, array: np.ndarray) -> int:
        """A SCALAR float accessor, sparse when that is smaller (morph weights: mostly zero)."""
        flat = np.ascontiguousarray(array, dtype=np.float32).reshape(-1)
        nz = np.flatnonzero(flat)
        isize = 2 if len(flat) <= 65536 else 4
        if 0 < len(nz) and len(nz) * (isize + 4) < 4 * len(flat):
            return self.sparse(len(flat), nz, flat[nz])
        return self.dense(flat)


def pack_glb(gltf: dict, blob: bytes) -> bytes:
    """The GLB container: 12-byte header, JSON chunk (space padded), BIN chunk (zero padded)."""
    js = _pad4(json.dumps(gltf, separators=(",", ":")).encode("utf-8"), b" ")
    body = _pad4(bytes(blob), b"\0")
    total = 12 + 8 + len(js) + 8 + len(body)
    return (struct.pack("<III", GLB_MAGIC, 2, total) + struct.pack("<II", len(js), _JSON) + js
            + struct.pack("<II", len(body), _BIN) + body)
