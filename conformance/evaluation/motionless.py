"""The ablation peer: famc with the motion model switched off (a temporal DCT of raw positions).

The stream is an ordinary famc stream, decoded by the ordinary decoder: one
part whose transform is the identity at every frame (``L = I``, ``T = c``,
:func:`famc.bitstream.process.identity_transforms`), so the skinning
prediction of every frame is the first decoded frame and the residual coder
codes the displacements ``q_t - q_1`` — the positions themselves up to a
constant, which the DCT's DC term absorbs.  Everything else (the geometry
grid, the first frame and connectivity, the dead-zone quantiser, the
temporal DCT, the CABAC residual coder, segments and hashes) is famc's at
the same ``qp``, so the rate difference to famc is what motion compensation
(segmentation, transforms and skinning weights) buys.
"""
from __future__ import annotations

import numpy as np

from famc.bitstream import process
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import validate_animation
from famc.encoder.assembly import assemble_stream
from famc.encoder.pipeline import build_model
from famc.encoder.segment_coding import encode_segment

__all__ = ["encode_motionless"]


def encode_motionless(frames: np.ndarray, faces: np.ndarray,
                      cfg: EncoderConfig | None = None) -> tuple[bytes, np.ndarray, int]:
    """``(stream, reconstruction (F, V, 3) float32, mesh_bytes)`` of famc without motion compensation.

    ``cfg`` is famc's configuration (its ``qp`` sets the grid and the residual
    step); the segmentation bound and the skinning weights are not used.
    """
    frames, faces = validate_animation(frames, faces)
    cfg = (cfg or EncoderConfig()).resolved()
    F, V, _ = frames.shape
    model, _, cfg = build_model(frames, faces, cfg, None, labels=np.zeros(V, dtype=np.int64))
    ident = process.identity_transforms(model.centroids, cfg.linear_bits, cfg.translation_bits)
    seq = model.ctx.seq

    def coded():
        for index in range(seq.num_segments):
            first, end = seq.segment_range(index)
            tq = np.ascontiguousarray(np.broadcast_to(ident[None], (end - first,) + ident.shape))
            yield encode_segment(model, tq, index, cfg)
    data, recon, _, sizes, _ = assemble_stream(model, coded(), crc=cfg.crc, hashes=cfg.hashes)
    return data, recon, sizes["MESH"]
