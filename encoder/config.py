"""The encoder's explicit configuration and the meaning of ``--qp``.

``--qp`` is the one quality knob: higher means higher quality and more bits.
Each step of 6 halves the residual quantiser step (as in H.264, but upwards),
and the geometry grid, the segmentation bound and the transform precision
follow it (:meth:`EncoderConfig.resolved`).  Every derived value can be set
explicitly instead, as an option or as a ``key = value`` line of a config
file (``-c``), in the style of the MPEG reference software.
"""
from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Iterable

import numpy as np

from famc.bitstream.limits import (MAX_LINEAR_BITS, MAX_POSITION_BITS, MAX_RESIDUAL_QSTEP,
                                   MAX_SEGMENT_FRAMES, MAX_TRANSLATION_BITS, MAX_WEIGHT_BITS)
from famc.encoder.errors import OptionError
from famc.encoder.formats.files import read_input

QP_MIN, QP_MAX = 0, 60
#: Largest residual_qstep the encoder writes (the ANIMATION_SEGMENT syntax's limit).
QSTEP_MAX = MAX_RESIDUAL_QSTEP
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
    linear_bits_walk: int = 0               # per segment, walk this far past linear_bits ± 1 while R·D^0.4 falls
    grid_trial: bool = False                # choose position_bits/linear_bits by a trial on a few frames (grid_rule.py)
    rate_trial: bool = False                # rate control starts its qp search from a patch trial (rc_trial.py)
    rate_landing: bool = False              # rate control by the fractional-qp landing (rc_landing.py), not qp secant steps
    keep_face_order: bool = False           # code the faces in input order and rotation (else reordered, mesh_order.py)
    weld: bool = True                       # code coincident vertices once (vertex_copies( ), docs/copies.md)
    weld_tolerance: float = 0.0             # weld vertices this close in every frame (input units); 0 = equal only
    vertex_order: bool = True               # with copies, traversal order where cheaper (docs/copies.md 8.1.5.1)
    welded_faces: bool = True               # with copies, faces over the welded vertices where cheaper (8.1.8)
    welded_choice: str = "full"             # "fans": welded fans only, texcoords not priced (docs/copies.md 8.1.8)
    seam_edges: bool = True                 # welded form: the seams coded once where cheaper (8.1.9)
    texcoord_precision: float = 1e-4        # largest texture-coordinate error; 0 = lossless (binary32 exact)
    jobs: int | None = None                 # parallel workers (not in the stream); None = the cores available (parallel.py)

    def __post_init__(self) -> None:
        # numpy scalars (qp=np.int64(30), max_error=np.float32(...)) become the Python numbers
        # they stand for; wrong types are left for check() to report.
        for f in fields(self):
            value = getattr(self, f.name)
            new = _normalised(value, KINDS[f.name])
            if new is not value:
                object.__setattr__(self, f.name, new)

    def resolved(self, diagonal_steps: float | None = None) -> EncoderConfig:
        """The configuration with every ``None`` replaced by its ``qp``-derived value.

        ``diagonal_steps`` is the bbox diagonal measured in grid steps (known once
        the grid is chosen); it converts the relative residual step to grid units.
        """
        check(self)
        delta = residual_step_rel(self.qp)
        bits = self.position_bits
        if bits is None:
            bits = min(MAX_POSITION_BITS, max(8, math.ceil(math.log2(4.0 / delta))))
        cfg = replace(self, position_bits=bits,
                      max_error=self.max_error if self.max_error is not None else segmentation_bound(delta),
                      linear_bits=self.linear_bits if self.linear_bits is not None else max(4, bits - 5),
                      translation_bits=(self.translation_bits if self.translation_bits is not None
                                        else 0))
        if cfg.residual_qstep is None and diagonal_steps is not None:
            cfg = replace(cfg, residual_qstep=max(1, round(16.0 * delta * diagonal_steps)))
        return cfg


_RANGES = {
    "qp": (QP_MIN, QP_MAX), "segment_frames": (1, MAX_SEGMENT_FRAMES),
    "position_bits": (1, MAX_POSITION_BITS), "weight_bits": (0, MAX_WEIGHT_BITS),
    "max_influences": (1, 16), "linear_bits": (0, MAX_LINEAR_BITS),
    "translation_bits": (0, MAX_TRANSLATION_BITS), "residual_qstep": (1, QSTEP_MAX), "effort": (0, 2),
    "linear_bits_walk": (0, MAX_LINEAR_BITS),
    "jobs": (1, 1024),
}
#: Number options; the rule each must satisfy is in _FLOAT_RULES.
_FLOATS = ("max_error", "deadzone", "transform_lambda", "weld_tolerance", "texcoord_precision")
_BOOLS = ("crc", "hashes", "rdoq", "refit_transforms", "grid_trial", "rate_trial", "rate_landing", "keep_face_order", "weld",
          "vertex_order", "welded_faces", "seam_edges")
_CHOICES = {"criterion": ("paper", "increase"), "welded_choice": ("full", "fans")}
#: The type each option is parsed as from a config file.
KINDS: dict[str, type] = {**{n: int for n in _RANGES}, **{n: float for n in _FLOATS},
                          **{n: bool for n in _BOOLS}, **{n: str for n in _CHOICES}}


#: What each option does, one line each: the documentation of ``famc.encoder.encode``
#: (:func:`option_lines`) is made from it, the types and ranges above and the defaults.
_HELP = {
    "qp": "the quality knob: higher means higher quality and more bits; each +6 halves the "
          "residual step, and the grid, bound and transform precision follow",
    "segment_frames": "frames per independently decodable segment",
    "position_bits": "first-frame grid: 2^bits steps over the bounding box",
    "max_error": "segmentation bound, RMS error relative to the bbox diagonal",
    "criterion": "segmentation merge criterion",
    "weight_bits": "skinning weight precision (0: the partition alone, one-hot skinning)",
    "max_influences": "parts blended per vertex",
    "linear_bits": "precision of the transforms' linear part, 2^-bits",
    "translation_bits": "precision of the translations, 2^-bits grid steps",
    "residual_qstep": "residual quantiser step in 1/16 grid steps",
    "deadzone": "half-width of the residual quantiser's zero bin, in steps",
    "crc": "write the unit CRCs",
    "hashes": "write the decoded-output MD5 units",
    "rdoq": "rate-distortion optimised residual levels (False: dead-zone quantiser)",
    "transform_lambda": "lambda/step^2 of the transforms' rate-distortion quantiser",
    "refit_transforms": "refit the transforms jointly to the skinned prediction",
    "effort": "parameter search: 0 = the fixed rules of qp; 1 = the segmentation bound per "
              "sequence (2-3x the time); 2 = bound, grid and residual step, slower",
    "linear_bits_walk": "per segment, how many bits past linear_bits +- 1 the transform precision may move "
                        "while the rate-distortion cost falls (0: the three precisions only)",
    "rate_landing": "with --target-kg/--target-rmse: land the target by a fractional qp along the rules, "
                    "each candidate probed on two segments (fewer full encodes; measured up to 15 % more bytes "
                    "than the default qp search, so off by default)",
    "rate_trial": "with --target-kg/--target-rmse: start the qp search from the qp a patch trial "
                  "(a fifth of the vertices) predicts; fewer encodes on some inputs, but measured 8 % "
                  "more bytes on chicken at KG 0.05, so off by default",
    "grid_trial": "choose the first-frame grid and the transform precision per animation by coding "
                  "the rules and finer candidates on a few frames (encoder/grid_rule.py)",
    "keep_face_order": "code the faces in input order and rotation (else reordered, cheaper)",
    "weld": "code vertices that coincide in every frame once (UV-seam copies)",
    "weld_tolerance": "also weld vertices this close in every frame (input units)",
    "vertex_order": "with welded copies, code the vertices along the surface (traversal order, "
                    "vertex_order_flag 1) when that is cheaper than the input's order (False: always "
                    "the input's order); the output keeps the input's",
    "welded_faces": "with welded copies, code the faces over the welded vertices plus each corner's "
                    "copy (welded_faces_flag 1) when that is cheaper (False: always over the output "
                    "vertices)",
    "welded_choice": "full: the welded form as fans or as triangles joined by polygon_diagonals( ), "
                     "the texture coordinates priced too; fans: as fans only, priced without them "
                     "(the first welded form's choice)",
    "seam_edges": "with the welded form and copies numbered right after their vertex (Blender's "
                  "exports), code the seams once, as a flag per welded edge (seam_edges_flag 1), "
                  "when that is cheaper than vertex_copies( ) plus corner_copies( )",
    "texcoord_precision": "largest texture-coordinate error",
    "jobs": "worker processes/threads for the segments and the part removal (the stream is the "
            "same for every value); default: the cores available, 1 inside a daemonic worker",
}


def _kind_text(name: str) -> str:
    """The type and range of option ``name``, from the tables the checks use."""
    if name in _RANGES:
        lo, hi = _RANGES[name]
        return f"int {lo}..{hi}"
    if name in _FLOATS:
        return "float, " + _FLOAT_RULES[name][1]
    if name in _BOOLS:
        return "bool"
    return "str, " + " or ".join(repr(c) for c in _CHOICES[name])


def option_lines() -> list[str]:
    """One line per :class:`EncoderConfig` option: ``name (type range; default): what it does``."""
    lines = []
    for f in fields(EncoderConfig):
        value = f.default
        default = ("derived from qp" if value is None else
                   f"default {value:g}" if isinstance(value, float) else f"default {value!r}")
        lines.append(f"{f.name} ({_kind_text(f.name)}; {default}): {_HELP[f.name]}")
    return lines


def unknown_option(key: object, valid: Iterable[str]) -> OptionError:
    """The one-line error for an unknown option ``key``: the nearest valid name, then all of them."""
    valid = sorted(valid)
    near = difflib.get_close_matches(str(key), valid, n=1, cutoff=0.6)
    hint = f"; did you mean {near[0]!r}?" if near else ";"
    return OptionError(f"unknown option {_show(key, typed=False)}{hint} valid: {', '.join(valid)}")


def _show(value: object, limit: int = 60, typed: bool = True) -> str:
    """``repr(value)`` cut to one short line, with the type (``typed``) of a bool or str."""
    if isinstance(value, str):
        text = repr(value[:limit]) + ("..." if len(value) > limit else "")
    else:
        text = " ".join(repr(value).split())
        text = text[:limit] + ("..." if len(text) > limit else "")
    return f"{text} ({type(value).__name__})" if typed and isinstance(value, (bool, np.bool_, str)) \
        else text


def _normalised(value: object, kind: type) -> object:
    """numpy scalars as the Python ``kind`` they stand for; anything else unchanged (for check)."""
    if kind is int and isinstance(value, np.integer):
        return int(value)
    if kind is float and isinstance(value, (int, float, np.integer, np.floating)) \
            and not isinstance(value, (bool, np.bool_)):
        return float(value)
    if kind is bool and isinstance(value, np.bool_):
        return bool(value)
    return value


def _check_int(name: str, value: object) -> None:
    lo, hi = _RANGES[name]
    # bool is an int subclass: qp=True must not pass for 1.
    if value is not None and not (isinstance(value, int) and not isinstance(value, bool)
                                  and lo <= value <= hi):
        raise OptionError(f"{name} must be an integer in {lo}..{hi}, got {_show(value)}")


# What each number option must satisfy beyond being a finite float, and how to say it.
_FLOAT_RULES = {
    "max_error": (lambda x: x > 0, "a positive number"),
    "deadzone": (lambda x: 0.5 <= x <= 1.0, "a number in 0.5..1 (0.5 = plain rounding)"),
    "transform_lambda": (lambda x: x >= 0.0, "a number >= 0 (0 = plain rounding)"),
    "weld_tolerance": (lambda x: x >= 0.0, "a distance >= 0 (0 = weld equal positions only)"),
    "texcoord_precision": (lambda x: 0.0 <= x <= 0.5, "a number in 0..0.5 (0 = lossless)"),
}


def _check_float(name: str, value: object) -> None:
    if value is None and name == "max_error":
        return                              # derived from qp
    rule, what = _FLOAT_RULES[name]
    # bool and str were not turned into floats by _normalised, so they fail here.
    if not (isinstance(value, float) and math.isfinite(value) and rule(value)):
        raise OptionError(f"{name} must be {what}, got {_show(value)}")


def _check_value(name: str, value: object) -> None:
    """Raise :class:`OptionError` (one line) unless ``value`` is valid for option ``name``."""
    if name in _RANGES:
        _check_int(name, value)
    elif name in _FLOATS:
        _check_float(name, value)
    elif name in _BOOLS:
        # crc="no" would otherwise be true.
        if not isinstance(value, bool):
            raise OptionError(f"{name} must be True or False, got {_show(value)}")
    elif value not in _CHOICES[name]:
        choices = " or ".join(repr(c) for c in _CHOICES[name])
        raise OptionError(f"{name} must be {choices}, got {_show(value)}")


def check(cfg: EncoderConfig) -> None:
    """Raise :class:`OptionError` for a value of the wrong type or outside its documented range.

    Integer options refuse ``bool``; number options refuse ``bool`` and
    ``str``; numpy scalars were already turned into Python numbers by
    :class:`EncoderConfig` itself.
    """
    for f in fields(cfg):
        _check_value(f.name, getattr(cfg, f.name))


_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")
_NUMBER = {int: re.compile(r"[+-]?[0-9]+"),
           float: re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?|[+-]?(nan|inf|infinity)",
                             re.IGNORECASE)}


def _parse_value(name: str, text: str, kind: type) -> object:
    """A config file's value text as ``kind``; OptionError unless it is written plainly.

    Python's int() and float() also take "1_000" and other scripts' digits; a
    config file is read as ASCII numbers only, as every other tool would.
    """
    if kind is bool:
        if text.lower() in _TRUE:
            return True
        if text.lower() in _FALSE:
            return False
        raise OptionError(f"{name}: expected true/false, got {_show(text, typed=False)}")
    if kind is str:
        return text
    if not _NUMBER[kind].fullmatch(text):
        what = "an integer" if kind is int else "a number"
        raise OptionError(f"{name}: expected {what}, got {_show(text, typed=False)}")
    try:
        return kind(text)
    except ValueError:              # int() refuses more than 4300 digits
        raise OptionError(f"{name}: {_show(text, typed=False)} has too many digits") from None


def _read_config_lines(config_file: object) -> tuple[str, list[str]]:
    """``(name, lines)`` of a text config file; OptionError for unreadable, binary or non-UTF-8 files."""
    name, data = read_input(config_file, "a config file", OptionError)
    if b"\0" in data:
        raise OptionError(f"{name}: not a text config file (it contains NUL bytes)")
    try:
        text = data.decode("utf-8-sig")    # a BOM from Windows editors is not part of the first key
    except UnicodeDecodeError as exc:
        raise OptionError(f"{name}: not a text config file (invalid UTF-8 at byte {exc.start})") from None
    return name, text.splitlines()


def _key_hint(key: str, known: set[str]) -> str:
    """What to write instead of an unknown key: the near spellings when there are any
    (a typo), else where the keys are listed (the message stays one short line)."""
    from difflib import get_close_matches
    near = get_close_matches(key, sorted(known), n=3, cutoff=0.75)
    if near:
        return "did you mean " + " or ".join(repr(k) for k in near) + "?"
    return "famc-encode --list-config prints every key"


def _file_values(config_file: object) -> dict[str, object]:
    """The ``key = value`` lines of a config file, each checked, errors naming file and line."""
    known = {f.name for f in fields(EncoderConfig)}
    name, lines = _read_config_lines(config_file)
    values: dict[str, object] = {}
    for number, line in enumerate(lines, 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, text = line.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or key not in known:
            got = (f"unknown key {_show(key, typed=False)}" if sep else
                   f"no '=' in {_show(line, typed=False)}")
            raise OptionError(f"{name}:{number}: expected 'key = value' ({_key_hint(key, known)}); {got}")
        try:
            value = _parse_value(key, text.strip(), KINDS[key])
            _check_value(key, value)
        except OptionError as exc:
            raise OptionError(f"{name}:{number}: {exc}") from None
        values[key] = value
    return values


def from_options(config_file: str | Path | None = None, **options: object) -> EncoderConfig:
    """A configuration from a ``key = value`` file (``#`` comments) and then ``options``.

    Options given explicitly (not ``None``) override the file; unknown keys are errors.
    Every error is an :class:`OptionError` with a one-line message; those about the
    file name it and the line.
    """
    known = {f.name for f in fields(EncoderConfig)}
    values = _file_values(config_file) if config_file is not None else {}
    for key, value in options.items():
        if key not in known:
            raise unknown_option(key, known)
        if value is not None:
            values[key] = value
    cfg = EncoderConfig(**values)
    check(cfg)
    return cfg
