"""glTF 2.0 input, the container: ``.glb`` and ``.gltf`` files, their buffers, the JSON's arrays.

What the glTF 2.0 specification (Khronos, 2.0.1) says and this module does:

* "GLB File Format Specification": a 12-byte header (magic ``glTF``,
  version 2, total length), a JSON chunk first, then optionally one BIN
  chunk; chunks are 4-byte aligned, unknown chunk types are skipped.  The
  BIN chunk is ``buffers[0]`` when that buffer has no ``uri``;
* "Buffers and Buffer Views", "URIs": a buffer's ``uri`` is a ``data:`` URI
  (base64) or a path relative to the ``.gltf``/``.glb`` file (percent-encoded);
  the data must hold at least ``byteLength`` bytes;
* "Specifying Extensions": an extension in ``extensionsRequired`` that the
  reader does not implement makes the file unreadable.  famc reads
  ``KHR_mesh_quantization`` (plain accessor types, nothing to decode) and
  ``EXT_meshopt_compression`` (:mod:`~famc.encoder.formats.gltf_meshopt`);
  ``KHR_draco_mesh_compression`` is refused with how to get a plain file.

Every refusal is an :class:`InputError` naming the file and the JSON path
(``meshes[0].primitives[1].indices``) of what is wrong.
"""
from __future__ import annotations

import base64
import binascii
import json
import os
import struct
import urllib.parse
from dataclasses import dataclass, field

from famc.encoder.errors import InputError
from famc.encoder.formats.files import read_input

__all__ = ["Gltf", "load_gltf", "buffer_bytes", "buffer_files", "GLB_MAGIC", "SUPPORTED_EXTENSIONS"]

GLB_MAGIC = 0x46546C67                   # b"glTF" little-endian
_JSON_CHUNK, _BIN_CHUNK = 0x4E4F534A, 0x004E4942
SUPPORTED_EXTENSIONS = frozenset({"KHR_mesh_quantization", "EXT_meshopt_compression"})
_COMPRESSION = {"KHR_draco_mesh_compression": ""}
_DECOMPRESS = ("re-export it uncompressed from a tool that reads it (Blender's glTF importer, "
               "three.js GLTFLoader)")


@dataclass
class Gltf:
    """A parsed glTF asset: its JSON, its buffers' bytes, and the name used in messages."""
    name: str
    json: dict
    buffers: list[bytes | None] = field(default_factory=list)   # loaded lazily, by index
    views: dict[int, bytes] = field(default_factory=dict)       # decompressed bufferViews

    def fail(self, where: str, what: str) -> InputError:
        """The error for ``what`` is wrong at JSON path ``where`` (returned, for ``raise``)."""
        return InputError(f"{self.name}: {where}: {what}" if where else f"{self.name}: {what}")

    def items(self, key: str) -> list:
        """The top-level array ``key`` (``meshes``, ``nodes``, ...), empty when absent."""
        value = self.json.get(key, [])
        if not isinstance(value, list):
            raise self.fail(key, f"must be an array, got {type(value).__name__}")
        return value

    def item(self, key: str, index: object, where: str) -> dict:
        """``json[key][index]``, refused when ``index`` (found at ``where``) is no valid index."""
        array = self.items(key)
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(array):
            raise self.fail(where, f"index {index!r} out of range: the file has {len(array)} {key}")
        obj = array[index]
        if not isinstance(obj, dict):
            raise self.fail(f"{key}[{index}]", f"must be an object, got {type(obj).__name__}")
        return obj

    def integer(self, obj: dict, key: str, where: str, default: int | None = None,
                minimum: int = 0) -> int:
        """A non-negative (``>= minimum``) integer property; ``default`` when absent (else required)."""
        value = obj.get(key, default)
        if value is None:
            raise self.fail(where, f"the required property {key!r} is missing")
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.fail(f"{where}.{key}", f"must be an integer >= {minimum}, got {value!r}")
        return value


def _chunks(name: str, data: bytes) -> tuple[bytes, bytes | None]:
    """The JSON and BIN chunks of a GLB ("GLB File Format Specification", "Chunks")."""
    if len(data) < 20:
        raise InputError(f"{name}: truncated GLB: {len(data)} bytes, less than a header and a chunk")
    magic, version, length = struct.unpack_from("<III", data)
    if magic != GLB_MAGIC:
        raise InputError(f"{name}: not a GLB file (no 'glTF' magic); a text glTF must be named .gltf")
    if version != 2:
        raise InputError(f"{name}: GLB container version {version}; famc reads glTF 2.0 only")
    if length > len(data):
        raise InputError(f"{name}: truncated GLB: the header says {length} bytes, the file has {len(data)}")
    pos, found = 12, []
    while pos + 8 <= length:
        size, kind = struct.unpack_from("<II", data, pos)
        if pos + 8 + size > length:
            raise InputError(f"{name}: truncated GLB: chunk {len(found)} of {size} bytes at byte "
                             f"{pos} runs past the end ({length} bytes)")
        found.append((kind, data[pos + 8:pos + 8 + size]))
        pos += 8 + size + (-size % 4)
    if not found or found[0][0] != _JSON_CHUNK:
        raise InputError(f"{name}: the first GLB chunk must be the JSON chunk")
    binary = found[1][1] if len(found) > 1 and found[1][0] == _BIN_CHUNK else None
    return found[0][1], binary


def _parse_json(name: str, text: bytes) -> dict:
    try:
        doc = json.loads(text.decode("utf-8").lstrip("\ufeff"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{name}: the glTF JSON cannot be parsed: {exc}") from None
    if not isinstance(doc, dict):
        raise InputError(f"{name}: the glTF JSON must be an object, got {type(doc).__name__}")
    return doc


def _check_asset(gltf: Gltf) -> None:
    """``asset.version`` 2.x ("Asset") and no required extension famc cannot read."""
    asset = gltf.json.get("asset")
    version = str(asset.get("version", "")) if isinstance(asset, dict) else ""
    if not version.startswith("2."):
        raise gltf.fail("asset.version", f"is {version or 'missing'}; famc reads glTF 2.0 files")
    for ext in gltf.json.get("extensionsRequired", []) or []:
        if ext in _COMPRESSION:
            raise gltf.fail("", f"uses {ext}, which famc does not decode; {_DECOMPRESS}"
                            f"{_COMPRESSION[ext]}")
        if ext not in SUPPORTED_EXTENSIONS:
            raise gltf.fail("", f"requires the extension {ext!r}, which famc does not implement")


def _data_uri(gltf: Gltf, uri: str, where: str) -> bytes:
    """The bytes of a ``data:[<mediatype>];base64,<data>`` URI ("URIs")."""
    head, comma, payload = uri.partition(",")
    if not comma or not head.endswith(";base64"):
        raise gltf.fail(where, "a data: URI must be base64 (data:application/octet-stream;base64,...)")
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        raise gltf.fail(where, "the data: URI is not valid base64") from None


def buffer_bytes(gltf: Gltf, index: int, where: str) -> bytes:
    """``buffers[index]``'s bytes: the GLB's BIN chunk, a data: URI or a file beside the asset."""
    buf = gltf.item("buffers", index, where)
    if gltf.buffers[index] is not None:
        return gltf.buffers[index]          # type: ignore[return-value]
    here = f"buffers[{index}]"
    length = gltf.integer(buf, "byteLength", here, minimum=1)
    uri = buf.get("uri")
    if uri is None:
        raise gltf.fail(here, "has no uri and is not the GLB's binary chunk (missing buffer)")
    if not isinstance(uri, str):
        raise gltf.fail(f"{here}.uri", f"must be a string, got {type(uri).__name__}")
    if uri.startswith("data:"):
        data = _data_uri(gltf, uri, f"{here}.uri")
    else:
        path = os.path.join(os.path.dirname(gltf.name), urllib.parse.unquote(uri))
        _, data = read_input(path, "a glTF buffer file")
    if len(data) < length:
        raise gltf.fail(here, f"byteLength is {length} but its data has {len(data)} bytes")
    gltf.buffers[index] = data
    return data


def load_gltf(name: str) -> Gltf:
    """Read ``name`` (``.glb`` or ``.gltf``) and check its header, JSON and required extensions."""
    _, data = read_input(name, "a .glb or .gltf file")
    if data[:4] == b"glTF":
        text, binary = _chunks(name, data)
    else:
        text, binary = data, None
    gltf = Gltf(name, _parse_json(name, text))
    _check_asset(gltf)
    gltf.buffers = [None] * len(gltf.items("buffers"))
    if binary is not None and gltf.buffers and "uri" not in gltf.item("buffers", 0, "buffers"):
        gltf.buffers[0] = binary
    return gltf


def buffer_files(name: str) -> list[str]:
    """The files a ``.gltf``'s buffers name (for the check that no output overwrites an input).

    Anything unreadable gives ``[]``: :func:`load_gltf` reports it when the input is read.
    """
    try:
        gltf = load_gltf(name)
        uris = [b.get("uri") for b in gltf.items("buffers") if isinstance(b, dict)]
    except InputError:
        return []
    return [os.path.join(os.path.dirname(name), urllib.parse.unquote(u)) for u in uris
            if isinstance(u, str) and not u.startswith("data:")]
