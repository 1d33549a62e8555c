"""The numeric limits of the syntax, in one place (docs/bitstream.md, clause 10 and the tables).

Every syntax element's legal range that is a named constant is defined here
once; the syntax structures, the decoding process, the encoder's option ranges
and the generated tables of the specification all import it from here, so that
a limit cannot read one value in the code and another in the text.
"""
from __future__ import annotations

#: Largest ``position_bits`` of the MESH unit: the first-frame grid has 2^bits steps (7.2).
MAX_POSITION_BITS = 18
#: Largest ``transform_linear_bits`` of an ANIMATION_SEGMENT (7.4.1): u(5), 0..20.
MAX_LINEAR_BITS = 20
#: Largest ``transform_translation_bits`` (7.4.1): u(4), 0..8.
MAX_TRANSLATION_BITS = 8
#: Largest ``residual_qstep`` (7.4.1), in units of 2^-4 grid steps.
MAX_RESIDUAL_QSTEP = (1 << 16) - 1
#: Largest |residual level| (7.4.2): |level| < 2^20.
LEVEL_BITS = 20
MAX_LEVEL = (1 << LEVEL_BITS) - 1
#: Largest number of frames of a segment, and so of the temporal DCT (8.5).
MAX_SEGMENT_FRAMES = 1024
#: Largest ``weight_bits`` of the SKINNING_MODEL unit (7.3).
MAX_WEIGHT_BITS = 12

__all__ = ["MAX_POSITION_BITS", "MAX_LINEAR_BITS", "MAX_TRANSLATION_BITS", "MAX_RESIDUAL_QSTEP",
           "LEVEL_BITS", "MAX_LEVEL", "MAX_SEGMENT_FRAMES", "MAX_WEIGHT_BITS"]
