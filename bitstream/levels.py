"""Profiles and levels (clause 10): the sizes a conforming decoder must support.

A decoder compares every size a stream claims against its level *before* it
allocates anything for it, so a hostile header cannot make it reserve memory
the stream does not pay for.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from famc.bitstream.errors import LevelError


class Profile(IntEnum):
    """``profile_idc`` wire values (frozen), clause 10.1.

    Main: one triangle surface, positions only.  Asset: Main plus what
    production assets carry in the MESH unit (docs/mesh.md 7.2.1): polygons,
    vertex copies (UV seams decoded coincident), texture coordinates, materials.
    """
    MAIN = 1
    ASSET = 2


@dataclass(frozen=True)
class Level:
    """Limits of one ``level_idc`` (clause 10.2, Table 10-1)."""
    level_idc: int
    max_vertices: int
    max_faces: int
    max_frames: int
    max_parts: int
    max_influences: int
    max_segment_frames: int
    max_stream_bytes: int
    max_segment_samples: int     # num_vertices × segment_frames: a decoder's working memory


#: Table 10-1.  Level 1.0 fits the usual test animations (≤ 16 K vertices);
#: 2.0 a detailed character; 3.0 scanned or simulated surfaces.
LEVELS: dict[int, Level] = {
    10: Level(10, 1 << 14, 1 << 15, 1 << 12, 256, 8, 256, 64 << 20, 1 << 22),
    20: Level(20, 1 << 17, 1 << 18, 1 << 14, 1024, 16, 512, 1 << 30, 1 << 24),
    30: Level(30, 1 << 20, 1 << 21, 1 << 16, 4096, 16, 1024, 4 << 30, 1 << 26),
}


def get_level(level_idc: int, bitpos: int | None = None) -> Level:
    try:
        return LEVELS[level_idc]
    except KeyError:
        raise LevelError("unknown level", element="level_idc", bitpos=bitpos, value=level_idc,
                         allowed=str(sorted(LEVELS))) from None
