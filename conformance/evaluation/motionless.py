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

from famc.bitstream import dct, process
from famc.bitstream.payloads import AnimationSegmentPayload
from famc.bitstream.headers import DecodedHash, EndOfStream, HashScope, decoded_md5
from famc.bitstream.stream import build_stream, write_payload
from famc.bitstream.units import UNIT_CRC_BYTES, UNIT_HEADER_BYTES, UnitType
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import validate_animation
from famc.encoder import residuals
from famc.encoder.pipeline import build_model

__all__ = ["encode_motionless"]


def _segment(model: object, tq: np.ndarray, index: int, cfg: EncoderConfig) -> tuple[AnimationSegmentPayload, np.ndarray]:
    """Segment ``index`` with transforms ``tq`` (N, 1, 12): payload and grid reconstruction (int64).

    The normative prediction (8.4) of the identity is the first decoded frame;
    the residual goes through famc's forward DCT, dead-zone quantiser and the
    normative inverse, exactly as in the encoder's closed loop.
    """
    first, end = model.ctx.seq.segment_range(index)
    skin = model.skin
    P = process.predict(tq, model.mesh.q1, model.centroids, skin.influences, skin.weights,
                        skin.weight_bits, cfg.linear_bits, cfg.translation_bits)
    levels = residuals.quantise(residuals.forward_dct(model.grid[first:end] - P), cfg.residual_qstep,
                                deadzone=cfg.deadzone)
    payload = AnimationSegmentPayload(ctx=model.ctx, segment_index=index,
                                      transform_linear_bits=cfg.linear_bits,
                                      transform_translation_bits=cfg.translation_bits,
                                      residual_qstep=cfg.residual_qstep, tq=tq, levels=levels)
    return payload, P + dct.inverse_dct(levels, cfg.residual_qstep)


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
    units: list[tuple[UnitType, object]] = [(UnitType.SEQUENCE_HEADER, seq), (UnitType.MESH, model.mesh),
                                            (UnitType.SKINNING_MODEL, model.skin)]
    origin = np.array([process.float32_from_bits(b) for b in model.mesh.origin])
    step = process.float32_from_bits(model.mesh.step)
    recon = np.empty(frames.shape, dtype=np.float32)
    for index in range(seq.num_segments):
        first, end = seq.segment_range(index)
        tq = np.ascontiguousarray(np.broadcast_to(ident[None], (end - first,) + ident.shape))
        payload, q = _segment(model, tq, index, cfg)
        recon[first:end] = process.grid_to_positions(q, origin, step)
        units.append((UnitType.ANIMATION_SEGMENT, payload))
        if cfg.hashes:
            units.append((UnitType.DECODED_HASH, DecodedHash(
                hash_scope=int(HashScope.SEGMENT), segment_index=index,
                hash_value=decoded_md5(recon[first:end]))))
    if cfg.hashes:
        units.append((UnitType.DECODED_HASH, DecodedHash(hash_value=decoded_md5(recon))))
    units.append((UnitType.END_OF_STREAM, EndOfStream()))
    bodies = [(t, write_payload(t, obj)) for t, obj in units]
    mesh_bytes = sum(len(b) + UNIT_HEADER_BYTES + (UNIT_CRC_BYTES if cfg.crc else 0)
                     for t, b in bodies if t == UnitType.MESH)
    return build_stream(bodies, crc=cfg.crc), recon, mesh_bytes
