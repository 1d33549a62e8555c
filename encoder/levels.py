"""The encoder's choice of level (informative; the limits are famc.bitstream.levels, Annex A).

The decoder only checks a stream against the level it names (``get_level``); which level a
stream names is the encoder's decision: the lowest that admits its sizes.
"""
from __future__ import annotations

from famc.bitstream.errors import LevelError
from famc.bitstream.levels import LEVELS, Level


def level_for(num_vertices: int, num_faces: int, num_frames: int, num_parts: int = 1,
              max_influences: int = 1, segment_frames: int = 1) -> Level:
    """The lowest level whose limits (Table A-1, famc.bitstream.levels.LEVELS) admit the given
    sizes: the encoder's choice of level_idc; LevelError beyond the largest level."""
    for level in LEVELS.values():
        if (num_vertices <= level.max_vertices and num_faces <= level.max_faces
                and num_frames <= level.max_frames and num_parts <= level.max_parts
                and max_influences <= level.max_influences
                and segment_frames <= level.max_segment_frames
                and num_vertices * segment_frames <= level.max_segment_samples):
            return level
    raise LevelError("animation exceeds the largest level", value=(num_vertices, num_faces, num_frames),
                     allowed=f"<= {max(LEVELS)} limits: {LEVELS[max(LEVELS)]}")


__all__ = ["level_for"]
