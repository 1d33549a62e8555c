"""glTF 2.0 input, animations: channels, keyframe interpolation, the frame times famc samples at.

glTF 2.0 specification, 3.11 "Animations" and Appendix C "Interpolation":

* a channel drives one node property (``translation``, ``rotation``,
  ``scale`` or morph ``weights``) from a sampler's ``input`` (key times in
  seconds, increasing) and ``output`` (one value per key; for ``weights`` as
  many scalars per key as the mesh has morph targets);
* ``STEP``: the value of the last key at or before ``t``; ``LINEAR``: linear
  interpolation, spherical (slerp, along the shorter arc) for rotations;
  ``CUBICSPLINE``: three outputs per key (in-tangent ``a``, value ``v``,
  out-tangent ``b``) and the cubic Hermite spline
  ``p(s) = (2s³-3s²+1) v_k + td (s³-2s²+s) b_k + (-2s³+3s²) v_k+1 + td (s³-s²) a_k+1``
  with ``td = t_k+1 - t_k``; rotations are normalised after it;
* before the first key and after the last the value is held.

Frame times (:func:`frame_times`, the rule ``docs/gltf.md`` "glTF input"
documents): the union of the animation's key times when they are evenly
spaced (within a thousandth of a frame), at their own rate; otherwise, or
whenever a rate ``fps`` is given, ``t0 + k / fps`` from the first key to the
last, ``fps`` defaulting to famc's 25.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from famc.bitstream.levels import LEVELS
from famc.encoder.errors import InputError
from famc.encoder.formats.gltf_accessors import read_accessor
from famc.encoder.formats.gltf_container import Gltf
from famc.encoder.formats.timing import DEFAULT_FPS

__all__ = ["Channel", "read_channels", "frame_times", "interpolate", "UNIFORM_TOLERANCE"]

PATHS = {"translation": 3, "rotation": 4, "scale": 3, "weights": None}
INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
#: Key times count as evenly spaced when each is within this fraction of a frame of the grid.
UNIFORM_TOLERANCE = 1e-3
#: The most frames any level allows (docs/bitstream.md, Table 10-1): more are refused before sampling.
MAX_FRAMES = max(level.max_frames for level in LEVELS.values())


@dataclass
class Channel:
    """One animation channel: ``values`` (K, C) or, for CUBICSPLINE, (K, 3, C) (in, value, out)."""
    node: int
    path: str
    times: np.ndarray
    values: np.ndarray
    interpolation: str


def _sampler(gltf: Gltf, anim: dict, index: object, where: str) -> tuple[np.ndarray, np.ndarray, str]:
    """``(key times, raw outputs, interpolation)`` of ``anim.samplers[index]``."""
    samplers = anim.get("samplers", [])
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(samplers):
        raise gltf.fail(f"{where}.sampler", f"index {index!r} out of range: the animation has "
                        f"{len(samplers)} samplers")
    s, here = samplers[index], f"{where.rsplit('.channels', 1)[0]}.samplers[{index}]"
    interp = s.get("interpolation", "LINEAR")
    if interp not in INTERPOLATIONS:
        raise gltf.fail(f"{here}.interpolation", f"{interp!r} is not LINEAR, STEP or CUBICSPLINE")
    times = read_accessor(gltf, s.get("input"), f"{here}.input", ("SCALAR",), (5126,))[:, 0]
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise gltf.fail(f"{here}.input", "key times must be finite and strictly increasing")
    return times, read_accessor(gltf, s.get("output"), f"{here}.output"), interp


def _channel(gltf: Gltf, anim: dict, c: int, where: str, targets: dict[int, int]) -> Channel | None:
    """Channel ``c`` as a :class:`Channel`; ``None`` for one without a node (an extension's)."""
    ch = anim["channels"][c]
    here = f"{where}.channels[{c}]"
    target = ch.get("target") if isinstance(ch, dict) else None
    if not isinstance(target, dict):
        raise gltf.fail(here, "a channel needs a target object")
    if "node" not in target:
        return None
    node = gltf.integer(target, "node", f"{here}.target")
    gltf.item("nodes", node, f"{here}.target.node")
    path = target.get("path")
    if path not in PATHS:
        if path == "pointer":
            return None                          # KHR_animation_pointer: nothing famc reads
        raise gltf.fail(f"{here}.target.path", f"{path!r} is not translation, rotation, scale or weights")
    times, out, interp = _sampler(gltf, anim, ch.get("sampler"), here)
    width = PATHS[path] or targets.get(node, 0)
    per_key = 3 if interp == "CUBICSPLINE" else 1
    if width == 0 or out.shape[1] != 1 and out.shape[1] != width or out.size != len(times) * per_key * width:
        raise gltf.fail(here, f"the sampler's output has {out.size} values for {len(times)} keys of "
                        f"{path} ({width} per key{', x3 for CUBICSPLINE' if per_key == 3 else ''})")
    values = out.reshape(len(times), per_key, width) if per_key == 3 else out.reshape(len(times), width)
    return Channel(node, path, times, values, interp)


def read_channels(gltf: Gltf, index: int, targets: dict[int, int]) -> list[Channel]:
    """The channels of ``animations[index]``; ``targets`` maps a node to its mesh's target count."""
    anim = gltf.item("animations", index, "animations")
    where = f"animations[{index}]"
    if not isinstance(anim.get("channels"), list) or not isinstance(anim.get("samplers"), list):
        raise gltf.fail(where, "an animation needs the arrays 'channels' and 'samplers'")
    found = [_channel(gltf, anim, c, where, targets) for c in range(len(anim["channels"]))]
    return [ch for ch in found if ch is not None]


def frame_times(channels: list[Channel], fps: float | None) -> tuple[np.ndarray, float | None]:
    """The times to sample at and their rate (module docstring); one frame at t = 0 without keys."""
    keys = np.unique(np.concatenate([ch.times for ch in channels])) if channels else np.zeros(1)
    if len(keys) == 1:
        return keys, fps
    t0, t1 = float(keys[0]), float(keys[-1])
    if fps is None:
        step = (t1 - t0) / (len(keys) - 1)
        grid = t0 + step * np.arange(len(keys))
        if np.all(np.abs(keys - grid) <= UNIFORM_TOLERANCE * step):
            return keys, 1.0 / step
        fps = DEFAULT_FPS
    count = math.floor((t1 - t0) * fps + UNIFORM_TOLERANCE) + 1
    if count > MAX_FRAMES:
        raise InputError(f"the animation lasts {t1 - t0:g} s: {count} frames at {fps:g} fps, more "
                         f"than the {MAX_FRAMES} a famc stream holds (level {max(LEVELS)}); give a "
                         "lower --fps")
    return t0 + np.arange(count) / fps, fps


def _slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Unit quaternions between ``q0`` and ``q1`` (rows) at fractions ``s``, the shorter arc."""
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.clip(np.abs(dot), 0.0, 1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    near = sin < 1e-6                            # (almost) equal: lerp is exact to rounding
    safe = np.where(near, 1.0, sin)
    w0 = np.where(near, 1.0 - s, np.sin((1.0 - s) * theta) / safe)
    w1 = np.where(near, s, np.sin(s * theta) / safe)
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def interpolate(ch: Channel, t: np.ndarray) -> np.ndarray:
    """The channel's value at each time of ``t``: ``(len(t), C)`` (Appendix C)."""
    keys, K = ch.times, len(ch.times)
    cubic = ch.interpolation == "CUBICSPLINE"
    value = ch.values[:, 1] if cubic else ch.values
    if ch.interpolation == "STEP" or K == 1:
        return value[np.clip(np.searchsorted(keys, t, side="right") - 1, 0, K - 1)]
    k = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, K - 2)
    td = keys[k + 1] - keys[k]
    s = np.clip((t - keys[k]) / td, 0.0, 1.0)
    if cubic:
        s2, s3 = s * s, s * s * s
        out = ((2 * s3 - 3 * s2 + 1)[:, None] * value[k]
               + (td * (s3 - 2 * s2 + s))[:, None] * ch.values[k, 2]
               + (-2 * s3 + 3 * s2)[:, None] * value[k + 1]
               + (td * (s3 - s2))[:, None] * ch.values[k + 1, 0])
        if ch.path == "rotation":
            out = out / np.linalg.norm(out, axis=1, keepdims=True)
        return out
    if ch.path == "rotation":
        return _slerp(value[k], value[k + 1], s)
    return (1.0 - s)[:, None] * value[k] + s[:, None] * value[k + 1]
