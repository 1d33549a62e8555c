"""glTF 2.0 input, accessors: typed views of the buffers ("Accessors", "Sparse Accessors").

:func:`read_accessor` follows the glTF 2.0 specification, clause 3.6:

* an accessor reads ``count`` elements of ``type`` (SCALAR, VEC2..4,
  MAT2..4) of one ``componentType`` from its ``bufferView`` at
  ``byteOffset``; consecutive elements are ``byteStride`` bytes apart (the
  view's, else tightly packed);
* matrix columns start on 4-byte boundaries (3.6.2.4 "Data Alignment"), so a
  MAT2 of bytes and a MAT3 of bytes or shorts have padding inside each element;
* ``normalized`` integers map to [0, 1] (unsigned: ``c / (2^n - 1)``) or
  [-1, 1] (signed: ``max(c / (2^(n-1) - 1), -1)``) (3.11, "Animations",
  and the table of KHR_mesh_quantization);
* a bufferView compressed with ``EXT_meshopt_compression`` is read from
  its decoded bytes (:mod:`~famc.encoder.formats.gltf_meshopt`);
* an accessor without ``bufferView`` is zeros; a ``sparse`` one then
  replaces the elements at ``indices`` (strictly increasing, unsigned) by
  ``values`` (tightly packed).

Results are float64 ``(count, components)`` arrays for float and
normalized accessors and int64 for plain integers (indices, joints), so
the arithmetic after them is the file's exact meaning, not a GPU's.
"""
from __future__ import annotations

import numpy as np

from famc.encoder.formats.gltf_container import Gltf, buffer_bytes
from famc.encoder.formats.gltf_meshopt import EXTENSION, decode_view

__all__ = ["read_accessor", "COMPONENT_TYPES", "TYPE_SIZES", "UNSIGNED"]

#: componentType -> numpy dtype ("Accessor Data Types").
COMPONENT_TYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
UNSIGNED = (5121, 5123, 5125)
#: type -> (columns, rows): the number of components is columns x rows.
TYPE_SIZES = {"SCALAR": (1, 1), "VEC2": (1, 2), "VEC3": (1, 3), "VEC4": (1, 4),
              "MAT2": (2, 2), "MAT3": (3, 3), "MAT4": (4, 4)}


def _layout(gltf: Gltf, acc: dict, where: str) -> tuple[np.dtype, int, int, int]:
    """``(dtype, columns, rows, bytes per column)`` of an accessor's elements."""
    ctype = acc.get("componentType")
    if ctype not in COMPONENT_TYPES:
        raise gltf.fail(f"{where}.componentType", f"{ctype!r} is not a glTF component type "
                        f"({', '.join(map(str, COMPONENT_TYPES))})")
    kind = acc.get("type")
    if kind not in TYPE_SIZES:
        raise gltf.fail(f"{where}.type", f"{kind!r} is not a glTF accessor type")
    dtype = np.dtype(COMPONENT_TYPES[ctype])
    cols, rows = TYPE_SIZES[kind]
    col_bytes = rows * dtype.itemsize
    if cols > 1:
        col_bytes += -col_bytes % 4                     # matrix columns are 4-byte aligned
    return dtype, cols, rows, col_bytes


def _view(gltf: Gltf, index: object, where: str) -> tuple[bytes, int, int, int | None]:
    """``(buffer bytes, view start, view length, byteStride or None)`` of ``bufferViews[index]``."""
    view = gltf.item("bufferViews", index, where)
    here = f"bufferViews[{index}]"
    ext = (view.get("extensions") or {}).get(EXTENSION) if isinstance(view.get("extensions"), dict) else None
    if ext is not None:                      # compressed: the view is its decoded bytes
        if index not in gltf.views:
            gltf.views[index] = decode_view(gltf, index, ext)   # type: ignore[arg-type]
        data = gltf.views[index]
        return data, 0, len(data), ext.get("byteStride") if isinstance(ext, dict) else None
    buf = gltf.integer(view, "buffer", here)
    data = buffer_bytes(gltf, buf, f"{here}.buffer")
    start = gltf.integer(view, "byteOffset", here, default=0)
    length = gltf.integer(view, "byteLength", here, minimum=1)
    if start + length > len(data):
        raise gltf.fail(here, f"bytes {start}..{start + length} run past the end of buffers[{buf}] "
                        f"({len(data)} bytes)")
    stride = view.get("byteStride")
    if stride is not None:
        stride = gltf.integer(view, "byteStride", here, minimum=4)
    return data, start, length, stride


def _strided(gltf: Gltf, view_index: object, offset: int, count: int, dtype: np.dtype, cols: int,
             rows: int, col_bytes: int, packed: bool, where: str) -> np.ndarray:
    """``count`` elements read from a buffer view -> ``(count, cols · rows)`` of ``dtype``."""
    data, start, length, stride = _view(gltf, view_index, f"{where}.bufferView")
    size = cols * col_bytes
    if stride is None or packed:
        stride = size
    elif stride < size:
        raise gltf.fail(where, f"byteStride {stride} of its bufferView is smaller than one "
                        f"element ({size} bytes)")
    end = offset + stride * (count - 1) + size
    if end > length:
        raise gltf.fail(where, f"{count} elements at byteOffset {offset} need {end} bytes of its "
                        f"bufferView, which has {length}")
    a = np.ndarray((count, cols, rows), dtype=dtype, buffer=data, offset=start + offset,
                   strides=(stride, col_bytes, dtype.itemsize))
    return a.reshape(count, cols * rows)


def _normalise(a: np.ndarray, normalized: bool) -> np.ndarray:
    """Integers as float64 after the spec's normalisation, or int64 when not normalised."""
    if a.dtype.kind == "f":
        return a.astype(np.float64)
    if not normalized:
        return a.astype(np.int64)
    top = float(np.iinfo(a.dtype).max)
    return np.maximum(a.astype(np.float64) / top, -1.0)


def _sparse(gltf: Gltf, out: np.ndarray, sparse: dict, layout: tuple, normalized: bool,
            where: str) -> None:
    """Apply a ``sparse`` substitution to ``out`` in place ("Sparse Accessors")."""
    here = f"{where}.sparse"
    n = gltf.integer(sparse, "count", here, minimum=1)
    idx, val = sparse.get("indices"), sparse.get("values")
    if not isinstance(idx, dict) or not isinstance(val, dict):
        raise gltf.fail(here, "needs the objects 'indices' and 'values'")
    ctype = idx.get("componentType")
    if ctype not in UNSIGNED:
        raise gltf.fail(f"{here}.indices.componentType", f"must be 5121, 5123 or 5125, got {ctype!r}")
    ids = _strided(gltf, idx.get("bufferView"), gltf.integer(idx, "byteOffset", f"{here}.indices", 0),
                   n, np.dtype(COMPONENT_TYPES[ctype]), 1, 1, np.dtype(COMPONENT_TYPES[ctype]).itemsize,
                   True, f"{here}.indices")[:, 0].astype(np.int64)
    if np.any(np.diff(ids) <= 0) or ids[-1] >= len(out):
        raise gltf.fail(f"{here}.indices", f"must increase strictly and stay below the count "
                        f"{len(out)}, got {ids[:8].tolist()}{'...' if n > 8 else ''}")
    dtype, cols, rows, col_bytes = layout
    values = _strided(gltf, val.get("bufferView"), gltf.integer(val, "byteOffset", f"{here}.values", 0),
                      n, dtype, cols, rows, col_bytes, True, f"{here}.values")
    out[ids] = _normalise(values, normalized)


def read_accessor(gltf: Gltf, index: object, where: str, types: tuple[str, ...] | None = None,
                  components: tuple[int, ...] | None = None) -> np.ndarray:
    """``accessors[index]`` (referenced at ``where``) as a ``(count, components)`` array.

    ``types`` and ``components`` restrict the accessor's ``type`` and
    ``componentType`` to what the caller's attribute allows (e.g. indices:
    SCALAR of 5121/5123/5125); anything else is refused naming both.
    """
    acc = gltf.item("accessors", index, where)
    here = f"accessors[{index}]"
    layout = _layout(gltf, acc, here)
    if types is not None and acc["type"] not in types:
        raise gltf.fail(here, f"type {acc['type']} cannot be {where} (expected {' or '.join(types)})")
    if components is not None and acc["componentType"] not in components:
        raise gltf.fail(here, f"componentType {acc['componentType']} cannot be {where} (expected "
                        f"{' or '.join(map(str, components))})")
    count = gltf.integer(acc, "count", here, minimum=1)
    normalized = bool(acc.get("normalized", False))
    if normalized and acc["componentType"] in (5125, 5126):
        raise gltf.fail(here, "only byte and short components can be normalized")
    dtype, cols, rows, col_bytes = layout
    if "bufferView" in acc:
        raw = _strided(gltf, acc["bufferView"], gltf.integer(acc, "byteOffset", here, 0), count,
                       dtype, cols, rows, col_bytes, False, here)
        out = _normalise(raw, normalized)
    else:
        try:                                            # zeros (then sparse): count is unchecked
            out = np.zeros((count, cols * rows),
                           dtype=np.float64 if normalized or dtype.kind == "f" else np.int64)
        except (MemoryError, ValueError):
            raise gltf.fail(here, f"count {count} is too large to hold in memory") from None
    if "sparse" in acc:
        if not isinstance(acc["sparse"], dict):
            raise gltf.fail(f"{here}.sparse", "must be an object")
        out = out.copy()
        _sparse(gltf, out, acc["sparse"], layout, normalized, here)
    return out
