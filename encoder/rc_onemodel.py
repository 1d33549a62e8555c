"""The rate control on few models: the target reached at the rules of a predicted qp,
checked on a few segments of its model, coded in full once (issue 15 item 1).

An encode is its model (grid, segmentation, transform fit, skinning: about two
thirds of its time) and then its segments (a third).  ``residual_qstep``
enters none of the model (:mod:`famc.encoder.rc_models`), and on a fixed model
the error follows ``step^α`` with α between 0.16 and 0.6 (measured per
animation: the step is read from two probes).  So once the model's qp is
chosen, the step that lands the target is found on a few segments
(:data:`PROBE_SHARE` of the frames, spread over the animation) and only then
are the other segments coded; the probed segments of the final step are
reused, so the full pass costs the rest.  The stream is written by
:func:`~famc.encoder.pipeline.encode_animation` itself (its ``model_builder``
and ``segment_coder`` hooks): it is the one a plain encode of ``result.config``
writes.

The models are at the rules of integer qps (:mod:`famc.encoder.rc_staircase`): the
first at the qp patch trials call for, the next (at most :data:`MAX_MODELS`) at the
qp the staircase calls for from the last model's probe at its rules.  The first
whose probe lands within :data:`RULE_ACCEPT` of the goal is coded in full at its
rules — the setting the qp secant ends on when it lands there, so no byte is paid
for the speed; only when no rule qp lands (the goal inside a jump of the staircase,
or between two adjacent qps read) does the residual step of the nearest model land
it, aiming :data:`AIM_UP` above the target.
"""
from __future__ import annotations

import math
import time
from contextlib import contextmanager
from dataclasses import replace
from typing import Any, Iterator

import numpy as np

from famc.encoder.config import QSTEP_MAX, EncoderConfig
from famc.encoder.ratecontrol import coarsest_below, step_exponent

#: Share of the frames a probe codes (whole segments, spread over the animation).
PROBE_SHARE = 0.45
#: α of error ∝ step^α before two probes measure it (a measured one is clipped to
#: :data:`famc.encoder.ratecontrol.ALPHA_RANGE`).
ALPHA = 0.22
#: A probe between ACCEPT times the aim is coded in full (the aim is AIM_UP above the target:
#: 0.985-1.045 of the target); at most MAX_PROBES steps are probed.
ACCEPT = (0.985 / 1.02, 1.045 / 1.02)
MAX_PROBES = 4
#: The step is kept within STEP_REACH times the rule's either way, the first probe within
#: FIRST_REACH (α is not known yet: chicken's qp 18 follows step^0.5, qp 26 step^0.15).
STEP_REACH = 4.0
FIRST_REACH = 2.0
#: A finer step is kept only when it brings the error this much (log) nearer the aim.
STEP_GAIN = 0.03


@contextmanager
def _timed(stats: Any, phase: str) -> Iterator[None]:
    """Adds the CPU time of the block to ``stats.cpu[phase]`` (benchmarks/ratecontrol.py prints it)."""
    start = time.process_time()
    try:
        yield
    finally:
        stats.cpu[phase] = stats.cpu.get(phase, 0.0) + time.process_time() - start


class SegmentStore:
    """``encode_animation``'s ``segment_coder``: every segment's ``best_segment``, those
    already coded for the same model and configuration (the probes) taken as they are."""

    def __init__(self) -> None:
        self._coded: dict[tuple, tuple[Any, np.ndarray]] = {}
        self.reused = 0         # segments a full pass took from the probes

    @staticmethod
    def _key(model: Any, cfg: EncoderConfig, index: int) -> tuple:
        # One store serves one model (a ModelCache's, built once): its copies at every step
        # and, with welded copies, its output-order twin (renumbered again at every pass)
        # are told apart by the configuration and the coded vertex order.
        layout = getattr(model, "layout", None)
        return (None if layout is None else bool(layout.ordered), replace(cfg, jobs=None), index)

    def code(self, model: Any, cfg: EncoderConfig, index: int) -> tuple[Any, np.ndarray]:
        """Segment ``index`` of ``model`` at ``cfg`` (coded once)."""
        from famc.encoder.segment_coding import best_segment
        key = self._key(model, cfg, index)
        if key not in self._coded:
            self._coded[key] = best_segment(model, model.transforms, index, cfg)
        return self._coded[key]

    def __call__(self, model: Any, cfg: EncoderConfig) -> Iterator[tuple[Any, np.ndarray]]:
        from famc.encoder import workers
        from famc.encoder.segment_coding import best_segment, local_segments
        seq = model.ctx.seq
        have = {i: self._coded.pop(self._key(model, cfg, i)) for i in range(seq.num_segments)
                if self._key(model, cfg, i) in self._coded}
        if not have:
            yield from local_segments(model, cfg)
            return
        self.reused += len(have)
        missing = [i for i in range(seq.num_segments) if i not in have]
        fresh = workers.segments(lambda k: best_segment(model, model.transforms, missing[k], cfg),
                                  len(missing), model.ctx, work=seq.num_frames * seq.num_vertices)
        for i in range(seq.num_segments):
            if i in have:
                payload, recon = have[i]
                payload.ctx = model.ctx         # this pass's context (a twin's is renumbered anew)
                yield payload, recon
            else:
                yield next(fresh)


def probe_indices(seq: Any) -> list[int]:
    """Whole segments covering about :data:`PROBE_SHARE` of the frames, spread evenly
    (full-length ones preferred: a short tail segment says little)."""
    S = seq.num_segments
    lengths = np.array([seq.segment_range(i)[1] - seq.segment_range(i)[0] for i in range(S)])
    count = max(1, min(S, round(PROBE_SHARE * S)))
    order = [int((k + 0.5) * S / count) for k in range(count)]
    full = [i for i in range(S) if lengths[i] == lengths.max()]
    picks = sorted({min(full, key=lambda j: abs(j - i)) for i in order})
    return picks


class OneModel:
    """The model of one qp's rules and the residual steps probed on it."""

    def __init__(self, frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, kwargs: dict,
                 stats: Any, per_rmse: float = 1.0) -> None:
        """The model of ``cfg``'s rules (built here); ``per_rmse`` converts a relative RMSE
        to the target's unit for ``stats.points``."""
        from famc.encoder.pipeline import _asset_layout
        from famc.encoder.rc_models import ModelCache
        self.frames, self.faces, self.stats = frames, faces, stats
        self.layout = _asset_layout(frames, faces, None, cfg)
        self.per_rmse = per_rmse
        self.fps, self.bar = kwargs.get("fps"), kwargs["progress"]
        self.cfg = cfg.resolved()
        self.cache, self.store = ModelCache(), SegmentStore()
        self.probed: dict[int, float] = {}          # step -> relative RMSE on the probes
        self.expected: float | None = None          # the trial's expectation at the rule's step
        with self.bar.within(f"rate control: model of qp {cfg.qp}"), _timed(stats, "model"):
            model, _, built = self._model(None)
        self.rule_step = built.residual_qstep
        self.picks = probe_indices(model.ctx.seq)
        self.num_segments = model.ctx.seq.num_segments
        first = np.asarray(frames[0], dtype=np.float64)
        self.diagonal = float(np.linalg.norm(first.max(axis=0) - first.min(axis=0))) or 1.0

    def _model(self, step: int | None) -> tuple[Any, np.ndarray, EncoderConfig]:
        """The model ``encode_animation`` codes at ``step`` (with copies, the vertex order it
        prices at that step, :func:`~famc.encoder.vertex_order_choice.choose`)."""
        cfg = replace(self.cfg, residual_qstep=step)
        if self.layout is None:
            return self.cache(self.frames, self.faces, cfg, self.fps, None, None, self.bar)
        if not self.layout.ordered:
            coded = self.layout.welded(self.faces)
            return self.cache(self.frames[:, self.layout.kept], coded, cfg, self.fps, None, self.layout, self.bar)
        from famc.encoder.vertex_order_choice import choose
        model, tq, built, _ = choose(
            lambda fr, fa, lab, lay: self.cache(fr, fa, cfg, self.fps, lab, lay, progress=self.bar),
            self.layout, None, lambda lay: self.frames[:, lay.kept])
        return model, tq, built

    def probe(self, step: int) -> float:
        """Relative RMSE (against the input) of the probe segments coded at ``step``."""
        if step not in self.probed:
            with _timed(self.stats, "probe"):
                self.probed[step] = self._probe(step)
            self.stats.probed_segments += len(self.picks)
            self.stats.points.append((float(self.cfg.qp), step, self.probed[step] * self.per_rmse, False))
        return self.probed[step]

    def _probe(self, step: int) -> float:
        from famc.bitstream import process
        model, _, cfg = self._model(step)
        origin = np.array([process.float32_from_bits(b) for b in model.mesh.origin])
        grid_step = process.float32_from_bits(model.mesh.step)
        sse, count = 0.0, 0
        with self.bar.within(f"rate control: probe of residual_qstep {step} on {len(self.picks)} segment(s)"):
            for i in self.picks:
                _, recon = self.store.code(model, cfg, i)
                first, end = model.ctx.seq.segment_range(i)
                coded = self.frames[first:end] if model.layout is None else \
                    self.frames[first:end][:, model.layout.kept]     # copies count once here
                miss = process.grid_to_positions(recon, origin, grid_step).astype(np.float64) - coded
                sse += float(np.einsum("fvi,fvi->", miss, miss))
                count += miss.shape[0] * miss.shape[1]
        return math.sqrt(sse / count) / self.diagonal

    def encode(self, step: int):
        """The whole stream at ``step`` (probed segments reused), as a plain encode writes it."""
        from famc.encoder.pipeline import encode_animation
        kwargs = {"fps": self.fps, "progress": self.bar, "model_builder": self.cache,
                  "segment_coder": self.store}
        self.stats.full_encodes += 1
        self.stats.recodes += 1                    # the model was built before any pass
        with self.bar.within(f"rate control: qp {self.cfg.qp}, residual_qstep {step}, every segment"), \
                _timed(self.stats, "full"):
            return encode_animation(self.frames, self.faces, replace(self.cfg, residual_qstep=step), **kwargs)

    def step_for(self, goal: float) -> int:
        """The residual step whose probe error is ``goal``: from the probes nearest it along
        error ∝ step^α (α read on two probes — the rule's step at the trial's expectation
        counts as one when it was not probed — else :data:`ALPHA`), within :data:`STEP_REACH`."""
        points = dict(self.probed)
        if self.expected is not None and len(points) == 1 and self.rule_step not in points:
            points[self.rule_step] = self.expected      # only until a second probe: it is a trial's
        near = sorted(points.items(), key=lambda p: abs(math.log(max(p[1], 1e-300) / goal)))
        s0, e0 = near[0]
        alpha = step_exponent(near[0], near[1] if len(near) >= 2 else None, ALPHA)
        return self.clamp_step(s0 * (goal / max(e0, 1e-300)) ** (1.0 / alpha))

    def land(self, goal: float, start: int) -> int:
        """The step the probes put nearest ``goal``, from ``start`` (at most :data:`MAX_PROBES`
        probed; the first within :data:`ACCEPT` ends the search)."""
        step = start
        for _ in range(MAX_PROBES):
            error = self.probe(step)
            if ACCEPT[0] <= error / goal <= ACCEPT[1]:
                return step
            new = self.step_for(goal)
            if new in self.probed:
                break
            step = new
        return self.nearest(goal)

    def nearest(self, goal: float) -> int:
        """The probed step nearest ``goal``; of those within :data:`STEP_GAIN` of it the coarsest
        (a finer step that barely moves the error only costs bytes: chain8's grid-bound error
        fell 2 % for a step 4x finer, 2.9x the bytes)."""
        miss = {s: abs(math.log(max(e, 1e-300) / goal)) for s, e in self.probed.items()}
        best = min(miss.values())
        return max(s for s, m in miss.items() if m <= best + STEP_GAIN)

    def clamp_step(self, wanted: float) -> int:
        """``wanted`` as a residual step: within :data:`STEP_REACH` of the rule's, 1..QSTEP_MAX."""
        low, high = self.rule_step / STEP_REACH, self.rule_step * STEP_REACH
        return int(min(QSTEP_MAX, max(1, round(min(high, max(low, wanted))))))


#: A model's probe at its rules within RULE_ACCEPT of the goal is coded in full at the rules
#: (the probes' share of the frames reads the whole within about 2 %); below COARSEN the
#: coarser side of the tolerance is left unused, so the residual step is coarsened towards
#: AIM_UP on that model (fewer bytes; the next coarser qp would need a model of its own).
RULE_ACCEPT = (0.955, 1.045)
COARSEN = 0.985
#: Models built at most, each at the rules of its own qp; then the residual step lands the
#: rest on the nearest.
MAX_MODELS = 2
#: The residual step, when it lands, aims this much above the target (the coarse side of
#: the tolerance is the cheaper one).
AIM_UP = 1.02
#: A second model is put at the coarsest qp expected within SECOND_AIM of the goal: the
#: first model's probe reads the whole's level, so the staircase carries it a qp or two
#: with its in-grid decay alone (chicken qp 32 -> 34: 0.96 a qp).
SECOND_AIM = 1.035


def land(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, kind: str, target: float,
         kwargs: dict, stats: Any) -> tuple[Any, float]:
    """``(result, error)``: models at the rules of the qps the staircase calls for
    (:mod:`famc.encoder.rc_staircase`, the first from patch trials, the next from the
    probe of the last), ended on the first whose probe lands within :data:`RULE_ACCEPT`;
    else the residual step of the nearest lands the goal.  The caller checks the tolerance."""
    from famc.encoder.ratecontrol import rmse_goal
    from famc.encoder.rc_staircase import next_model_qp, trial_qp
    goal = rmse_goal(frames, kind, target)
    per_rmse = target / goal if goal > 0 else 1.0
    q = trial_qp(frames, faces, cfg, goal, kwargs, stats, per_rmse)
    models: dict[int, OneModel] = {}
    readings: dict[int, float] = {}
    step = None
    while True:
        one = models[q] = OneModel(frames, faces, replace(cfg, qp=q), kwargs, stats, per_rmse)
        readings[q] = one.probe(one.rule_step)
        if readings[q] <= 0.0 or RULE_ACCEPT[0] <= readings[q] / goal <= RULE_ACCEPT[1]:
            step = one.rule_step
            break
        following = next_model_qp(readings, goal, RULE_ACCEPT, SECOND_AIM)
        if following is None or len(models) >= MAX_MODELS:
            break
        q = following
    if step is None or readings[q] / goal < COARSEN:
        q = coarsest_below(readings, goal)
        one = models[q]
        step = one.land(goal * AIM_UP, _first_step(one, readings[q], goal * AIM_UP))
    stats.model_builds = sum(m.cache.builds for m in models.values())
    best = _full_passes(one, step, frames, kind, target, goal * AIM_UP, stats)
    stats.reused_segments = sum(m.store.reused for m in models.values())
    return best


def _first_step(one: OneModel, error: float, aim: float) -> int:
    """The step the model's rule-step error ``error`` calls for along step^:data:`ALPHA`,
    within :data:`FIRST_REACH` of the rule's."""
    if error <= 0.0:
        return one.rule_step
    factor = (aim / error) ** (1.0 / ALPHA)
    return one.clamp_step(one.rule_step * min(FIRST_REACH, max(1.0 / FIRST_REACH, factor)))


def _full_passes(one: OneModel, step: int, frames: np.ndarray, kind: str, target: float, aim: float,
                 stats: Any) -> tuple[Any, float]:
    """The whole at ``step`` (probed segments reused); when it misses the tolerance, once
    more at the step the probes put on the aim rescaled by the whole-to-probe ratio."""
    from famc.encoder.ratecontrol import TOLERANCE, _measure
    error_of = _measure(kind)
    best: tuple[Any, float] | None = None
    for n in range(2):
        result = one.encode(step)
        error = float(error_of(frames, result.reconstruction))
        stats.points.append((float(one.cfg.qp), step, error, True))
        if best is None or abs(math.log(max(error, 1e-300) / target)) < abs(math.log(max(best[1], 1e-300) / target)):
            best = (result, error)
        probe = one.probed.get(step, 0.0)
        if n == 1 or error == 0.0 or abs(error / target - 1.0) <= TOLERANCE or probe <= 0:
            break
        scale = (error / one.per_rmse) / probe
        following = one.land(aim / scale, step)
        if following == step:
            break
        step = following
    return best
