"""Every unit payload of the specification, imported so that each registers its syntax.

Importing this module makes :data:`famc.bitstream.stream.PAYLOAD_SYNTAX` complete;
the decoder, ``famc-trace`` and the specification generator rely on that.
"""
from __future__ import annotations

from famc.bitstream.headers import DecodedHash, EndOfStream, SequenceHeader
from famc.bitstream.mesh import MeshPayload
from famc.bitstream.segment import AnimationSegmentPayload
from famc.bitstream.skinning_model import SkinningModelPayload

__all__ = ["AnimationSegmentPayload", "DecodedHash", "EndOfStream", "MeshPayload", "SequenceHeader",
           "SkinningModelPayload"]
