"""7.4 animation_segment(): the transforms and residuals of one segment of frames.

A segment decodes independently of the other segments given the sequence
header, the mesh and the skinning model: its transforms are predicted along
time from the identity (``famc.bitstream.transform_coding``) and its residuals
are a temporal DCT of its own frames (``famc.bitstream.residual_coding``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from famc.bitstream.limits import MAX_LINEAR_BITS, MAX_RESIDUAL_QSTEP, MAX_TRANSLATION_BITS
from famc.bitstream.residual_coding import ResidualCodec
from famc.bitstream.stream import DecodingContext, register_payload
from famc.bitstream.syntax import SyntaxEngine, syntax_structure
from famc.bitstream.transform_coding import TransformCodec
from famc.bitstream.units import UnitType

TRANSFORMS = TransformCodec(ctx_base=0)
RESIDUALS = ResidualCodec(ctx_base=TRANSFORMS.num_contexts)
SEGMENT_PRE_CTX_STATE = np.concatenate([TRANSFORMS.pre_ctx_state, RESIDUALS.pre_ctx_state]).astype(np.uint8)



@dataclass
class AnimationSegmentPayload:
    """Transforms ``tq`` (N, K, 12), their prediction modes ``transform_pred_mode`` (3,), parent
    innovation weights ``parent_innovation_weight`` (3,) and residual levels ``levels`` (N, V, 3)
    of one segment."""
    ctx: DecodingContext | None = field(default=None, repr=False, compare=False)
    segment_index: int = 0
    transform_linear_bits: int = 16
    transform_translation_bits: int = 4
    residual_qstep: int = 16
    transform_pred_mode: Any = None
    parent_innovation_weight: Any = None
    tq: Any = None
    levels: Any = None

    @property
    def num_frames(self) -> int:
        first, end = self.ctx.seq.segment_range(self.segment_index)
        return end - first

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, AnimationSegmentPayload):
            return NotImplemented
        return ((self.segment_index, self.transform_linear_bits, self.transform_translation_bits,
                 self.residual_qstep) == (other.segment_index, other.transform_linear_bits,
                                          other.transform_translation_bits, other.residual_qstep)
                and np.array_equal(self.transform_pred_mode, other.transform_pred_mode)
                and np.array_equal(self.parent_innovation_weight, other.parent_innovation_weight)
                and np.array_equal(self.tq, other.tq) and np.array_equal(self.levels, other.levels))


@syntax_structure("animation_segment")
def animation_segment(rw: SyntaxEngine, s: AnimationSegmentPayload) -> None:
    rw.ue(s, "segment_index", 0, s.ctx.seq.num_segments - 1)
    rw.u(s, "transform_linear_bits", 5, 0, MAX_LINEAR_BITS)
    rw.u(s, "transform_translation_bits", 4, 0, MAX_TRANSLATION_BITS)
    rw.ue(s, "residual_qstep", 1, MAX_RESIDUAL_QSTEP)
    rw.cabac_begin("segment_data", SEGMENT_PRE_CTX_STATE)
    rw.ae_block(s, "tq", TRANSFORMS, name="segment_transforms")
    rw.ae_block(s, "levels", RESIDUALS, name="segment_residuals")
    rw.cabac_end("segment_data")


register_payload(UnitType.ANIMATION_SEGMENT, animation_segment, AnimationSegmentPayload)
