"""The stream of an encode: the model's sequence-level units, then every segment with its decoded
hashes (docs/bitstream.md), serialised unit by unit as the segments come."""
from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING, Callable, Iterable

import numpy as np

from famc.bitstream import process
from famc.bitstream.headers import DecodedHash, EndOfStream, HashScope, decoded_md5
from famc.bitstream.payloads import AnimationSegmentPayload
from famc.bitstream.stream import build_stream
from famc.bitstream.units import UnitType

if TYPE_CHECKING:
    from famc.encoder.pipeline import _Model


def assemble_stream(model: _Model, segments: Iterable[tuple[AnimationSegmentPayload, np.ndarray]], *,
                    crc: bool = True, hashes: bool = True,
                    on_segment: Callable[[int, np.ndarray], None] | None = None
                    ) -> tuple[bytes, np.ndarray | None, str, dict[str, int], dict[str, int]]:
    """The stream of ``model``'s sequence-level units and the coded ``segments`` (in order).

    Each segment comes with its grid reconstruction; returns the stream, the
    reconstructed positions (F, V, 3) float32 and their MD5 (hex), the bytes
    per unit type and the bits per bulk CABAC structure.  With ``hashes``, a decoded-output MD5
    follows every segment and the whole animation.  Each unit is serialised as
    it comes, so only the bytes of the segments stay.  With ``on_segment``, the
    reconstruction is not kept (None is returned in its place): each segment's
    positions go to ``on_segment(first frame, positions)`` instead, and the MD5
    is accumulated.
    """
    seq = model.ctx.seq
    out = _Units(crc)
    for unit_type, payload in [(UnitType.SEQUENCE_HEADER, seq), (UnitType.MESH, model.mesh),
                               (UnitType.SKINNING_MODEL, model.skin)]:
        written = model.written.get(unit_type)
        out.add(unit_type, payload, written[1:] if written is not None and written[0] is payload else None)
    layout = model.layout
    V_out = seq.num_vertices if layout is None else layout.num_output_vertices
    recon = np.empty((seq.num_frames, V_out, 3), dtype=np.float32) if on_segment is None else None
    md5 = hashlib.md5()             # 7.5 over every frame: the same bytes as decoded_md5(recon)
    origin = np.array([process.float32_from_bits(b) for b in model.mesh.origin])
    step = process.float32_from_bits(model.mesh.step)
    for index, (payload, q) in enumerate(segments):
        first, end = seq.segment_range(index)
        positions = process.grid_to_positions(q, origin, step)
        positions = np.ascontiguousarray(positions if layout is None else layout.expand(positions),
                                         dtype=np.float32)
        if recon is not None:
            recon[first:end] = positions
        else:
            on_segment(first, positions)
        md5.update(positions.astype("<f4", copy=False).tobytes())
        out.add(UnitType.ANIMATION_SEGMENT, payload)
        if hashes:
            out.add(UnitType.DECODED_HASH, DecodedHash(
                hash_scope=int(HashScope.SEGMENT), segment_index=index,
                hash_value=decoded_md5(positions)))
    digest = md5.digest()
    if hashes:
        out.add(UnitType.DECODED_HASH, DecodedHash(hash_value=digest))
    out.add(UnitType.END_OF_STREAM, EndOfStream())
    data, sizes, blocks = out.finish()
    return data, recon, digest.hex(), sizes, blocks


def serialised(unit_type: UnitType, payload: object) -> tuple[bytes, dict[str, int]]:
    """``payload``'s unit body and the bits of each of its bulk CABAC structures."""
    from famc.bitstream.stream import write_payload
    blocks: dict[str, int] = {}
    return write_payload(unit_type, payload, blocks), blocks


class _Units:
    """The stream's units serialised one by one: their bytes, bytes per unit type (unit
    headers and CRCs included) and bits per bulk block."""

    def __init__(self, crc: bool) -> None:
        self.crc = crc
        self.sizes: dict[str, int] = {"STREAM_HEADER": 5}
        self.blocks: dict[str, int] = {}
        self.raw: list[tuple[UnitType, bytes]] = []

    def add(self, unit_type: UnitType, obj: object,
            written: tuple[bytes, dict[str, int]] | None = None) -> None:
        """Serialise ``obj``; ``written``: its :func:`serialised` form, made before."""
        from famc.bitstream.units import UNIT_CRC_BYTES, UNIT_HEADER_BYTES
        body, blocks = written if written is not None else serialised(unit_type, obj)
        for name, bits in blocks.items():
            self.blocks[name] = self.blocks.get(name, 0) + bits
        self.raw.append((unit_type, body))
        name = UnitType(unit_type).name
        self.sizes[name] = (self.sizes.get(name, 0) + len(body) + UNIT_HEADER_BYTES
                            + (UNIT_CRC_BYTES if self.crc else 0))

    def finish(self) -> tuple[bytes, dict[str, int], dict[str, int]]:
        return build_stream(self.raw, crc=self.crc), self.sizes, self.blocks
