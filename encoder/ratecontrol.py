"""Rate control by quality target: ``--target-kg`` / ``--target-rmse`` (issue 15 item 1).

The promise: the stream returned has its measured error within :data:`TOLERANCE`
(5 %) of the target; a target no setting tried lands within it is never
returned silently — :class:`TargetMissed` carries the closest encode, what it
reached and what to give instead (``famc-encode`` writes that stream and exits
with status 3).  A target coarser than qp 0 reaches is refused outright
(:class:`~famc.encoder.errors.OptionError`, nothing written).

By default the integer qp is found by secant steps on log(error) against qp,
each a real encode (the error falls by about 2^(1/6) per qp; :func:`next_qp`), and
the residual step of one of them (:func:`tuned_qp`) is moved for the last per cent
(:func:`next_step`).  With ``one_model`` (an
argument of :func:`encode_to_target`; every quantiser the rules', nothing searched or
imposed) the target is landed on one or two models (:mod:`famc.encoder.rc_onemodel`):
patch trials pick the qp, its model's error is read on a few segments at its rules,
a second model is built at the qp that reading calls for when it misses, and the
stream ends on an integer qp's rules whenever one lands (the residual step only
inside a jump of the staircase); off by default: see docs/codec.md for its figures.
With ``rate_trial`` the
secant starts from the qp a patch trial predicts (:mod:`famc.encoder.rc_trial`:
a fifth of the vertices coded at the rules' absolute settings, 0.1-0.3 of an
encode), not from ``--qp``, when every quantiser is the rules' and nothing is
searched (off by default: it landed chicken KG 0.05 one qp finer, 8 % more
bytes, benchmarks/ratecontrol.py).  The residual-step passes code only the segments again, on the model already built
(:class:`famc.encoder.rc_models.ModelCache`), and write the stream a plain
encode of ``result.config`` writes.  With ``rate_landing``
(effort 0, no explicit quantisers) the target is instead landed by a
fractional qp along the rules (:mod:`famc.encoder.rc_landing`: one
segmentation continued from bound to bound, candidates probed on a few
segments, only the final setting coded in full); it is not the default
because it measured 7-15 % more bytes than the secant at the same targets.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from famc.encoder.config import QP_MAX, QP_MIN, QSTEP_MAX, EncoderConfig
from famc.encoder.errors import OptionError
from famc.encoder.formats import validate_animation
from famc.encoder.pipeline import EncodeResult, encode_animation
from famc.encoder.progress import Progress, as_progress

#: The promise: the measured error is within 5 % of the target, else :class:`TargetMissed`.
TOLERANCE = 0.05
#: Encodes of the integer-qp search at most (effort ≥ 1, explicit quantisers).
MAX_ENCODES = 6
#: Residual-step passes of the fine tuning at most, and the range the exponent α of
#: error ∝ step^α measured between two of them is clipped to (0.15-0.6 measured per animation,
#: docs/codec.md; the first pass assumes α = 1, the smallest move).
FINE_PASSES = 3
ALPHA_RANGE = (0.12, 1.0)


class TargetMissed(OptionError):
    """No setting the rate control tried lands within :data:`TOLERANCE` of the target.

    ``result`` is the encode closest to the target (a valid stream: ``famc-encode``
    writes it and exits with status 3), ``reached`` its measured error.
    """

    def __init__(self, message: str, result: EncodeResult, reached: float, kind: str,
                 target: float) -> None:
        super().__init__(message)
        self.result, self.reached, self.kind, self.target = result, reached, kind, target


@dataclass
class Stats:
    """What one rate control cost (benchmarks and tests pass one as ``stats``)."""
    predicted_qp: float = math.nan
    segmentations: int = 0              # bound ladders segmented (decimation + first removal)
    model_builds: int = 0               # candidates' models (skinning fit on a partition)
    probed_segments: int = 0            # segments coded to read a candidate's error level
    full_encodes: int = 0               # passes over every segment
    trials: int = 0                     # patch trials (rc_trial.PatchTrial: a fifth of the vertices)
    recodes: int = 0                    # residual-step passes (on the model when it was cached)
    reused_segments: int = 0            # probed segments a full pass took as they were (rc_onemodel)
    cpu: dict[str, float] = field(default_factory=dict)   # CPU seconds by phase (rc_onemodel)
    #: (fractional qp, residual_qstep, error in the target's unit, measured on every frame)
    points: list[tuple[float, int, float, bool]] = field(default_factory=list)
    labels: np.ndarray | None = field(default=None, repr=False)   # the returned stream's partition (fast path)


def _measure(kind: str) -> Callable[[np.ndarray, np.ndarray], float]:
    from famc.encoder.metrics import kg_error, rmse_rel
    return {"kg": kg_error, "rmse": rmse_rel}[kind]


def encode_to_target(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, *, kind: str,
                     target: float, stats: Stats | None = None, one_model: bool = False,
                     **kwargs: object) -> tuple[EncodeResult, float]:
    """The encode whose ``kind`` error ("kg" in %, or "rmse" relative to the diagonal) is
    within :data:`TOLERANCE` of ``target``; returns it with its measured error.

    ``kwargs`` go to the encodes (``fps``, ``labels``, ``surface``; ``progress``, true
    or a shared :class:`~famc.encoder.progress.Progress`, names each trial).  Raises
    :class:`OptionError` for a target that is not a positive number or coarser than
    qp 0 reaches, and :class:`TargetMissed` (an OptionError holding the closest encode
    as ``.result`` and its error as ``.reached``) when no setting lands within the
    tolerance.  ``result.config`` holds every value explicit.  ``one_model`` (off by
    default, API only) lands the target on one model (:mod:`famc.encoder.rc_onemodel`).
    """
    if kind not in ("kg", "rmse"):
        raise OptionError(f"the rate control's target is 'kg' or 'rmse', got {kind!r}")
    if not (isinstance(target, (int, float, np.floating, np.integer)) and not isinstance(target, bool)
            and math.isfinite(target) and target > 0):
        raise OptionError(f"the {kind} target must be a positive number, got {target!r}")
    stats = stats if stats is not None else Stats()
    with as_progress(kwargs.pop("progress", None)) as bar:
        frames, faces = validate_animation(frames, faces)
        kwargs = {**kwargs, "progress": bar}
        if _fast_path(cfg, kwargs):
            from famc.encoder.rc_landing import land
            best = land(frames, faces, cfg, kind, float(target), kwargs, stats, bar)
        elif one_model and _one_model(frames, faces, cfg, kwargs):
            from famc.encoder import rc_onemodel
            best = rc_onemodel.land(frames, faces, cfg, kind, float(target), kwargs, stats)
        else:
            start = _predicted_qp(frames, faces, cfg, kind, float(target), kwargs, stats) \
                if cfg.rate_trial and _rules_only(cfg, kwargs) else cfg.qp
            best = _by_qp(frames, faces, replace(cfg, qp=start), kind, float(target), kwargs, stats)
    _check_reached(best, kind, float(target))
    return best


def _rules_only(cfg: EncoderConfig, kwargs: dict) -> bool:
    """Whether every quantiser is the rules' and nothing is searched or imposed: the first
    qp is then predicted by a patch trial (:func:`_predicted_qp`)."""
    explicit = (cfg.max_error, cfg.position_bits, cfg.linear_bits, cfg.translation_bits, cfg.residual_qstep)
    return cfg.effort == 0 and all(v is None for v in explicit) and kwargs.get("labels") is None


def _one_model(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, kwargs: dict) -> bool:
    """Whether the one-model landing (:mod:`famc.encoder.rc_onemodel`, asked for by
    ``one_model``) applies: every quantiser the rules', nothing searched or imposed, no surface."""
    return _rules_only(cfg, kwargs) and kwargs.get("surface") is None


def _fast_path(cfg: EncoderConfig, kwargs: dict) -> bool:
    """Whether the fractional-qp landing applies: asked for (``rate_landing``), every
    quantiser the rules', no search.  It is not the default: measured against the qp
    secant it wrote 7-15 % more bytes at about the same error on chicken and cow
    (``benchmarks/ratecontrol.py``), for fewer full encodes."""
    return cfg.rate_landing and _rules_only(cfg, kwargs)


def _predicted_qp(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, kind: str, target: float,
                  kwargs: dict, stats: Stats) -> int:
    """The integer qp the qp search starts from: the rules' error at a qp, measured on a
    fifth of the vertices (:class:`~famc.encoder.rc_trial.PatchTrial`, about 0.1-0.2 of an
    encode), moved along the rules' slope (error ∝ 2^(-qp/6)) to the target.  The prior for
    the trial's qp is :func:`~famc.encoder.rc_landing.predicted_qp`'s (error = 0.22 δ)."""
    from famc.encoder.rc_landing import clamp, predicted_qp, rule_at
    from famc.encoder.rc_trial import PatchTrial
    goal = rmse_goal(frames, kind, target)
    coded, coded_faces = _coded_vertices(frames, faces, kwargs.get("surface"), cfg)
    first = np.asarray(coded[0], dtype=np.float64)
    q = clamp(predicted_qp(goal))
    trial = PatchTrial(coded, coded_faces, cfg)
    setting = rule_at(cfg, q, first)
    with kwargs["progress"].within(f"rate control: trial of qp {q:.2f} on {trial.vertices.size} vertices"):
        error = trial.error(setting)
    stats.trials += 1
    stats.points.append((q, setting.residual_qstep, error * target / goal if goal > 0 else error, False))
    if error > 0 and goal > 0:
        q = clamp(q + 6.0 * math.log2(error / goal))
    stats.predicted_qp = q
    return int(round(q))


def _by_qp(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, kind: str, target: float,
           kwargs: dict, stats: Stats) -> tuple[EncodeResult, float]:
    """The integer qp by secant steps from ``cfg.qp`` (each a real encode), then the residual
    step scaled on the model of the nearest (:class:`~famc.encoder.rc_models.ModelCache`:
    only its segments are coded again)."""
    from famc.encoder.rc_models import ModelCache
    error_of = _measure(kind)
    cache = ModelCache()
    kwargs = {**kwargs, "model_builder": cache}
    tried: dict[int, tuple[EncodeResult, float]] = {}
    partitions: dict[int, np.ndarray | None] = {}
    qp = cfg.qp
    bar = kwargs["progress"]
    last = ""
    for n in range(MAX_ENCODES):
        with bar.within(f"rate control {n + 1}: qp {qp} ({kind} target {target:g}{last})"):
            result, partitions[qp] = _encode(frames, faces, replace(cfg, qp=qp), kwargs)
        stats.full_encodes += 1
        error = float(error_of(frames, result.reconstruction))
        stats.points.append((float(qp), result.config.residual_qstep, error, True))
        last = f", qp {qp} gave {error:.3g}"
        tried[qp] = (result, error)
        if error == 0.0 or abs(error / target - 1.0) <= TOLERANCE:
            break
        following = next_qp({q: e for q, (_, e) in tried.items()}, qp, target)
        if following is None:
            break
        qp = following
    errors = {q: e for q, (_, e) in tried.items()}
    qp = tuned_qp(errors, target)
    best = _fine_tune(frames, faces, tried[qp], partitions[qp], error_of, target, kwargs, stats)
    other = refinable_qp(errors, {q: len(r.data) for q, (r, _) in tried.items()}, qp,
                         (len(best[0].data), best[1]), target)
    if other is not None:
        refined = _fine_tune(frames, faces, tried[other], partitions[other], error_of, target, kwargs, stats)
        if abs(refined[1] / target - 1.0) <= TOLERANCE and len(refined[0].data) < len(best[0].data):
            best = refined
    stats.model_builds = cache.builds
    return best


def next_qp(errors: dict[int, float], qp: int, target: float) -> int | None:
    """The qp the secant calls for after ``qp`` (errors: qp -> measured error; error ∝
    2^(-qp/6)), or None when nothing is left to try.

    When the secant lands on a qp already tried, an untried qp between the finest
    reading above the target and the coarsest below it is taken, the nearest the
    secant's (chicken KG 0.5: qp 16 read 1.24 and 18 read 0.82 of the target, the
    secant from 18 called for 16 again, and 17 was never coded)."""
    aim = qp + 6.0 * math.log2(errors[qp] / target)
    step = int(min(QP_MAX, max(QP_MIN, round(aim))))
    if step not in errors:
        return step
    coarse = [q for q, e in errors.items() if e > target]       # a higher qp is finer
    fine = [q for q, e in errors.items() if e < target]
    if not coarse or not fine:
        return None
    between = [q for q in range(max(coarse) + 1, min(fine)) if q not in errors]
    return min(between, key=lambda q: abs(q - aim)) if between else None


def tuned_qp(errors: dict[int, float], target: float) -> int:
    """The qp whose result is kept, or whose residual step the fine tuning moves: the one
    nearest the target among those within :data:`TOLERANCE`; else the coarsest read below
    the target (its step is coarsened: fewer bytes than its rules); else the nearest above.
    A finer step costs far more bytes than it buys error: chicken KG 0.5 tuned at qp 17
    (read 1.21) landed at a step 3.2x finer than its rule for 1.8x the bytes of qp 18's
    reading below (docs/codec.md)."""
    def miss(q: int) -> float:
        return abs(math.log(max(errors[q], 1e-30) / target))
    landed = [q for q, e in errors.items() if e == 0.0 or abs(e / target - 1.0) <= TOLERANCE]
    if landed:
        return min(landed, key=miss)
    return coarsest_below(errors, target)


def coarsest_below(errors: dict[int, float], target: float) -> int:
    """The qp whose residual step lands ``target`` (errors: qp -> error at its rules): the
    coarsest read at or below it (its step is coarsened: fewer bytes than its rules), else the
    one read nearest above (the secant's fine tuning and :mod:`famc.encoder.rc_onemodel`)."""
    below = [q for q, e in errors.items() if e <= target]
    if below:
        return min(below)
    return min(errors, key=lambda q: abs(math.log(max(errors[q], 1e-300) / target)))


def step_exponent(a: tuple[int, float], b: tuple[int, float] | None, default: float) -> float:
    """α of error ∝ step^α through the passes ``a`` and ``b`` (step, error), clipped to
    :data:`ALPHA_RANGE`; ``default`` when there is no ``b`` or the two cannot give one."""
    if b is None or a[0] == b[0] or min(a[1], b[1]) <= 0 or a[1] == b[1]:
        return default
    alpha = math.log(b[1] / a[1]) / math.log(b[0] / a[0])
    return min(ALPHA_RANGE[1], max(ALPHA_RANGE[0], alpha))


#: rate ∝ error^-RD_SLOPE along the rules near a point (docs/codec.md: rate ∝ KG^-0.8).
RD_SLOPE = 0.8


def refinable_qp(errors: dict[int, float], sizes: dict[int, int], tuned: int,
                 landed: tuple[int, float], target: float) -> int | None:
    """The qp read above the target whose step is worth refining as well, or None.

    After :func:`tuned_qp`'s qp below the target was coarsened to ``landed`` (bytes,
    error), the nearest qp above may still land in fewer bytes (cow RMSE 2e-4: qp 42
    coarsened 1.3x took 1.12x the bytes of qp 41 refined 0.93x).  Refining a step costs at
    least what the rules' curve charges for the same error (rate ∝ error^-RD_SLOPE; a finer
    step alone costs more: chicken KG 0.5, docs/codec.md), so it is tried only when that
    bound, from the qp's own bytes at its rules, is below the bytes landed."""
    bytes_landed, error = landed
    if errors[tuned] >= target or abs(errors[tuned] / target - 1.0) <= TOLERANCE \
            or abs(error / target - 1.0) > TOLERANCE:
        return None                     # landed at its rules, refined, or missed: not a coarsened landing
    above = [q for q, e in errors.items() if e > target * (1.0 + TOLERANCE)]
    if not above:
        return None
    q = min(above, key=lambda k: math.log(errors[k] / target))
    bound = sizes[q] * (errors[q] / target) ** RD_SLOPE
    return q if bound < bytes_landed else None


def next_step(points: list[tuple[int, float]], target: float) -> int:
    """The residual step the fine tuning codes next, from its passes ``points`` [(step,
    error), ...] on one model, along error ∝ step^α: between the nearest passes above and
    below the target when it has both (the secant of the two); else from the nearest, α read
    on the two nearest (clipped to :data:`ALPHA_RANGE`) or 1 from one pass (the smallest
    move).  The error is not smooth in the step (horse-gallop qp 32: 117 read 1.061 of the
    target, 110 read 0.919), so the bracket is kept rather than the last two passes."""
    above = [p for p in points if p[1] > target]
    below = [p for p in points if 0 < p[1] < target]
    if above and below:
        (s0, e0), (s1, e1) = min(above, key=lambda p: p[1]), max(below, key=lambda p: p[1])
        alpha = math.log(e0 / e1) / math.log(s0 / s1) if s0 != s1 else 0.0
    else:
        near = sorted(points, key=lambda p: abs(math.log(max(p[1], 1e-300) / target)))
        (s1, e1) = near[0]
        alpha = step_exponent(near[0], near[1] if len(near) >= 2 else None, 1.0)
    if alpha <= 0.0 or e1 <= 0.0:
        return s1
    return int(min(QSTEP_MAX, max(1, round(s1 * (target / e1) ** (1.0 / alpha)))))


def _coded_vertices(frames: np.ndarray, faces: np.ndarray, surface: object,
                    cfg: EncoderConfig) -> tuple[np.ndarray, np.ndarray]:
    """The frames and faces of the vertices the encoder codes (coincident ones welded)."""
    from famc.encoder.pipeline import _asset_layout
    layout = _asset_layout(frames, faces, surface, cfg)
    if layout is None:
        return frames, faces
    return frames[:, layout.kept], layout.welded(faces)


def _encode(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig,
            kwargs: dict) -> tuple[EncodeResult, np.ndarray | None]:
    """``encode_animation`` of ``cfg``, with the partition it used when the search chose one."""
    from famc.encoder.rdsearch import search
    choice = search(frames, faces, cfg, fps=kwargs.get("fps"), labels=kwargs.get("labels"),
                    progress=kwargs.get("progress"))   # effort 0: cfg as it is
    if choice.result is not None:
        return choice.result, choice.labels
    options = {**kwargs, "labels": choice.labels}
    if choice.labels is not None:        # a searched partition: not the cache's business
        options.pop("model_builder", None)
    result = encode_animation(frames, faces, replace(choice.config, effort=0), **options)
    result.config = replace(result.config, effort=cfg.effort)
    return result, choice.labels


def _fine_tune(frames: np.ndarray, faces: np.ndarray, best: tuple[EncodeResult, float],
               labels: np.ndarray | None, error_of: Callable[[np.ndarray, np.ndarray], float],
               target: float, kwargs: dict, stats: Stats) -> tuple[EncodeResult, float]:
    """Between two qps the error moves by 12 %: scale the residual step of the best qp
    (:func:`next_step`: error ∝ step^α, α measured once two steps are coded) for a landing
    within the tolerance, on the partition it was coded with."""
    kwargs = {**kwargs, "labels": labels if labels is not None else kwargs.get("labels")}
    points = [(best[0].config.residual_qstep, best[1])]
    for _ in range(FINE_PASSES):
        result, error = best
        if error == 0.0 or abs(error / target - 1.0) <= TOLERANCE:
            break
        qstep = next_step(points, target)
        if qstep in (s for s, _ in points):
            break
        with kwargs["progress"].within(
                f"rate control, fine step: residual_qstep {qstep} (target {target:g})"):
            trial = encode_animation(frames, faces, replace(result.config, residual_qstep=qstep, effort=0),
                                     **kwargs)
        trial.config = replace(trial.config, effort=result.config.effort)
        trial_error = float(error_of(frames, trial.reconstruction))
        stats.full_encodes += 1
        stats.recodes += 1
        stats.points.append((float(trial.config.qp), qstep, trial_error, True))
        points.append((qstep, trial_error))
        if abs(math.log(max(trial_error, 1e-30) / target)) < abs(math.log(max(error, 1e-30) / target)):
            best = (trial, trial_error)
    return best


def _check_reached(best: tuple[EncodeResult, float], kind: str, target: float) -> None:
    """Raise :class:`TargetMissed` with the closest encode when it is outside the tolerance
    (an :class:`OptionError` without a stream when even qp 0 is finer than the target)."""
    result, error = best
    cfg = result.config
    if error == 0.0 or abs(error / target - 1.0) <= TOLERANCE:
        return
    setting = f"qp {cfg.qp}, residual_qstep {cfg.residual_qstep}"
    if error < target and cfg.qp <= QP_MIN:
        # Better than asked at the coarsest setting: a target in the wrong units, refused (exit 1).
        raise OptionError(f"the {kind} target {target:g} is beyond the coarsest setting: famc's "
                          f"coarsest qp ({setting}) already reaches {error:.4g}; give a target of "
                          f"at most {error:.4g}")
    if error > target and cfg.qp >= QP_MAX:
        advice = (f"the {kind} target {target:g} is finer than famc's finest setting (qp {QP_MAX}) "
                  f"reaches: {error:.4g} ({setting}); give a target of at least {error:.4g}")
    else:
        advice = (f"the {kind} target {target:g} was not met within {TOLERANCE:.0%}: the closest "
                  f"setting tried ({setting}) reaches {error:.4g} (error/target {error / target:.3f}); "
                  f"give a target nearer {error:.4g}, or set --qp directly")
    raise TargetMissed(advice, result, error, kind, target)


def rmse_goal(frames: np.ndarray, kind: str, target: float) -> float:
    """The relative RMSE (famc.encoder.metrics.rmse_rel) the target stands for: a KG error is
    100·sqrt(SSE / spread), the RMSE sqrt(SSE / (F·V)) / diagonal, of the same SSE."""
    if kind == "rmse":
        return target
    F, V = frames.shape[:2]
    first = frames[0].astype(np.float64)
    diagonal = float(np.linalg.norm(first.max(axis=0) - first.min(axis=0)))
    spread = 0.0
    block = max(1, (1 << 19) // (3 * V))
    for s in range(0, F, block):
        a = frames[s:s + block].astype(np.float64)
        c = a - a.mean(axis=1, keepdims=True)
        spread += float(np.einsum("tvi,tvi->", c, c))
    if diagonal == 0.0 or spread == 0.0:
        return target          # nothing moves or nothing spans: any prediction will do
    return (target / 100.0) * math.sqrt(spread / (F * V)) / diagonal
