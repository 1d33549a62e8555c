"""Rate control by quality target: ``--target-kg`` / ``--target-rmse`` (issue: rate and speed).

The error falls by about 2^(1/6) per qp step (the residual step halves every 6),
so the qp that meets a target is found by secant steps on log(error) against
qp, each step a real encode measured against the original; the encode whose
error is nearest the target (in log terms) is kept, and its residual step is
then scaled for the last few per cent.  At ``effort`` ≥ 1 every qp's encode
runs the rate–distortion search (:mod:`famc.encoder.rdsearch`), and the last
step keeps the partition and parameters the search chose for the best qp.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable

import numpy as np

from famc.encoder.config import QP_MAX, QP_MIN, QSTEP_MAX, EncoderConfig
from famc.encoder.errors import OptionError
from famc.encoder.formats import validate_animation
from famc.encoder.pipeline import EncodeResult, encode_animation
from famc.encoder.progress import as_progress

MAX_ENCODES = 6
TOLERANCE = 0.10


def _measure(kind: str) -> Callable[[np.ndarray, np.ndarray], float]:
    from famc.encoder.metrics import kg_error, rmse_rel
    return {"kg": kg_error, "rmse": rmse_rel}[kind]


def encode_to_target(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, *, kind: str,
                     target: float, **kwargs: object) -> tuple[EncodeResult, float]:
    """The encode whose ``kind`` error ("kg" in %, or "rmse" relative to the diagonal)
    is nearest ``target``; returns it with its measured error.  ``kwargs`` go to every
    encode (``fps``, ``labels``, ``surface``; ``progress``, true or a shared
    :class:`~famc.encoder.progress.Progress`, names each trial)."""
    if not (math.isfinite(target) and target > 0):
        raise OptionError(f"the {kind} target must be a positive number, got {target!r}")
    with as_progress(kwargs.pop("progress", None)) as bar:
        return _to_target(frames, faces, cfg, kind, target, {**kwargs, "progress": bar})


def _to_target(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, kind: str, target: float,
               kwargs: dict) -> tuple[EncodeResult, float]:
    """:func:`encode_to_target` once its progress line is open (``kwargs["progress"]``)."""
    error_of = _measure(kind)
    frames, faces = validate_animation(frames, faces)
    tried: dict[int, tuple[EncodeResult, float]] = {}
    partitions: dict[int, np.ndarray | None] = {}
    qp = cfg.qp
    bar = kwargs["progress"]
    last = ""
    for n in range(MAX_ENCODES):
        with bar.within(f"rate control {n + 1}: qp {qp} ({kind} target {target:g}{last})"):
            result, partitions[qp] = _encode(frames, faces, replace(cfg, qp=qp), kwargs)
        error = float(error_of(frames, result.reconstruction))
        last = f", qp {qp} gave {error:.3g}"
        tried[qp] = (result, error)
        if error == 0.0 or abs(error / target - 1.0) <= TOLERANCE / 2:
            break
        step = 6.0 * math.log2(error / target)          # error ∝ 2^(-qp/6)
        qp = int(min(QP_MAX, max(QP_MIN, round(qp + step))))
        if qp in tried:
            break
    qp = min(tried, key=lambda q: abs(math.log(max(tried[q][1], 1e-30) / target)))
    best = _fine_tune(frames, faces, tried[qp], partitions[qp], error_of, target, kwargs)
    _check_reached(best, kind, target)
    return best


def _check_reached(best: tuple[EncodeResult, float], kind: str, target: float) -> None:
    """Refuse a target beyond the coarsest or the finest setting instead of missing it silently."""
    result, error = best
    cfg = result.config
    if abs(error / target - 1.0) <= TOLERANCE:
        return
    if error < target and cfg.residual_qstep >= QSTEP_MAX:
        raise OptionError(f"the {kind} target {target:g} is beyond the coarsest setting: famc's "
                          f"coarsest residual step (qp {cfg.qp}, residual_qstep {QSTEP_MAX}) already "
                          f"reaches {error:.4g}; give a target of at most {error:.4g}")
    if error > target and cfg.qp >= QP_MAX and cfg.residual_qstep <= 1:
        raise OptionError(f"the {kind} target {target:g} is finer than famc's finest setting "
                          f"(qp {QP_MAX}) reaches: {error:.4g}; give a target of at least {error:.4g}")


def _encode(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig,
            kwargs: dict) -> tuple[EncodeResult, np.ndarray | None]:
    """``encode_animation`` of ``cfg``, with the partition it used when the search chose one."""
    from famc.encoder.rdsearch import search
    choice = search(frames, faces, cfg, fps=kwargs.get("fps"), labels=kwargs.get("labels"),
                    progress=kwargs.get("progress"))
    if choice.result is not None:
        return choice.result, choice.labels
    options = {**kwargs, "labels": choice.labels}
    result = encode_animation(frames, faces, replace(choice.config, effort=0), **options)
    result.config = replace(result.config, effort=cfg.effort)
    return result, choice.labels


def _fine_tune(frames: np.ndarray, faces: np.ndarray, best: tuple[EncodeResult, float],
               labels: np.ndarray | None, error_of: Callable[[np.ndarray, np.ndarray], float],
               target: float, kwargs: dict) -> tuple[EncodeResult, float]:
    """Between two qps the error moves by 12 %: scale the residual step of the best qp
    (error ∝ step) for a landing within the tolerance, on the partition it was coded with."""
    kwargs = {**kwargs, "labels": labels if labels is not None else kwargs.get("labels")}
    for _ in range(2):
        result, error = best
        if error == 0.0 or abs(error / target - 1.0) <= TOLERANCE / 2:
            break
        qstep = min(QSTEP_MAX, max(1, round(result.config.residual_qstep * target / error)))
        if qstep == result.config.residual_qstep:
            break
        with kwargs["progress"].within(
                f"rate control, fine step: residual_qstep {qstep} (target {target:g})"):
            trial = encode_animation(frames, faces, replace(result.config, residual_qstep=qstep, effort=0),
                                     **kwargs)
        trial.config = replace(trial.config, effort=result.config.effort)
        trial_error = float(error_of(frames, trial.reconstruction))
        if abs(math.log(max(trial_error, 1e-30) / target)) < abs(math.log(max(error, 1e-30) / target)):
            best = (trial, trial_error)
        else:
            break
    return best
