"""End to end on a real animation of ../shared/data (skipped when absent)."""
from __future__ import annotations

import numpy as np

from conftest import shared_sequence
from face_sets import same_faces
from famc.conformance.metrics import kg_error
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import read_animation
from famc.encoder.pipeline import encode_animation


def test_horse_gallop_round_trip_at_default_quality():
    obj, pc2 = shared_sequence("horse-gallop")
    anim = read_animation(obj, pc2)
    result = encode_animation(anim.frames, anim.faces, EncoderConfig())
    decoded = decode(result.data)
    assert np.array_equal(decoded.frames, result.reconstruction)
    assert same_faces(decoded.faces, anim.faces)
    kg = kg_error(anim.frames, decoded.frames)
    assert 0.02 < kg < 0.3                               # visually lossless, not lossless
    bpvf = 8 * len(result.data) / (anim.frames.shape[0] * anim.frames.shape[1])
    assert bpvf < 6.6        # the MPEG reference's DCT mode needs 6.60 bpvf at KG 0.117 %
