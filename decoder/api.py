"""The decoder: famc stream in, frames out, segment by segment (clause 4 and 8).

The sequence-level units (sequence header, mesh, skinning model) are decoded
once; then each animation segment needed for the requested frames is decoded
on its own, so memory stays bounded by one segment plus the output, and a
player can start at any segment.  Decoded-hash units are checked when present.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import BinaryIO, Iterator, Union

import numpy as np

from famc.bitstream import payloads, process  # noqa: F401  (payloads registers every unit syntax)
from famc.bitstream.errors import BitstreamError, ChecksumError, LevelError
from famc.bitstream.levels import get_level
from famc.bitstream.headers import HashScope, SequenceHeader, decoded_md5
from famc.bitstream.stream import DecodingContext, check_unit_order, parse_payload
from famc.bitstream.surface import Surface
from famc.bitstream.units import Unit, UnitType, split_units


@dataclass
class Animation:
    """Decoded frames ``[first_frame, first_frame + F)`` of an animation.

    ``frames`` and ``faces`` are over the output vertices (the input's, seam
    copies included); ``surface`` holds an Asset-profile stream's polygons,
    texture coordinates and materials (None for a Main-profile stream: the
    faces are all there is).
    """
    frames: np.ndarray                 # (F, V, 3) float32
    faces: np.ndarray                  # (T, 3) int64 triangles (a polygon's fan, 8.1.4)
    fps: float | None = None
    first_frame: int = 0
    num_frames_total: int = 0
    num_vertices: int = 0
    surface: Surface | None = None


class _Stream:
    """A stream cut into units with its sequence-level payloads decoded."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.units = split_units(data)
        if self.units[0].unit_type != UnitType.SEQUENCE_HEADER:
            raise BitstreamError("a stream starts with a sequence_header unit", element="unit_type",
                                 bitpos=self.units[0].bitpos, value=self.units[0].unit_type)
        self.ctx = DecodingContext()
        self._parse(self.units[0])
        level = get_level(self.seq.level_idc)
        if len(data) > level.max_stream_bytes:   # clause 10.2: checked before decoding anything else
            raise LevelError("stream larger than its level allows", element="level_idc",
                             value=f"{len(data)} bytes",
                             allowed=f"<= {level.max_stream_bytes} bytes at level {level.level_idc}")
        self.segment_units = check_unit_order(self.units, self.seq)
        for unit in self.units:
            if unit.unit_type in (UnitType.MESH, UnitType.SKINNING_MODEL):
                self._parse(unit)
        self.mesh = self.ctx.get(UnitType.MESH)
        self.skin = self.ctx.get(UnitType.SKINNING_MODEL)
        self.centroids = process.part_centroids(self.mesh.q1, self.skin.labels, self.skin.num_parts)
        self.origin = np.array([process.float32_from_bits(b) for b in self.mesh.origin])
        self.step = process.float32_from_bits(self.mesh.step)
        self.hashes = self._hashes()

    @property
    def seq(self) -> SequenceHeader:
        return self.ctx.seq

    def _parse(self, unit: Unit) -> object:
        obj, _ = parse_payload(self.data, unit, self.ctx)
        self.ctx.remember(unit.unit_type, obj)
        return obj

    def _hashes(self) -> dict[int | None, tuple[bytes, int]]:
        """Decoded-hash units by segment index (None: the whole animation)."""
        found: dict[int | None, tuple[bytes, int]] = {}
        for unit in self.units:
            if unit.unit_type == UnitType.DECODED_HASH:
                h, _ = parse_payload(self.data, unit, self.ctx)
                key = h.segment_index if h.hash_scope == HashScope.SEGMENT else None
                found[key] = (h.hash_value, unit.bitpos)
        return found

    def decode_segment(self, index: int) -> np.ndarray:
        """Positions (N, V, 3) float32 of segment ``index`` (8.3-8.6)."""
        unit = self.segment_units[index]
        seg, _ = parse_payload(self.data, unit, self.ctx)
        if seg.segment_index != index:
            raise BitstreamError("segment out of order", element="segment_index",
                                 bitpos=unit.payload_bitpos, value=seg.segment_index, allowed=str(index))
        q = process.reconstruct_segment(seg, self.mesh.q1, self.centroids, self.skin)
        positions = process.output_positions(process.grid_to_positions(q, self.origin, self.step),
                                             self.mesh.coded_index)
        self._check_hash(index, positions)
        return positions

    @property
    def num_output_vertices(self) -> int:
        return self.mesh.output_vertices

    def animation(self, frames: np.ndarray, a: int) -> Animation:
        """The decoded ``frames`` (starting at frame ``a``) with the stream's description."""
        seq = self.seq
        return Animation(frames, self.mesh.faces, seq.fps, a, seq.num_frames, self.num_output_vertices,
                         self.mesh.surface())

    def covering(self, a: int, b: int) -> Iterator[tuple[int, np.ndarray]]:
        """``(first frame, positions)`` of each segment that holds a frame of ``[a, b)``."""
        seg_frames = self.seq.segment_frames
        for index in range(a // seg_frames, (b - 1) // seg_frames + 1):
            yield self.seq.segment_range(index)[0], self.decode_segment(index)

    def _check_hash(self, key: int | None, positions: np.ndarray) -> None:
        if key in self.hashes:
            expected, bitpos = self.hashes[key]
            got = decoded_md5(positions)
            if got != expected:
                scope = "the animation" if key is None else f"segment {key}"
                raise ChecksumError(f"decoded output of {scope} does not match its MD5",
                                    element="hash_value", bitpos=bitpos, value=got.hex(),
                                    allowed=expected.hex())


def _frame_range(frames: tuple[int, int] | None, total: int) -> tuple[int, int]:
    """``frames`` as ``(a, b)``, 0 <= a < b <= total; ``None`` means all; ``b = None`` the end."""
    from famc.decoder.errors import DecodeOptionError
    if frames is None:
        return 0, total
    try:
        a, b = frames
    except (TypeError, ValueError):
        raise DecodeOptionError(f"frames must be a pair (first, end) of frame numbers, got "
                                f"{frames!r}") from None
    b = total if b is None else b
    for value in (a, b):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise DecodeOptionError(f"frames must be a pair of integers (first, end), got {frames!r}")
    a, b = int(a), int(b)
    if not 0 <= a < b <= total:
        raise DecodeOptionError(f"frames {a}:{b} outside the animation's 0:{total}")
    return a, b


def _blocks(stream: _Stream, a: int, b: int) -> Iterator[np.ndarray]:
    """The decoded frames ``[a, b)`` as consecutive blocks, one segment at a time."""
    for first, positions in stream.covering(a, b):
        yield positions[max(first, a) - first:min(first + len(positions), b) - first]


#: What ``decode`` and ``iter_frames`` take as a stream.
Source = Union[bytes, bytearray, memoryview, str, "os.PathLike[str]", BinaryIO]


def stream_bytes(source: Source) -> bytes:
    """The bytes of a stream given as bytes, a path (str or os.PathLike) or a binary file object.

    A str is always a path; a file object must be open in binary mode (its
    ``read()`` returns bytes) and is read from its current position to the end.
    Raises :class:`~famc.decoder.errors.DecodeOptionError` (one line) otherwise.
    """
    from famc.decoder.errors import DecodeOptionError
    if isinstance(source, (bytes, bytearray, memoryview)):
        return bytes(source)
    if isinstance(source, (str, os.PathLike)):
        name = os.fsdecode(source)
        try:
            with open(name, "rb") as f:
                return f.read()
        except (OSError, ValueError) as exc:       # ValueError: a NUL in the name
            reason = "no such file" if isinstance(exc, FileNotFoundError) else (
                getattr(exc, "strerror", None) or str(exc))
            raise DecodeOptionError(f"{name!r}: cannot read the stream: {reason}") from None
    read = getattr(source, "read", None)
    if callable(read):
        data = read()
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise DecodeOptionError(f"the stream's file object returned {type(data).__name__}, not "
                                    "bytes: open it in binary mode ('rb')")
        return bytes(data)
    raise DecodeOptionError(f"a stream is bytes, a path or a binary file object, got "
                            f"{type(source).__name__}")


def iter_frames(source: Source, frames: tuple[int, int] | None = None
                ) -> tuple[Animation, Iterator[np.ndarray]]:
    """The streaming reader: the animation's description and its decoded frames, segment by segment.

    ``source`` is the stream (bytes, a path or a binary file object, as for
    :func:`decode`).  Returns ``(info, blocks)``: ``info`` is the
    :class:`Animation` with ``frames`` left empty (shape ``(b - a, 0, 3)``)
    but ``faces``, ``fps``, ``first_frame``, ``num_frames_total``,
    ``num_vertices`` and ``surface`` filled; ``blocks`` yields the decoded
    frames ``[a, b)`` (all by default) as consecutive float32 arrays of
    shape (n, V, 3), one per segment covering them (clause 8), so memory
    stays bounded by one segment whatever the animation's length.  Each
    segment's decoded-hash unit is checked as it is decoded.
    """
    stream = _Stream(stream_bytes(source))
    seq = stream.seq
    a, b = _frame_range(frames, seq.num_frames)
    info = stream.animation(np.empty((b - a, 0, 3), dtype=np.float32), a)
    return info, _blocks(stream, a, b)


def decode(source: Source, frames: tuple[int, int] | None = None) -> Animation:
    """``famc.decoder.decode``: the decoded frames ``[a, b)`` (all by default) and the faces.

    ``source`` is the stream as bytes, a path (str or os.PathLike) or a binary
    file object; ``frames`` a pair ``(a, b)`` of 0-based frame numbers, ``b``
    excluded (``None`` for the end).  :func:`iter_frames` decodes segment by
    segment instead, in bounded memory.
    """
    stream = _Stream(stream_bytes(source))
    seq = stream.seq
    a, b = _frame_range(frames, seq.num_frames)
    V = stream.num_output_vertices
    try:
        out = np.empty((b - a, V, 3), dtype=np.float32)
    except MemoryError:
        # The level bounds V and F, not the product (clause 10): say how to decode in pieces.
        from famc.decoder.errors import DecodeOptionError
        raise DecodeOptionError(f"{b - a} frames of {V} vertices "
                                f"({12 * (b - a) * V} bytes) do not fit in memory; "
                                "decode a frame range (--frames A:B) or segment by segment "
                                "(famc.decoder.iter_frames)") from None
    at = 0
    for block in _blocks(stream, a, b):
        out[at:at + len(block)] = block
        at += len(block)
    if (a, b) == (0, seq.num_frames):
        stream._check_hash(None, out)
    return stream.animation(out, a)
