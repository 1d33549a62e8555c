"""A PCA coder of animations in the style of Alexa & Müller (2000), a peer of famc.

M. Alexa, W. Müller, *Representing animations by principal components*,
Eurographics 2000: the F frames, each a 3V-vector, minus the mean shape are
factored by a singular value decomposition ``D = U S Wᵀ``; the first K right
singular vectors are the basis, ``U S`` the per-frame coefficients.  This
coder makes it a stream with famc's own tools:

* the mean shape and the connectivity: famc's MESH unit (its grid, its
  connectivity and first-frame coder), in a two-unit famc stream;
* the basis ``B_k = s_k w_k / sqrt(F)`` (K × V × 3, grid units): a uniform
  quantiser of step ``delta / sqrt(K)`` (``delta`` = famc's residual step at
  the same ``qp``; the coefficients have unit RMS, so the K basis errors add
  up to ``delta²/12`` per coordinate) and famc's CABAC residual coder (:mod:`famc.bitstream.residual_kernels`, the basis
  index in place of the DCT frequency, mesh-neighbour contexts);
* the coefficients, refitted by least squares to the *quantised* basis (so
  the basis error is partly compensated), quantised per component with a
  step that gives each component the same share of the error, then
  differenced along time and coded by the same CABAC kernels.

K is the smallest count whose truncation error (the discarded singular
values) stays below the quantiser's error ``delta²/12`` per coordinate,
unless given.  Affine pre-alignment of the frames (Alexa & Müller §3) is
left out: famc's motion model is the stronger version of it.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from famc.bitstream import process
from famc.bitstream.cabac.coder import CabacDecoder, CabacEncoder
from famc.bitstream.errors import BitstreamError
from famc.bitstream.headers import EndOfStream, SequenceHeader
from famc.bitstream.mesh import MeshPayload
from famc.bitstream.residual_coding import ResidualCodec, decode_levels, encode_levels, lower_neighbours
from famc.bitstream.stream import DecodingContext, build_stream, parse_stream
from famc.bitstream.units import UnitType
from famc.encoder.config import EncoderConfig
from famc.encoder.formats import validate_animation
from famc.encoder.geometry import quantise_first_frame
from famc.encoder.levels import level_for

__all__ = ["PcaResult", "encode_pca", "decode_pca", "choose_components"]

_MAGIC = b"FPCA"
_HEAD = struct.Struct("<4sIIHf")          # magic, F, V, K, basis step (grid units)


@dataclass
class PcaResult:
    data: bytes
    reconstruction: np.ndarray     # (F, V, 3) float32, what decode_pca returns
    num_components: int
    mesh_bytes: int                # the famc stream of mean shape + connectivity


def choose_components(singular: np.ndarray, n_values: int, delta: float) -> int:
    """Smallest K >= 1 with ``sum_{k>=K} s_k² / n_values <= delta² / 12`` (truncation <= quantisation)."""
    tail = np.concatenate([np.cumsum((singular ** 2)[::-1])[::-1], [0.0]]) / n_values
    return max(1, int(np.argmax(tail <= delta * delta / 12.0)))


def _code_levels(levels: np.ndarray, faces: np.ndarray | None) -> bytes:
    """One CABAC block of (N, V, 3) levels with famc's residual coder."""
    codec = ResidualCodec()
    enc = CabacEncoder(codec.pre_ctx_state, capacity=max(1024, levels.size // 2))
    encode_levels(enc, np.ascontiguousarray(levels, dtype=np.int64),
                  lower_neighbours(faces, levels.shape[1]))
    return enc.finish()


def _decode_levels(data: bytes, start: int, end: int, shape: tuple[int, int, int],
                   faces: np.ndarray | None) -> np.ndarray:
    codec = ResidualCodec()
    dec = CabacDecoder(data, start, end, pre_ctx_state=codec.pre_ctx_state)
    levels, _ = decode_levels(dec, shape, lower_neighbours(faces, shape[1]))
    dec.finish()
    return levels


def _mesh_stream(mean: np.ndarray, faces: np.ndarray, bits: int) -> tuple[bytes, MeshPayload]:
    origin_bits, step_bits, q1 = quantise_first_frame(mean, bits)
    V, T = len(mean), len(faces)
    seq = SequenceHeader(level_idc=level_for(V, T, 1).level_idc, num_vertices=V, num_faces=T,
                         num_frames=1, segment_frames=1)
    ctx = DecodingContext()
    ctx.remember(UnitType.SEQUENCE_HEADER, seq)
    mesh = MeshPayload(ctx=ctx, origin=list(origin_bits), step=step_bits, position_bits=bits,
                       faces=faces, q1=q1)
    units = [(UnitType.SEQUENCE_HEADER, seq), (UnitType.MESH, mesh), (UnitType.END_OF_STREAM, EndOfStream())]
    return build_stream(units), mesh


def _reconstruct(mesh: MeshPayload, coeff: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """``origin + step · (q_mean + Σ_k a_tk B_k)`` as float32; shared by encoder and decoder."""
    F, K = coeff.shape
    V = mesh.q1.shape[0]
    grid = mesh.q1.astype(np.float64)[None] + (coeff @ basis.reshape(K, 3 * V)).reshape(F, V, 3)
    origin = np.array([process.float32_from_bits(b) for b in mesh.origin])
    return process.grid_to_positions(grid, origin, process.float32_from_bits(mesh.step))


def _coeff_steps(basis: np.ndarray, delta: float) -> np.ndarray:
    """Per-component coefficient step: each of K components adds delta²/(12 K) per coordinate."""
    K, V = basis.shape[:2]
    norm = np.sqrt((basis.reshape(K, -1) ** 2).sum(axis=1))
    return (delta * math.sqrt(3 * V / K) / np.maximum(norm, 1e-12)).astype(np.float32)


def encode_pca(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig | None = None,
               num_components: int | None = None) -> PcaResult:
    """Encode ``frames`` (F, V, 3) with the PCA coder at famc's ``cfg.qp`` (grid and step)."""
    frames, faces = validate_animation(frames, faces)
    F, V, _ = frames.shape
    X = frames.astype(np.float64)
    cfg = (cfg or EncoderConfig()).resolved()
    mesh_data, mesh = _mesh_stream(X.mean(axis=0), faces, cfg.position_bits)
    origin = np.array([process.float32_from_bits(b) for b in mesh.origin])
    step = process.float32_from_bits(mesh.step)
    diag_steps = float(np.linalg.norm(X[0].max(axis=0) - X[0].min(axis=0))) / step
    qstep = cfg.resolved(diagonal_steps=max(diag_steps, 1.0)).residual_qstep
    delta = qstep / 16.0                                     # grid units
    D = ((X - origin) / step - mesh.q1[None]).reshape(F, 3 * V)
    U, S, Wt = np.linalg.svd(D, full_matrices=False)
    K = min(num_components or choose_components(S, D.size, delta), len(S), 65535)
    # The coefficients have unit RMS, so each component's basis error adds its own
    # variance: a step delta / sqrt(K) keeps the K of them at delta²/12 together.
    bstep = np.float32(delta / math.sqrt(K))
    basis_lv = np.rint(S[:K, None] * Wt[:K] / (math.sqrt(F) * float(bstep))).astype(np.int64)
    basis_lv = basis_lv.reshape(K, V, 3)
    basis = basis_lv * float(bstep)
    Bm = basis.reshape(K, 3 * V)
    coeff = np.linalg.lstsq(Bm.T, D.T, rcond=None)[0].T      # (F, K) refit to the quantised basis
    steps = _coeff_steps(basis, delta)
    coeff_lv = np.rint(coeff / steps.astype(np.float64)).astype(np.int64)
    recon = _reconstruct(mesh, coeff_lv * steps.astype(np.float64), basis)
    diff = np.diff(coeff_lv, axis=0, prepend=0)               # coefficients move slowly in time
    pad = np.zeros((F, -(-K // 3) * 3), dtype=np.int64)
    pad[:, :K] = diff
    basis_block = _code_levels(basis_lv, faces)
    coeff_block = _code_levels(pad.reshape(F, -1, 3), None)
    head = _HEAD.pack(_MAGIC, F, V, K, bstep) + steps.astype("<f4").tobytes()
    lengths = struct.pack("<III", len(mesh_data), len(basis_block), len(coeff_block))
    data = head + lengths + mesh_data + basis_block + coeff_block
    return PcaResult(data, recon, K, len(mesh_data))


def decode_pca(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """``(frames (F, V, 3) float32, faces)`` of a stream of :func:`encode_pca`."""
    if len(data) < _HEAD.size or data[:4] != _MAGIC:
        raise BitstreamError("not a PCA peer stream", element="pca_magic", bitpos=0,
                             allowed=repr(_MAGIC))
    _, F, V, K, delta = _HEAD.unpack_from(data, 0)
    pos = _HEAD.size
    steps = np.frombuffer(data, dtype="<f4", count=K, offset=pos).astype(np.float64)
    pos += 4 * K
    n_mesh, n_basis, n_coeff = struct.unpack_from("<III", data, pos)
    pos += 12
    mesh = parse_stream(data[pos:pos + n_mesh]).of_type(UnitType.MESH)[0]
    pos += n_mesh
    basis = _decode_levels(data, pos, pos + n_basis, (K, V, 3), mesh.faces) * float(delta)
    pos += n_basis
    diff = _decode_levels(data, pos, pos + n_coeff, (F, -(-K // 3), 3), None).reshape(F, -1)[:, :K]
    coeff = np.cumsum(diff, axis=0) * steps
    return _reconstruct(mesh, coeff, basis), mesh.faces
