"""The encoder's explicit configuration and the meaning of ``--qp``.

``--qp`` is the one quality knob: higher means higher quality and more bits.
Each step of 6 halves the residual quantiser step (as in H.264, but upwards),
and the geometry grid, the segmentation bound and the transform precision
follow it (:meth:`EncoderConfig.resolved`).  Every derived value can be set
explicitly instead, as an option or as a ``key = value`` line of a config
file (``-c``), in the style of the MPEG reference software.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

from famc.encoder.errors import OptionError

QP_MIN, QP_MAX = 0, 60
#: Largest residual_qstep the encoder writes (ANIMATION_SEGMENT syntax, 16 bits).
QSTEP_MAX = 65535
#: Default quality: visually lossless (KG error about 0.1-0.2 % on the test animations).
DEFAULT_QP = 30
DEFAULT_SEGMENT_FRAMES = 64


def residual_step_rel(qp: int) -> float:
    """Residual quantiser step relative to the bounding-box diagonal at ``qp``."""
    return 0.06 * 2.0 ** (-qp / 6.0)


def segmentation_bound(delta: float) -> float:
    """The segmentation bound (relative RMS) that suits a residual step ``delta``.

    Measured on dance and horse-gallop (docs/codec.md): the best bound is about
    0.5·delta at qp 18, 1·delta at qp 30 and 2·delta at qp 42 — it shrinks
    slower than the step, because parts cost transform bits at every frame
    while their prediction gain saves residual bits only above the step.
    """
    return 0.078 * delta ** (2.0 / 3.0)


@dataclass(frozen=True)
class EncoderConfig:
    """Every encoder decision that is not derived from the input.  ``None`` = derive from ``qp``."""
    qp: int = DEFAULT_QP
    segment_frames: int = DEFAULT_SEGMENT_FRAMES
    position_bits: int | None = None        # first-frame grid: 2^bits steps over the bbox
    max_error: float | None = None          # segmentation bound, RMS relative to the diagonal
    criterion: str = "paper"
    weight_bits: int = 8                    # 0: one-hot skinning (the partition alone)
    max_influences: int = 4
    linear_bits: int | None = None          # transform precision, 2^-bits
    translation_bits: int | None = None     # translation precision, 2^-bits grid steps
    residual_qstep: int | None = None       # residual step in 1/16 grid steps
    deadzone: float = 2.0 / 3.0             # half-width of the residual quantiser's zero bin, in steps
    crc: bool = True
    hashes: bool = True                     # decoded-output MD5 units
    rdoq: bool = True                       # rate-distortion optimised residual levels (encoder/rdoq.py)
    transform_lambda: float = 0.01          # λ/Δ² of the transforms' RD quantiser; 0 = plain rounding
    refit_transforms: bool = True           # refit the transforms to the skinned prediction (eq. 6)
    effort: int = 0                         # 0: the fixed rules; 1, 2: RD search of bound/step/grid (rdsearch.py)
    keep_face_order: bool = False           # code the faces in input order and rotation (else reordered, mesh_order.py)

    def resolved(self, diagonal_steps: float | None = None) -> EncoderConfig:
        """The configuration with every ``None`` replaced by its ``qp``-derived value.

        ``diagonal_steps`` is the bbox diagonal measured in grid steps (known once
        the grid is chosen); it converts the relative residual step to grid units.
        """
        check(self)
        delta = residual_step_rel(self.qp)
        bits = self.position_bits
        if bits is None:
            bits = min(18, max(8, math.ceil(math.log2(4.0 / delta))))
        cfg = replace(self, position_bits=bits,
                      max_error=self.max_error if self.max_error is not None else segmentation_bound(delta),
                      linear_bits=self.linear_bits if self.linear_bits is not None else max(4, bits - 5),
                      translation_bits=(self.translation_bits if self.translation_bits is not None
                                        else 0))
        if cfg.residual_qstep is None and diagonal_steps is not None:
            cfg = replace(cfg, residual_qstep=max(1, round(16.0 * delta * diagonal_steps)))
        return cfg


_RANGES = {
    "qp": (QP_MIN, QP_MAX), "segment_frames": (1, 1024), "position_bits": (1, 18),
    "weight_bits": (0, 12), "max_influences": (1, 16), "linear_bits": (0, 20),
    "translation_bits": (0, 8), "residual_qstep": (1, QSTEP_MAX), "effort": (0, 2),
}


def check(cfg: EncoderConfig) -> None:
    """Raise :class:`OptionError` for a value outside its documented range."""
    for name, (lo, hi) in _RANGES.items():
        value = getattr(cfg, name)
        if value is not None and not (isinstance(value, int) and lo <= value <= hi):
            raise OptionError(f"{name} must be an integer in {lo}..{hi}, got {value!r}")
    if cfg.max_error is not None and not (math.isfinite(cfg.max_error) and cfg.max_error > 0):
        raise OptionError(f"max_error must be a positive number, got {cfg.max_error!r}")
    if not 0.5 <= cfg.deadzone <= 1.0:
        raise OptionError(f"deadzone must be in 0.5..1 (0.5 = plain rounding), got {cfg.deadzone!r}")
    if not (math.isfinite(cfg.transform_lambda) and cfg.transform_lambda >= 0.0):
        raise OptionError(f"transform_lambda must be a number >= 0 (0 = plain rounding), "
                          f"got {cfg.transform_lambda!r}")
    if cfg.criterion not in ("paper", "increase"):
        raise OptionError(f"criterion must be 'paper' or 'increase', got {cfg.criterion!r}")


def _parse_value(name: str, text: str, kind: type) -> object:
    if kind is bool:
        if text.lower() in ("1", "true", "yes", "on"):
            return True
        if text.lower() in ("0", "false", "no", "off"):
            return False
        raise OptionError(f"{name}: expected true/false, got {text!r}")
    try:
        return kind(text)
    except ValueError:
        raise OptionError(f"{name}: expected {kind.__name__}, got {text!r}") from None


def from_options(config_file: str | Path | None = None, **options: object) -> EncoderConfig:
    """A configuration from a ``key = value`` file (``#`` comments) and then ``options``.

    Options given explicitly (not ``None``) override the file; unknown keys are errors.
    """
    known = {f.name: f for f in fields(EncoderConfig)}
    kinds = {"qp": int, "segment_frames": int, "position_bits": int, "max_error": float,
             "criterion": str, "weight_bits": int, "max_influences": int, "linear_bits": int,
             "translation_bits": int, "residual_qstep": int, "deadzone": float, "crc": bool,
             "hashes": bool, "transform_lambda": float, "refit_transforms": bool,
             "rdoq": bool, "effort": int,
             "keep_face_order": bool}
    values: dict[str, object] = {}
    if config_file is not None:
        try:
            lines = Path(config_file).read_text(encoding="utf-8").splitlines()
        except OSError as exc:
            raise OptionError(f"cannot read config file {config_file}: {exc.strerror}") from None
        for number, line in enumerate(lines, 1):
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            key, sep, text = line.partition("=")
            key = key.strip().replace("-", "_")
            if not sep or key not in known:
                raise OptionError(f"{config_file}:{number}: expected 'key = value' with a key among "
                                  f"{', '.join(sorted(known))}")
            values[key] = _parse_value(key, text.strip(), kinds[key])
    for key, value in options.items():
        if key not in known:
            raise OptionError(f"unknown encoder option {key!r}")
        if value is not None:
            values[key] = value
    cfg = EncoderConfig(**values)
    check(cfg)
    return cfg
