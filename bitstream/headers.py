"""Payloads of the sequence-level units (clause 7.1, 7.5, 7.6).

The sequence header states every size the rest of the stream relies on; each is
range-checked against the stream's level (clause 10) while it is parsed, before
anything is allocated for it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

from famc.bitstream.levels import Profile, get_level
from famc.bitstream.syntax import SyntaxEngine, syntax_structure

MD5_BYTES = 16


@dataclass
class SequenceHeader:
    """7.1 sequence_header(): sizes of the animation and its segmentation into segments."""
    profile_idc: int = int(Profile.MAIN)
    level_idc: int = 10
    num_vertices: int = 1
    num_faces: int = 0
    num_frames: int = 1
    segment_frames: int = 1
    frame_rate_present_flag: bool = False
    time_scale: int = 0
    num_units_in_frame: int = 0

    @property
    def num_segments(self) -> int:
        """Inferred (7.1): segments of ``segment_frames`` frames, the last one shorter."""
        return -(-self.num_frames // self.segment_frames)

    @property
    def fps(self) -> float | None:
        return self.time_scale / self.num_units_in_frame if self.frame_rate_present_flag else None

    def segment_range(self, index: int) -> tuple[int, int]:
        """Frames ``[first, end)`` of segment ``index`` (0-based)."""
        first = index * self.segment_frames
        return first, min(first + self.segment_frames, self.num_frames)


@syntax_structure("sequence_header")
def sequence_header(rw: SyntaxEngine, s: SequenceHeader) -> None:
    rw.u(s, "profile_idc", 8, int(Profile.MAIN), int(Profile.ASSET))
    pos = rw.pos
    rw.u(s, "level_idc", 8)
    level = get_level(s.level_idc, pos)
    rw.ue(s, "num_vertices", 1, level.max_vertices)
    rw.ue(s, "num_faces", 0, level.max_faces)
    rw.ue(s, "num_frames", 1, level.max_frames)
    rw.ue(s, "segment_frames", 1, min(level.max_segment_frames, s.num_frames,
                                      level.max_segment_samples // s.num_vertices))
    rw.flag(s, "frame_rate_present_flag")
    if s.frame_rate_present_flag:
        rw.u(s, "time_scale", 32, 1)
        rw.u(s, "num_units_in_frame", 32, 1)
    else:
        rw.infer(s, "time_scale", 0)
        rw.infer(s, "num_units_in_frame", 0)


class HashType(IntEnum):
    """``hash_type`` wire values (frozen)."""
    MD5 = 0


class HashScope(IntEnum):
    """``hash_scope``: what the decoded-output hash covers (7.5)."""
    ANIMATION = 0   # every frame of the stream
    SEGMENT = 1     # the frames of one segment


@dataclass
class DecodedHash:
    """7.5 decoded_hash(): MD5 of decoded positions (float32 little endian, frame, vertex, x y z)."""
    hash_type: int = int(HashType.MD5)
    hash_scope: int = int(HashScope.ANIMATION)
    segment_index: int = 0
    hash_value: bytes = field(default=bytes(MD5_BYTES))


@syntax_structure("decoded_hash")
def decoded_hash(rw: SyntaxEngine, s: DecodedHash) -> None:
    rw.u(s, "hash_type", 8, int(HashType.MD5), int(HashType.MD5))
    rw.u(s, "hash_scope", 8, 0, max(HashScope))
    if s.hash_scope == HashScope.SEGMENT:
        rw.ue(s, "segment_index")
    else:
        rw.infer(s, "segment_index", 0)
    rw.byte_alignment()
    rw.bytes(s, "hash_value", MD5_BYTES)


@dataclass
class EndOfStream:
    """7.6 end_of_stream(): an empty payload that marks a complete stream."""


@syntax_structure("end_of_stream")
def end_of_stream(rw: SyntaxEngine, s: EndOfStream) -> None:
    """Empty by definition: its presence tells a complete stream from a truncated one."""


def decoded_md5(positions) -> bytes:
    """7.5: the MD5 digest of decoded positions as binary32 little endian, frame, vertex, x y z."""
    import hashlib

    import numpy as np
    return hashlib.md5(np.ascontiguousarray(positions, dtype="<f4").tobytes()).digest()
