"""The methods famc-eval compares: famc and its peers, each run as encode -> decode -> measure.

Every method maps ``(frames, faces, setting, state)`` to a :class:`Coded`:
the bytes it would store, the bytes of the first frame and connectivity
(where it has them apart), the decoded animation in the input's vertex
order, and the measured encode and decode times.  ``state`` is shared by
the methods of one sequence: famc leaves its part count per ``qp`` there,
which the k-means peer reuses ("the same number of parts").

* ``famc``: the codec (:func:`famc.encoder.pipeline.encode_animation`), decoded
  by :func:`famc.decoder.decode`; setting = ``qp``.
* ``kmeans``: famc with its motion-based segmentation replaced by k-means of
  the vertex trajectories (the paper's Fig. 3 k-means skinning); setting = ``qp``.
* ``dct``: famc with the motion model off (:mod:`.motionless`); setting = ``qp``.
* ``pca``: the Alexa & Müller PCA coder (:mod:`.pca`); setting = ``qp``.
* ``draco``: Draco per frame (:mod:`.draco`); setting = quantisation bits.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.cluster.vq import kmeans2

from famc.bitstream.headers import decoded_md5
from famc.decoder import decode
from famc.encoder.config import EncoderConfig
from famc.encoder.pipeline import encode_animation

__all__ = ["Coded", "METHODS", "DEFAULT_SETTINGS", "kmeans_labels", "run_method"]

#: k-means iterations and seed (seeded, so a sweep is reproducible).
KMEANS_ITER, KMEANS_SEED = 30, 0


@dataclass
class Coded:
    nbytes: int
    mesh_bytes: int | None        # first frame + connectivity, when the method has them apart
    decoded: np.ndarray           # (F, V, 3) in the input's vertex order
    encode_s: float
    decode_s: float
    parts: int | None = None
    exact: bool | None = None     # decoder output == encoder's reconstruction (bit for bit)


def kmeans_labels(frames: np.ndarray, num_parts: int, seed: int = KMEANS_SEED) -> np.ndarray:
    """Parts by k-means of the vertex trajectories: each vertex is its (3F,) path, k-means++ start."""
    F, V, _ = frames.shape
    paths = np.ascontiguousarray(np.asarray(frames, dtype=np.float64).transpose(1, 0, 2).reshape(V, 3 * F))
    k = int(min(max(num_parts, 1), V))
    _, labels = kmeans2(paths, k, iter=KMEANS_ITER, minit="++", seed=seed)
    return labels.astype(np.int64)


def _famc_stream(data: bytes, recon: np.ndarray, t_enc: float, mesh_bytes: int,
                 parts: int | None) -> Coded:
    t0 = time.perf_counter()
    anim = decode(data)
    t_dec = time.perf_counter() - t0
    exact = decoded_md5(anim.frames) == decoded_md5(recon)
    return Coded(len(data), mesh_bytes, anim.frames, t_enc, t_dec, parts, exact)


def _famc(frames: np.ndarray, faces: np.ndarray, qp: int,
          make_labels: Callable[[], np.ndarray] | None = None) -> Coded:
    """famc at ``qp``; ``make_labels`` (timed with the encoder) imposes a partition."""
    t0 = time.perf_counter()
    labels = None if make_labels is None else make_labels()
    r = encode_animation(frames, faces, EncoderConfig(qp=int(qp)), labels=labels)
    t_enc = time.perf_counter() - t0
    return _famc_stream(r.data, r.reconstruction, t_enc, r.mesh_bytes, r.num_parts)


def run_famc(frames: np.ndarray, faces: np.ndarray, qp: int, state: dict) -> Coded:
    coded = _famc(frames, faces, qp)
    state.setdefault("famc_parts", {})[int(qp)] = coded.parts
    return coded


def run_kmeans(frames: np.ndarray, faces: np.ndarray, qp: int, state: dict) -> Coded:
    parts = state.get("famc_parts", {}).get(int(qp))
    if parts is None:                 # famc not run at this qp: run it for its part count
        parts = run_famc(frames, faces, qp, state).parts
    return _famc(frames, faces, qp, make_labels=lambda: kmeans_labels(frames, parts))


def run_dct(frames: np.ndarray, faces: np.ndarray, qp: int, state: dict) -> Coded:
    from famc.conformance.evaluation.motionless import encode_motionless
    t0 = time.perf_counter()
    data, recon, mesh_bytes = encode_motionless(frames, faces, EncoderConfig(qp=int(qp)))
    return _famc_stream(data, recon, time.perf_counter() - t0, mesh_bytes, 1)


def run_pca(frames: np.ndarray, faces: np.ndarray, qp: int, state: dict) -> Coded:
    from famc.conformance.evaluation.pca import decode_pca, encode_pca
    t0 = time.perf_counter()
    r = encode_pca(frames, faces, EncoderConfig(qp=int(qp)))
    t1 = time.perf_counter()
    decoded, _ = decode_pca(r.data)
    t2 = time.perf_counter()
    return Coded(len(r.data), r.mesh_bytes, decoded, t1 - t0, t2 - t1, r.num_components,
                 bool(np.array_equal(decoded, r.reconstruction)))


def run_draco(frames: np.ndarray, faces: np.ndarray, bits: int, state: dict) -> Coded:
    from famc.conformance.evaluation.draco import encode_decode_draco
    r = encode_decode_draco(frames, faces, int(bits))
    return Coded(r.nbytes, None, r.decoded, r.encode_s, r.decode_s)


METHODS: dict[str, Callable[..., Coded]] = {"famc": run_famc, "kmeans": run_kmeans, "dct": run_dct,
                                            "pca": run_pca, "draco": run_draco}

#: The default sweep of each method, chosen so the KG ranges overlap (about 0.03-1 %).
DEFAULT_SETTINGS: dict[str, list[int]] = {"famc": [24, 30, 36, 42], "kmeans": [24, 30, 36, 42],
                                          "dct": [24, 30, 36, 42], "pca": [30, 36, 42, 48],
                                          "draco": [8, 10, 12, 14]}


def run_method(name: str, frames: np.ndarray, faces: np.ndarray, setting: int, state: dict) -> Coded:
    """Run method ``name`` at ``setting``; raises KeyError for an unknown method."""
    return METHODS[name](frames, faces, setting, state)
