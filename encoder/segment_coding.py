"""The segments of an encode: each coded at the transform precision of least R·D^0.4 (clause 7.4-7.5's
ANIMATION_SEGMENT payloads, non-normative choices).

Once the model is built (encoder.pipeline.build_model) the segments are independent:
:func:`local_segments` codes every one by :func:`best_segment`, in this process or in
``--jobs`` forks, each candidate precision by :func:`segment_candidate`, which quantises
the transforms (:func:`quantised_transforms`, rate–distortion optimised along time) and
codes the residual (:func:`encode_segment`) in closed loop with the normative process.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Generator, Iterator, TypeVar

import numpy as np

from famc.bitstream import process
from famc.bitstream.limits import MAX_LINEAR_BITS
from famc.bitstream.payloads import AnimationSegmentPayload
from famc.bitstream.transform_coding import part_parents
from famc.bitstream.units import UnitType
from famc.encoder import residuals, segment_search, transform_rdo, transforms
from famc.encoder.config import EncoderConfig
from famc.encoder.framesource import release_freed_memory
from famc.encoder.representable import check_coefficients, check_levels

if TYPE_CHECKING:
    from famc.encoder.pipeline import _Model


def encode_segment(model: _Model, tq: np.ndarray, index: int, cfg: EncoderConfig,
                   linear_bits: int | None = None,
                   modes: np.ndarray | None = None,
                   weights: np.ndarray | None = None) -> tuple[AnimationSegmentPayload, np.ndarray]:
    """One segment's payload and its reconstruction (grid units, int64), as the decoder will get it.

    ``tq`` are the segment's quantised transforms at ``linear_bits`` (default ``cfg``'s),
    ``modes`` their ``transform_pred_mode`` (default :func:`transforms.choose_modes` of ``tq``),
    ``weights`` their ``parent_innovation_weight`` (default 0: the temporal prediction alone).
    """
    bl = cfg.linear_bits if linear_bits is None else linear_bits
    first, end = model.ctx.seq.segment_range(index)
    skin = model.skin
    if modes is None:
        modes = transforms.choose_modes(tq, process.identity_transforms(model.centroids, bl,
                                                                        cfg.translation_bits))
    P = process.predict(tq, model.mesh.q1, model.centroids, skin.influences, skin.weights,
                        skin.weight_bits, bl, cfg.translation_bits)
    # One segment of a large mesh is most of the encoder's memory (each (N, V, 3) array is
    # 77 MB at 50k vertices × 64 frames): the residual is formed again after the quantiser
    # rather than kept through it, and the quantiser works in the coefficients' memory.
    residual = model.grid[first:end] - P
    coeffs = residuals.forward_dct(residual)
    check_coefficients(coeffs, residual, model.geometry, first)
    del residual
    P = compact(P)                                 # int32 while the quantiser runs
    levels = residuals.choose_levels(coeffs, cfg.residual_qstep, cfg.deadzone, model.mesh.coded_faces,
                                     cfg.rdoq, overwrite=True)
    del coeffs
    residual = model.grid[first:end] - P            # the same values as above
    levels, rebuilt = residuals.refine_levels(levels, residual, cfg.residual_qstep)
    del residual
    check_levels(levels, model.geometry, first)
    payload = AnimationSegmentPayload(ctx=model.ctx, segment_index=index, transform_linear_bits=bl,
                                      transform_translation_bits=cfg.translation_bits,
                                      residual_qstep=cfg.residual_qstep, transform_pred_mode=modes,
                                      parent_innovation_weight=np.zeros(3, np.int64) if weights is None
                                      else weights, tq=tq, levels=levels)
    # The decoder's reconstruction (8.3-8.5): the prediction plus the normative inverse DCT
    # of the final levels, which refine_levels has just computed (column by column, the
    # same integers as process.reconstruct_segment's; tests/test_streaming.py holds them equal).
    rebuilt += P
    return payload, rebuilt


#: The parameter class whose choice does not depend on the linear precision ``bl`` (7.4.3.1:
#: the translations, at ``translation_bits``), and the other classes.
TRANSLATION_CLASS = 2
LINEAR_CLASSES = tuple(c for c in transform_rdo.ALL_CLASSES if c != TRANSLATION_CLASS)
_TRANSLATION_COLUMNS = np.flatnonzero(transforms.ENTRY_CLASS == TRANSLATION_CLASS)
#: Segments whose translations a model keeps (the last ones chosen: a segment's precisions
#: are coded one after another, in this process or in one worker).
KEPT_TRANSLATIONS = 2


def quantised_transforms(model: _Model, A: np.ndarray, bl: int, cfg: EncoderConfig,
                         index: int | None = None) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """A segment's ``(tq, transform_pred_mode, parent_innovation_weight)`` at precision ``bl``:
    rate–distortion optimised along time under the modes and weights returned
    (:mod:`famc.encoder.transform_rdo`, λ = ``transform_lambda`` · Δ²), or plainly rounded when
    ``transform_lambda`` is 0 (modes and weights None: :func:`encode_segment` chooses them).

    ``index``: ``A`` is segment ``index`` of ``model.transforms``.  The translations' choice
    (their columns, mode and weight) is then made once for all the precisions
    :func:`best_segment` tries: nothing it depends on — their scale 2^bt, sensitivities,
    identity, limit, λ, the part tree, their contexts — changes with ``bl``, so the choice is
    the one a call of its own makes (the tests hold them equal) for a third of the
    closed loops' time."""
    bt = cfg.translation_bits
    if cfg.transform_lambda <= 0.0:
        return transforms.quantise_transforms(A, bl, bt), None, None
    scaled = np.array(A, dtype=np.float64)
    scaled[..., :9] *= float(1 << bl)
    scaled[..., 9:] *= float(1 << bt)
    S = model.sensitivity.copy()
    S[:, :9] /= float(4 ** bl)
    S[:, 9:] /= float(4 ** bt)
    lam = cfg.transform_lambda * (cfg.residual_qstep / 16.0) ** 2
    ident = process.identity_transforms(model.centroids, bl, bt)
    # The coder's part tree (7.4.3.1): the quantiser prices each entry with the contexts it will have.
    parent = part_parents(model.mesh.coded_faces, model.skin.labels, model.skin.num_parts)
    key = None if index is None else (index, bt, cfg.transform_lambda, cfg.residual_qstep,
                                      transform_rdo.WEIGHT_CANDIDATES)
    known = model.translations.get(key) if key is not None else None
    tq, modes, weights = transform_rdo.rdo_quantise(
        scaled, ident, S, lam, bl, bt, parent=parent,
        classes=transform_rdo.ALL_CLASSES if known is None else LINEAR_CLASSES)
    if known is not None:
        tq[..., _TRANSLATION_COLUMNS], weights[TRANSLATION_CLASS] = known
    elif key is not None:
        while len(model.translations) >= KEPT_TRANSLATIONS:
            model.translations.pop(next(iter(model.translations)))
        model.translations[key] = (tq[..., _TRANSLATION_COLUMNS].copy(), weights[TRANSLATION_CLASS])
    return tq, modes, weights


#: Local slope of the rate–distortion curves (rate ∝ KG^-0.8 on the test animations,
#: docs/codec.md): minimising R·D^0.4 picks the candidate of least rate at equal error.
RD_EXPONENT = 0.4


def best_segment(model: _Model, A: np.ndarray, index: int,
                 cfg: EncoderConfig) -> tuple[AnimationSegmentPayload, np.ndarray]:
    """The segment coded with the transform precision of least R·D^0.4.

    The precision the rate needs depends on the motion: an elastic cow wants
    coarser linear parts than a running horse, a smooth synthetic wave two or
    three bits finer than the rule (docs/codec.md).  ``linear_bits`` − 1,
    ``linear_bits`` and ``linear_bits`` + 1 are coded; when an end of that
    window wins, the search walks on in its direction (up to
    ``cfg.linear_bits_walk`` more bits) while the cost falls, so the rule
    ``position_bits − 5`` only has to be right to within a few bits
    (:func:`linear_bits_search`).  Each candidate is coded for real
    (:func:`segment_candidate`), so the choice uses the true rate and distortion.
    """
    search = linear_bits_search(cfg)
    costs: dict[int, float] = {}
    # Only the best coding so far is kept: a segment's reconstruction is as large as its frames.
    kept: tuple[float, int, AnimationSegmentPayload, np.ndarray] | None = None
    try:
        wanted = next(search)
        while True:
            for bl in wanted:
                if bl not in costs:
                    cost, payload, recon = segment_candidate(model, A, index, cfg, bl)
                    costs[bl] = cost
                    if kept is None or cost < kept[0]:      # ties: the one coded first
                        kept = (cost, bl, payload, recon)
                    del payload, recon
            wanted = search.send(costs)
    except StopIteration as stop:
        assert kept is not None and kept[1] == stop.value
    return chosen_segment(kept[2], kept[3])


def linear_bits_search(cfg: EncoderConfig) -> Generator[list[int], dict[int, float], int]:
    """:func:`best_segment`'s choice of precision, as a generator: it yields the
    precisions it needs coded next, is sent the costs of every one coded so far,
    and returns the chosen one.  The window is asked for at once, so ``--jobs``
    codes its candidates side by side (:func:`famc.encoder.segment_search.searched_segments`);
    the choice is the serial one whatever order the costs arrive in."""
    centre = cfg.linear_bits
    walk = cfg.linear_bits_walk
    lo, hi = max(0, centre - 1 - walk), min(MAX_LINEAR_BITS, centre + 1 + walk)
    window = sorted({max(0, centre - 1), centre, min(MAX_LINEAR_BITS, centre + 1)})
    costs = yield window
    best = min(window, key=costs.__getitem__)       # ties: the lowest precision, as before
    direction = 1 if best > centre else -1 if best < centre else 0
    while direction and lo <= best + direction <= hi:
        step = best + direction
        if step not in costs:
            costs = yield [step]
        if not costs[step] < costs[best]:
            break
        best = step
    return best


def segment_candidate(model: _Model, A: np.ndarray, index: int, cfg: EncoderConfig,
                      bl: int) -> tuple[float, AnimationSegmentPayload, np.ndarray]:
    """Segment ``index`` coded at transform precision ``bl``: its cost R·D^0.4, payload
    and reconstruction (levels and reconstruction int32 when they fit: :func:`chosen_segment`
    gives them back as :func:`encode_segment` returns them)."""
    from famc.bitstream.stream import write_payload
    first, end = model.ctx.seq.segment_range(index)
    done = model.primed.pop((index, bl), None)      # already coded for the same A and cfg?
    if done is not None and A is model.transforms and done[0] == cfg:
        payload, recon = done[1:]
    else:
        tq, modes, weights = quantised_transforms(model, A[first:end], bl, cfg,
                                                  index if A is model.transforms else None)
        payload, recon = encode_segment(model, tq, index, cfg, bl, modes, weights)
    bits = 8 * len(write_payload(UnitType.ANIMATION_SEGMENT, payload))
    miss = model.grid[first:end] - recon
    sse = float(np.square(miss, out=miss).sum())    # in place: the same sum, no second temporary
    del miss
    payload.levels = compact(payload.levels)
    return bits * max(sse, 1e-12) ** RD_EXPONENT, payload, compact(recon)


def chosen_segment(payload: AnimationSegmentPayload,
                   recon: np.ndarray) -> tuple[AnimationSegmentPayload, np.ndarray]:
    """The candidate :func:`best_segment` returns: its levels int64 again (as the writer's
    kernels take them)."""
    payload.levels = np.asarray(payload.levels, dtype=np.int64)
    return payload, recon


def compact(grid: np.ndarray) -> np.ndarray:
    """Integer grid positions as int32 when they fit (half the memory of the segment kept
    while the next candidate is coded; :func:`assemble_stream` reads the same values)."""
    info = np.iinfo(np.int32)
    if grid.size and info.min <= int(grid.min()) and int(grid.max()) <= info.max:
        return grid.astype(np.int32)
    return grid


def local_segments(model: _Model, cfg: EncoderConfig) -> Iterator[tuple[AnimationSegmentPayload, np.ndarray]]:
    """Every segment's :func:`best_segment`, in order, in this process or (``--jobs``) its forks."""
    seq = model.ctx.seq
    # Segments are independent once the model is built (7.4): --jobs codes them in parallel.
    # With a pool, each candidate precision of a segment is a task of its own, so that a
    # few segments, or uneven ones (dance: 64/64/64/9 frames), still fill every worker.
    return segment_search.searched_segments(
        lambda i: trimmed(best_segment(model, model.transforms, i, cfg)),
        lambda i: linear_bits_search(cfg),
        lambda i, bl: trimmed(segment_candidate(model, model.transforms, i, cfg, bl)),
        chosen_segment, seq.num_segments, model.ctx, work=seq.num_frames * seq.num_vertices)


_Coded = TypeVar("_Coded", bound=tuple)


def trimmed(segment: _Coded) -> _Coded:
    """``segment`` (or a candidate), its coding's freed temporaries given back first
    (:func:`release_freed_memory`)."""
    release_freed_memory()
    return segment
