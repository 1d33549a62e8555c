"""The rate control's fast path: the target landed by a fractional qp along the rules, at
about one encode (issue 15 item 1).

The error of the rules of ``--qp`` falls by about 2^(-1/6) per qp, and every rule
(:meth:`famc.encoder.config.EncoderConfig.resolved`) is a continuous function of
the residual step δ except the first-frame grid (``position_bits``, and with it
``linear_bits``), which moves every 6 qp.  So the setting of a *fractional* qp q
— the bound, the grid and the residual step of δ(q) given explicitly — lies on
the rules' rate–distortion curve between its integer points, and the target is
landed by q alone: the residual step stays the rule's (moving it alone pulls
the error weakly, error ∝ step^0.15–0.6, and costs bytes: rc15b's +14 %).

Cost.  One encode is about 55 % segmentation, 15 % skinning fit, 20 % segments.
The segmentation is made once, at a bound :data:`MARGIN_QP` finer than the
prior's, and continued to each coarser bound (:class:`~famc.encoder.rc_segments.BoundLadder`);
a candidate finer than that keeps its partition (a bound at most
:data:`REUSE_QP` qp coarser than its rule's, which ``--effort`` shows costs
nothing).  A candidate costs its skinning fit and :data:`PROBE_SEGMENTS` coded
segments (its error level, scaled by the whole-to-probe ratio of the last full
pass); only a candidate whose estimate is within :data:`AIM` of the goal codes
its remaining segments, and that full pass is measured exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from famc.bitstream import process
from famc.encoder.config import QP_MAX, QP_MIN, QSTEP_MAX, EncoderConfig, residual_step_rel, segmentation_bound
from famc.encoder.geometry import quantise_first_frame
from famc.encoder.progress import Progress
from famc.bitstream.limits import MAX_POSITION_BITS

#: Relative RMSE over the relative residual step at the rules of ``--qp`` (chicken 0.14,
#: cow 0.36: their geometric mean; the first candidate's probe corrects it per animation).
KAPPA = 0.22
#: The ladder's finest bound is the rule's of the prior qp + MARGIN_QP.
MARGIN_QP = 1.0
#: A candidate up to REUSE_QP finer than the ladder's finest keeps its partition; beyond,
#: a new ladder is segmented.
REUSE_QP = 4.0
#: A candidate is coded in full when its estimated error is within AIM of the goal.
AIM = 0.025
#: Segments coded to read a candidate's error level.
PROBE_SEGMENTS = 2
#: Candidates (models) at most, candidates probed at most (the last is coded in full),
#: and full passes at most.
MAX_CANDIDATES = 5
MAX_TRIES = 7
MAX_FULL = 3
#: d ln(error) / d qp of the rules before two candidates measure it (error ∝ step).
SLOPE = -math.log(2.0) / 6.0
SLOPE_RANGE = (0.3 * SLOPE, 2.0 * SLOPE)      # (most negative is SLOPE_RANGE[1])


def predicted_qp(rmse_goal: float) -> float:
    """The fractional qp whose rules give a relative RMSE of ``rmse_goal``: KAPPA · δ(qp)."""
    return 6.0 * math.log2(KAPPA * residual_step_rel(0) / rmse_goal)


def clamp(q: float) -> float:
    return min(float(QP_MAX), max(float(QP_MIN), q))


def rule_at(cfg: EncoderConfig, q: float, first: np.ndarray) -> EncoderConfig:
    """The rules of fractional qp ``q`` with every value explicit (``first``: the first frame,
    whose grid converts the residual step to grid units as ``resolved`` does)."""
    delta = residual_step_rel(q)
    bits = min(MAX_POSITION_BITS, max(8, math.ceil(math.log2(4.0 / delta))))
    _, step_bits, _ = quantise_first_frame(first, bits)
    step = process.float32_from_bits(step_bits)
    diagonal = float(np.linalg.norm(first.max(axis=0) - first.min(axis=0)))
    steps = max(diagonal / step, 1.0)
    qstep = min(QSTEP_MAX, max(1, round(16.0 * delta * steps)))
    return replace(cfg, qp=int(round(q)), position_bits=bits, max_error=segmentation_bound(delta),
                   linear_bits=max(4, bits - 5), translation_bits=0, residual_qstep=qstep)


@dataclass
class Point:
    """A candidate's measured or estimated error (relative RMSE of the coded vertices)."""
    q: float
    error: float
    exact: bool


class Candidate:
    """The model of one setting, its probed and coded segments."""

    def __init__(self, coder: "Coder", q: float, cfg: EncoderConfig, labels: np.ndarray) -> None:
        from famc.encoder.pipeline import build_model
        self.coder, self.q = coder, q
        coder.stats.model_builds += 1
        with coder.bar.within(f"rate control: model of qp {q:.2f}"):
            self.model, _, self.cfg = build_model(coder.coded_frames, coder.coded_faces, cfg, coder.fps,
                                                  labels, coder.layout, progress=coder.bar)
        self.segments: dict[int, tuple[object, np.ndarray]] = {}
        self.sse: dict[int, float] = {}

    def _code(self, index: int) -> tuple[object, np.ndarray]:
        from famc.encoder.segment_coding import best_segment
        if index not in self.segments:
            payload, recon = best_segment(self.model, self.model.transforms, index, self.cfg)
            first, end = self.model.ctx.seq.segment_range(index)
            self.sse[index] = float(np.square(self.model.grid[first:end] - recon).sum())
            self.segments[index] = (payload, recon)
        return self.segments[index]

    def rmse(self, indices) -> float:
        """Relative RMSE (coded vertices) over the segments ``indices``, coding them if needed."""
        seq = self.model.ctx.seq
        for i in indices:
            self._code(i)
        frames = sum(seq.segment_range(i)[1] - seq.segment_range(i)[0] for i in indices)
        sse = sum(self.sse[i] for i in indices)
        g = self.model.geometry
        return math.sqrt(sse / (frames * seq.num_vertices)) * g.step / g.diagonal

    def with_step(self, qstep: int) -> "Candidate":
        """The same model coded at residual step ``qstep`` (nothing coded yet)."""
        other = object.__new__(Candidate)
        other.coder, other.q = self.coder, self.q
        model = self.model
        other.model = replace(model, geometry=replace(model.geometry, qstep=qstep, qstep_given=True))
        if "sensitivity" in model.__dict__:      # a step-free cache comes along
            other.model.__dict__["sensitivity"] = model.__dict__["sensitivity"]
        other.cfg = replace(self.cfg, residual_qstep=qstep)
        other.segments, other.sse = {}, {}
        return other

    def encode(self):
        """The whole stream (the probed segments reused), verified against the input."""
        from famc.encoder import workers
        from famc.encoder.assembly import assemble_stream
        from famc.encoder.pipeline import EncodeResult, verified
        model, cfg, seq = self.model, self.cfg, self.model.ctx.seq
        self.coder.stats.full_encodes += 1
        bar = self.coder.bar
        bar.stage("coding segments", seq.num_segments, "segment")
        missing = [i for i in range(seq.num_segments) if i not in self.segments]

        def coded():
            fresh = workers.segments(lambda k: self._code(missing[k]), len(missing), model.ctx,
                                      work=seq.num_frames * seq.num_vertices)
            done = dict(self.segments)
            for k, segment in zip(missing, fresh):
                done[k] = segment
            for i in range(seq.num_segments):
                yield done[i]
                bar.advance()
        data, recon, digest, sizes, blocks = assemble_stream(model, coded(), crc=cfg.crc, hashes=cfg.hashes)
        self.segments.clear()           # the reconstruction holds them now
        return verified(EncodeResult(data, cfg, model.skin.num_parts, sizes, blocks, recon, digest,
                                     geometry=model.geometry), self.coder.frames)


class Coder:
    """The input (coded vertices, welded layout), its bound ladder and its candidates."""

    def __init__(self, frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, kwargs: dict,
                 stats, bar: Progress) -> None:
        from famc.encoder.pipeline import _asset_layout
        self.frames, self.cfg, self.stats, self.bar = frames, cfg, stats, bar
        self.fps, surface = kwargs.get("fps"), kwargs.get("surface")
        self.layout = _asset_layout(frames, faces, surface, cfg)
        if self.layout is None:
            self.coded_frames, self.coded_faces = frames, faces
        else:
            self.coded_frames = frames[:, self.layout.kept]
            self.coded_faces = self.layout.welded(faces)
        from famc.encoder.mesh_order import order_faces
        self.ordered_faces = order_faces(self.coded_faces, self.coded_frames.shape[1],
                                         keep_order=cfg.keep_face_order)   # as build_model segments
        self.first = np.asarray(frames[0], dtype=np.float64)
        self.ladder = None
        self.ladder_top = math.inf
        self.kept: dict[float, Candidate] = {}

    def partition_at(self, q: float, bound: float) -> np.ndarray | None:
        """The partition for a candidate of qp ``q`` and rule bound ``bound`` (None: one part)."""
        from famc.encoder.pipeline import segmentation_frames
        from famc.encoder.rc_segments import BoundLadder
        F, V = self.coded_frames.shape[:2]
        if F < 2 or V < 2:
            return None
        if self.ladder is None or q > self.ladder_top + REUSE_QP:
            top = clamp(q + MARGIN_QP)
            seen = self.coded_frames
            chosen = segmentation_frames(F, V)
            if chosen.size < F:
                seen = seen[chosen]
            self.stats.segmentations += 1
            with self.bar.within(f"rate control: segmentation from qp {top:.2f}"):
                self.ladder = BoundLadder(seen, self.ordered_faces, segmentation_bound(residual_step_rel(top)),
                                          self.cfg.criterion)
            self.ladder_top = top
        return self.ladder.partition_at(bound)

    def candidate(self, q: float) -> Candidate:
        """The candidate of fractional qp ``q`` (the last few are kept: a return to one costs nothing)."""
        key = round(q, 6)
        if key not in self.kept:
            if len(self.kept) >= 3:
                self.kept.pop(next(iter(self.kept)))
            self.kept[key] = self._new_candidate(q)
        return self.kept[key]

    def _new_candidate(self, q: float) -> Candidate:
        cfg = rule_at(self.cfg, q, self.first)
        labels = self.partition_at(q, cfg.max_error)
        # The bound actually used: a candidate finer than the ladder's top keeps its partition.
        cfg = replace(cfg, max_error=max(cfg.max_error, self.ladder.finest if self.ladder else 0.0))
        return Candidate(self, q, cfg, labels)


def probe_indices(num_segments: int) -> list[int]:
    """:data:`PROBE_SEGMENTS` segments spread over the animation (every one when few)."""
    count = min(num_segments, PROBE_SEGMENTS)
    return sorted({int((k + 0.5) * num_segments / count) for k in range(count)})


def next_q(points: list[Point], goal: float) -> float:
    """The qp the error curve ln e(q) calls for: interpolated inside a bracket of the goal,
    else along the secant of the two points nearest it (slope clipped to :data:`SLOPE_RANGE`),
    else along :data:`SLOPE` from the one point."""
    above = [p for p in points if p.error > goal]
    below = [p for p in points if p.error <= goal]
    if above and below:
        a = min(above, key=lambda p: p.error)
        b = max(below, key=lambda p: p.error)
        if a.error == b.error or b.error <= 0.0:
            return 0.5 * (a.q + b.q)
        t = math.log(goal / a.error) / math.log(b.error / a.error)
        return a.q + min(1.0, max(0.0, t)) * (b.q - a.q)
    near = sorted(points, key=lambda p: abs(math.log(max(p.error, 1e-300) / goal)))
    slope = SLOPE
    if len(near) >= 2 and near[0].q != near[1].q and min(near[0].error, near[1].error) > 0.0:
        secant = math.log(near[1].error / near[0].error) / (near[1].q - near[0].q)
        slope = min(SLOPE_RANGE[0], max(SLOPE_RANGE[1], secant))
    p = near[0]
    return clamp(p.q + math.log(goal / max(p.error, 1e-300)) / slope)


def band_edge(q: float, finer: bool) -> float:
    """Just across the nearest change of the first-frame grid from ``q`` (finer: upwards),
    where the error of the rules jumps."""
    level = math.log2(4.0 / residual_step_rel(0)) + q / 6.0     # position_bits = ceil(level)
    n = math.floor(level) + 1 if finer else math.ceil(level) - 1
    return clamp(6.0 * (n - math.log2(4.0 / residual_step_rel(0))) + (0.01 if finer else -0.01))


def _flat(a: Point, b: Point) -> bool:
    return a.q != b.q and abs(math.log(max(a.error, 1e-300) / max(b.error, 1e-300))) < 0.01


def land(frames: np.ndarray, faces: np.ndarray, cfg: EncoderConfig, kind: str, target: float,
         kwargs: dict, stats, bar: Progress):
    """``(result, error)`` of the candidate nearest the target (the module docstring's steps);
    the caller checks it against the tolerance."""
    from famc.encoder import parallel
    from famc.encoder.ratecontrol import _measure, rmse_goal
    run = _Run(_measure(kind), frames, kind, target, rmse_goal(frames, kind, target), stats, bar)
    q = clamp(predicted_qp(run.goal))
    stats.predicted_qp = q
    coder = Coder(frames, faces, cfg, kwargs, stats, bar)
    with parallel.using(parallel.resolve_jobs(cfg.jobs)):
        points: list[Point] = []
        for n in range(MAX_CANDIDATES):
            cand = coder.candidate(q)
            point = run.try_candidate(cand, f"qp {q:.2f}")
            if run.done:
                break
            points.append(point)
            following = next_q(points, run.goal)
            near = sorted(points, key=lambda p: abs(math.log(max(p.error, 1e-300) / run.goal)))
            if len(near) >= 2 and _flat(near[0], near[1]) and not _brackets(near[0], near[1], run.goal):
                following = band_edge(q, finer=point.error > run.goal)
            jump = _across_a_grid_change(points, run.goal)
            if jump is not None:
                following = jump
            if any(abs(following - p.q) < 0.005 for p in points) or abs(following - q) < 0.005:
                # Inside a jump of the rules' curve (or at an end): the residual step of the
                # finer side's model moves the error the rest of the way.
                finer = [p for p in points if p.error <= run.goal]
                if finer and max(p.q for p in points) < QP_MAX:
                    _step_landing(run, coder.candidate(min(finer, key=lambda p: p.q).q))
                break
            q = following
        run.finish()
    if run.best is None:
        raise AssertionError("the rate control ended without a full pass")
    return run.best


def grid_bits(q: float) -> int:
    """``position_bits`` of the rules at fractional qp ``q``."""
    return min(MAX_POSITION_BITS, max(8, math.ceil(math.log2(4.0 / residual_step_rel(q)))))


def _across_a_grid_change(points: list[Point], goal: float) -> float | None:
    """When the goal's bracket straddles a change of the first-frame grid, the error inside
    each grid is nearly flat and interpolating q across the jump wastes candidates: try the
    coarse grid's finest end, then the fine grid's coarsest end; once both are tried (or
    there is no bracket across grids) None, and a q that repeats ends the q search."""
    above = [p for p in points if p.error > goal]
    below = [p for p in points if p.error <= goal]
    if not (above and below):
        return None
    a = min(above, key=lambda p: p.error)        # the coarse side, nearest the goal
    b = max(below, key=lambda p: p.error)
    if grid_bits(a.q) == grid_bits(b.q):
        return None
    top_of_coarse = band_edge(b.q, finer=False)   # just below the change next to b
    bottom_of_fine = band_edge(top_of_coarse, finer=True)
    if grid_bits(a.q) == grid_bits(top_of_coarse) and a.q < top_of_coarse - 0.3:
        return top_of_coarse
    if b.q > bottom_of_fine + 0.3:
        return bottom_of_fine
    return b.q                                    # both ends tried: the step lands it


def _brackets(a: Point, b: Point, goal: float) -> bool:
    return (a.error - goal) * (b.error - goal) <= 0.0


def _step_landing(run: "_Run", cand: Candidate) -> None:
    """Coarser residual steps of ``cand`` (error below the goal) until the target is landed:
    error ∝ step^α, α read on a secant (:data:`STEP_ALPHA` before two points), the step at
    most :data:`STEP_REACH` times the rule's."""
    rule = cand.cfg.residual_qstep
    points: list[tuple[int, float]] = []
    step = rule
    for _ in range(MAX_CANDIDATES):
        point = run.try_candidate(cand, f"qp {cand.q:.2f}, residual_qstep {step}")
        if run.done:
            return
        points.append((step, point.error))
        alpha = STEP_ALPHA
        if len(points) >= 2 and points[-1][0] != points[-2][0] and min(points[-1][1], points[-2][1]) > 0:
            (s0, e0), (s1, e1) = points[-2], points[-1]
            alpha = min(1.0, max(0.05, math.log(e1 / e0) / math.log(s1 / s0)))
        wanted = step * (run.goal / max(point.error, 1e-300)) ** (1.0 / alpha)
        new = int(min(QSTEP_MAX, rule * STEP_REACH, max(1, round(wanted))))
        if new == step or any(new == s for s, _ in points):
            return
        step = new
        cand = cand.with_step(step)


#: A step landing moves the finer side's residual step along error ∝ step^STEP_ALPHA,
#: at most STEP_REACH times the rule's.
STEP_ALPHA = 0.2
STEP_REACH = 8.0


class _Run:
    """The measured state of one rate control: goal, calibration, best full pass."""

    def __init__(self, error_of, frames, kind, target, goal, stats, bar) -> None:
        self.error_of, self.frames, self.kind, self.target, self.goal = error_of, frames, kind, target, goal
        self.per_rmse = target / goal           # the target's unit per relative RMSE (same SSE)
        self.stats, self.bar = stats, bar
        self.ratio = 1.0                        # whole / probe error of the last full pass
        self.best = None
        self.done = False
        self.tries = 0                          # candidates probed
        self.closest: tuple[float, Candidate] | None = None   # the probed one nearest the goal

    def try_candidate(self, cand: Candidate, name: str) -> Point:
        """Probe ``cand``; code it in full when the estimate is within :data:`AIM` (or when
        the full passes left are needed to end); the point in relative RMSE."""
        from famc.encoder.ratecontrol import TOLERANCE
        stats, bar = self.stats, self.bar
        n = stats.model_builds
        with bar.within(f"rate control {n}: {name} ({self.kind} target {self.target:g})"):
            picks = probe_indices(cand.model.ctx.seq.num_segments)
            stats.probed_segments += len(picks)
            probe = cand.rmse(picks)
        estimate = probe * self.ratio
        self.tries += 1
        miss = abs(math.log(max(estimate, 1e-300) / self.goal))
        if abs(estimate / self.goal - 1.0) > AIM and self.tries < MAX_TRIES:
            stats.points.append((cand.q, cand.cfg.residual_qstep, estimate * self.per_rmse, False))
            if self.closest is None or miss < self.closest[0]:
                self.closest = (miss, cand)
            return Point(cand.q, estimate, False)
        return self.full(cand, name, probe)

    def finish(self) -> None:
        """A full pass of the closest probed candidate when it beats every full pass so far."""
        if self.done or self.closest is None:
            return
        miss, cand = self.closest
        if self.best is None or miss < abs(math.log(max(self.best[1], 1e-300) / self.target)):
            self.full(cand, f"qp {cand.q:.2f}, residual_qstep {cand.cfg.residual_qstep}", None)

    def full(self, cand: Candidate, name: str, probe: float | None) -> Point:
        """Code ``cand`` in full and measure it on every frame."""
        from famc.encoder.ratecontrol import TOLERANCE
        stats, bar = self.stats, self.bar
        with bar.within(f"rate control {stats.model_builds}: {name}, every segment"):
            if probe is None:
                probe = cand.rmse(probe_indices(cand.model.ctx.seq.num_segments))
            result = cand.encode()
        error = float(self.error_of(self.frames, result.reconstruction))
        stats.points.append((cand.q, cand.cfg.residual_qstep, error, True))
        if self.best is None or abs(math.log(max(error, 1e-300) / self.target)) < \
                abs(math.log(max(self.best[1], 1e-300) / self.target)):
            self.best = (result, error)
            stats.labels = cand.model.skin.labels
        self.done = (error == 0.0 or abs(error / self.target - 1.0) <= TOLERANCE
                     or stats.full_encodes >= MAX_FULL)
        self.ratio = (error / self.per_rmse) / probe if probe > 0 else 1.0
        return Point(cand.q, error / self.per_rmse, True)
