"""The encoder's Python API: ``encode`` (bytes) and ``encode_result`` (the stream and its figures).

Both take an animation as arrays or as files, and the options of
``famc-encode`` as keyword arguments; the option list of their docstrings is
generated from :mod:`famc.encoder.config` (the tables its checks use), so the
documented types and ranges are the enforced ones.  :class:`Encoded` is what
the command line's summary prints (:meth:`Encoded.summary`, one definition).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from famc.encoder.config import EncoderConfig, from_options, option_lines, unknown_option

__all__ = ["Encoded", "encode", "encode_result", "measured", "API_OPTIONS"]

#: Keyword arguments of :func:`encode` that are not :class:`EncoderConfig` fields, and their meaning.
API_OPTIONS = {
    "fps": ("float 0.001..1e6, kept to 1/1000; default the input's timing, else none",
            "frames per second recorded in the stream (famc-encode --fps); with none, players use 25"),
    "config": ("path", "a 'key = value' configuration file (famc-encode -c); keyword options override it"),
    "target_kg": ("float > 0", "rate control: choose qp and the residual step for this KG error in % "
                               "(famc-encode --target-kg); exclusive with target_rmse"),
    "target_rmse": ("float > 0", "rate control by RMSE relative to the bbox diagonal (--target-rmse); "
                                 "either target not met within 5 % raises "
                                 "famc.encoder.ratecontrol.TargetMissed (an OptionError) whose .result "
                                 "is the closest encode and .reached its error; a target coarser than "
                                 "qp 0 reaches raises OptionError"),
    "progress": ("bool; default False", "a progress line on standard error when it is a terminal"),
    "usd_prim": ("str, an absolute prim path", "USD input file: the UsdGeomMesh to encode "
                                               "(famc-encode --usd-prim); default the stage's first"),
    "gltf_mesh": ("str name or int index", "glTF input file: the mesh to encode (--gltf-mesh); "
                                           "default the first"),
    "gltf_animation": ("str name or int index", "glTF input file: the animation to sample "
                                                "(--gltf-animation); default the first"),
}
#: The API options that choose within an input file (read_animation's keywords).
_FILE_OPTIONS = ("usd_prim", "gltf_mesh", "gltf_animation")


@dataclass
class Encoded:
    """An encode and its figures (``famc-encode``'s summary, :meth:`summary`).

    Distortions are measured against the input frames (BRIEF §4): ``kg`` in %,
    ``rmse`` and ``max_error`` relative to the first frame's bounding-box
    diagonal; ``max_error_at`` is where the largest vertex error is (1-based
    frame, vertex).  ``unit_bytes`` are the stream's bytes per unit type
    (headers and CRCs included, summing to ``len(stream)``), ``component_bytes``
    the CABAC-coded bytes of each bulk component before padding (mesh faces,
    first frame, part labels, influences, segment transforms, residuals...).
    """
    stream: bytes
    reconstruction: np.ndarray | None   # (F, V, 3) float32: the decoder's output, bit for bit (None: streamed)
    config: EncoderConfig               # every value resolved (what the stream was coded with)
    fps: float | None
    num_parts: int
    unit_bytes: dict[str, int]
    component_bytes: dict[str, float]
    kg: float
    rmse: float
    max_error: float
    max_error_at: tuple[int, int]
    md5: str                            # MD5 of the reconstruction (7.5), as --md5 prints it
    seconds: float = 0.0                # encode time (rate control and search included)
    #: (F, V) of the animation; None: the reconstruction's (a streamed encode keeps none).
    shape: tuple[int, int] | None = None

    @property
    def num_frames(self) -> int:
        return int(self.reconstruction.shape[0] if self.shape is None else self.shape[0])

    @property
    def num_vertices(self) -> int:
        return int(self.reconstruction.shape[1] if self.shape is None else self.shape[1])

    @property
    def mesh_bytes(self) -> int:
        """Bytes of the first frame and connectivity (left out of the FAMC literature's rates)."""
        return self.unit_bytes.get("MESH", 0)

    @property
    def bpvf(self) -> float:
        """Bits per vertex per frame of the whole stream."""
        return 8.0 * len(self.stream) / (self.num_vertices * self.num_frames)

    @property
    def bpvf_without_mesh(self) -> float:
        """Bits per vertex per frame without the first frame and connectivity."""
        return 8.0 * (len(self.stream) - self.mesh_bytes) / (self.num_vertices * self.num_frames)

    def summary(self) -> str:
        """The lines ``famc-encode`` prints after an encode."""
        F, cfg = self.num_frames, self.config
        lines = [f"frames {F}, vertices {self.num_vertices}, parts {self.num_parts}, "
                 f"qp {cfg.qp}, segments of {min(cfg.segment_frames, F)} frames",
                 "bytes per unit type:"]
        lines += [f"  {name.lower():<18} {size:>10}" for name, size in self.unit_bytes.items()]
        if self.component_bytes:
            lines.append("bytes per coded component (CABAC, before padding):")
            lines += [f"  {name:<18} {size:>10.0f}" for name, size in self.component_bytes.items()]
        lines.append(f"total {len(self.stream)} bytes: {self.bpvf:.3f} bpvf, {self.bpvf_without_mesh:.3f} "
                     f"bpvf without the first frame and connectivity; {self.seconds:.2f} s")
        lines.append(f"distortion: KG {self.kg:.4f} %, RMSE {self.rmse:.3e} of the bbox diagonal")
        frame, vertex = self.max_error_at
        lines.append(f"largest vertex error {self.max_error:.3g} of the bbox diagonal (frame {frame}, "
                     f"vertex {vertex}; checked against the input)")
        return "\n".join(lines)


def measured(result: Any, original: np.ndarray, seconds: float = 0.0,
             fps: float | None = None) -> Encoded:
    """The :class:`Encoded` of a pipeline result (:class:`famc.encoder.pipeline.EncodeResult`),
    its distortion measured against the ``original`` frames."""
    from famc.encoder.metrics import compare
    if result.reconstruction is None:       # a streamed encode: measured segment by segment
        kg, rmse_rel = result.distortion
    else:
        m = compare(original, result.reconstruction)
        kg, rmse_rel = m["kg_error"], m["rmse_rel"]
    error, frame, vertex = result.max_error
    return Encoded(result.data, result.reconstruction, result.config, fps, result.num_parts,
                   dict(result.unit_bytes), {k: bits / 8 for k, bits in result.block_bits.items()},
                   float(kg), float(rmse_rel), float(error), (int(frame), int(vertex)),
                   result.md5, seconds, tuple(original.shape[:2]))


def _is_path(value: object) -> bool:
    return isinstance(value, (str, os.PathLike))


def _animation(frames: object, faces: object, cache: object, fps: float | None,
               picks: dict[str, object]):
    """``(frames, faces, fps, surface)`` of arrays, or of files as ``famc-encode -i/--cache`` reads
    them; ``picks`` are the :data:`_FILE_OPTIONS` given (the mesh or animation within the file)."""
    from famc.encoder.errors import InputError, OptionError
    if _is_path(frames):
        if faces is not None:
            raise InputError("encode(path, ...): the input is a file, so faces come from it; give "
                             "the point cache as cache='anim.pc2', not as the second argument")
        from famc.encoder.formats import read_animation
        anim = read_animation(frames, cache, fps=fps, check_timing=True, **picks)
        return anim.frames, anim.faces, anim.fps, anim.surface
    if picks:
        raise OptionError(f"{' and '.join(picks)} {'picks' if len(picks) == 1 else 'pick'} within an "
                          "input file (encode('anim.usd', usd_prim='/Root/body')); with arrays there "
                          "is nothing to pick from")
    if cache is not None:
        raise InputError("cache= goes with an input file (encode('base.obj', cache='base.pc2')); "
                         "with arrays, frames already holds every frame")
    if faces is None:
        raise InputError("encode(frames, faces): arrays need their faces (T, 3); or give an input "
                         "file, encode('base.obj', cache='base.pc2')")
    return frames, faces, fps, None


def _check_api_values(progress: object, targets: dict[str, object]) -> None:
    """The API-only options' types (the rest is checked by config.check and check_fps)."""
    from famc.encoder.errors import OptionError
    if not isinstance(progress, bool):
        raise OptionError(f"progress must be True or False, got {progress!r}")
    if len(targets) > 1:
        raise OptionError("give target_kg or target_rmse, not both")
    for name, value in targets.items():
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(value) and value > 0):
            raise OptionError(f"{name} must be a positive number, got {value!r}")


def _run(frames: object, faces: object, cache: object, options: dict[str, object]):
    """Read, configure and encode: ``(pipeline result, input frames, fps, seconds)``."""
    known = {f.name for f in fields(EncoderConfig)} | set(API_OPTIONS)
    for key in options:
        if key not in known:
            raise unknown_option(key, known | {"cache"})
    options = dict(options)
    config_file, fps = options.pop("config", None), options.pop("fps", None)
    progress = options.pop("progress", False)
    picks = {k: v for k in _FILE_OPTIONS if (v := options.pop(k, None)) is not None}
    targets = {k: v for k in ("target_kg", "target_rmse") if (v := options.pop(k, None)) is not None}
    _check_api_values(progress, targets)
    if fps is not None:
        from famc.encoder.formats.timing import check_fps
        fps = check_fps(fps)
    cfg = from_options(config_file, **options)          # options are checked before any reading
    frames, faces, fps, surface = _animation(frames, faces, cache, fps, picks)
    from famc.encoder.formats import validate_animation
    frames, faces = validate_animation(frames, faces)
    start = time.perf_counter()
    if targets:
        from famc.encoder.ratecontrol import encode_to_target
        (kind, goal), = targets.items()
        result, _ = encode_to_target(frames, faces, cfg, kind=kind.removeprefix("target_"), target=goal,
                                     fps=fps, surface=surface, progress=progress)
    else:
        from famc.encoder.pipeline import encode_animation
        result = encode_animation(frames, faces, cfg, fps=fps, surface=surface, progress=progress)
    return result, frames, fps, time.perf_counter() - start


def encode(frames: Any, faces: Any = None, *, cache: str | os.PathLike | None = None,
           **options: Any) -> bytes:
    """The famc stream of an animation.

    ``frames`` (F, V, 3) positions with ``faces`` (T, 3) vertex indices, or
    an input file as ``famc-encode -i`` takes it (an OBJ with ``cache`` = its
    PC2 / MDD point cache, an OBJ sequence pattern ``'frames/%04d.obj'``, a
    directory of OBJ files, a USD file or a glTF .glb/.gltf); a file's frame rate, polygons, texture
    coordinates and materials are coded as ``famc-encode`` codes them.
    Raises :class:`~famc.encoder.errors.OptionError` (an unknown option names
    the nearest valid one and lists them all, a value out of range says the
    range) or :class:`~famc.encoder.errors.InputError`, both one line.
    :func:`encode_result` returns the stream with the reconstruction and the
    figures.  Options (keyword only):
    """
    return _run(frames, faces, cache, options)[0].data


def encode_result(frames: Any, faces: Any = None, *, cache: str | os.PathLike | None = None,
                  **options: Any) -> Encoded:
    """As :func:`encode`, with the reconstruction, the bytes per component, the rate and the
    distortion (:class:`Encoded`: ``.stream``, ``.reconstruction``, ``.kg``, ``.rmse``,
    ``.max_error``, ``.bpvf``, ``.unit_bytes``, ``.component_bytes``, ``.summary()``).
    Options as :func:`encode`:
    """
    result, original, fps, seconds = _run(frames, faces, cache, options)
    return measured(result, original, seconds, fps)


def _options_text() -> str:
    """The option list of the docstrings, from the checks' own tables (config.py) and API_OPTIONS."""
    lines = [*option_lines(), *(f"{name} ({kind}): {what}" for name, (kind, what) in API_OPTIONS.items())]
    return "\n" + "\n".join(f"    - {line}" for line in lines) + "\n"


encode.__doc__ = (encode.__doc__ or "") + _options_text()
encode_result.__doc__ = (encode_result.__doc__ or "") + _options_text()
