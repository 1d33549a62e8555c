"""The encoder's reconstruction as a file: ``famc-encode -o REC.pc2`` (``REC.mdd``, ``REC.usdc``).

The reconstruction is the decoder's output (``EncodeResult.reconstruction``,
the HM reference software's convention for ``-o``), and it is written as
``famc-decode -o`` writes the whole animation, so the two files are equal
byte for byte:

* PC2: ``startFrame`` 0, ``sampleRate`` 1.0 (one sample per frame), the
  positions as little-endian float32 (the layout
  :func:`famc.encoder.formats.pc2.read_pc2` reads);
* MDD: frame ``t`` at ``t / fps`` seconds, ``fps`` the stream's frame rate
  (its sequence header), else :data:`~famc.encoder.formats.timing.DEFAULT_FPS`;
  big-endian float32, no rest-pose frame;
* USD (``.usdc``, ``.usda``, ``.usd``; needs ``famc[usd]``): the stage
  ``famc-decode -o`` writes, with the stream's polygons, texture coordinates,
  materials and rate (:mod:`famc.encoder.formats.usd_write`).

OBJ and glTF reconstructions come from ``famc-decode``: the encoder does not
carry those writers (the encoder and the decoder share only
:mod:`famc.bitstream`).  Files go through :func:`famc.bitstream.fileio.atomic_write`.
"""
from __future__ import annotations

import os

import numpy as np

from famc.bitstream.fileio import OutputError, atomic_write
from famc.encoder.formats.mdd import MDD_HEADER
from famc.encoder.formats.pc2 import PC2_HEADER, PC2_MAGIC
from famc.encoder.formats.timing import DEFAULT_FPS
from famc.encoder.formats.usd_write import USD_EXTENSIONS, require_usd, write_usd_reconstruction

__all__ = ["RECONSTRUCTION_EXTENSIONS", "check_reconstruction_name", "stream_frame_rate",
           "write_reconstruction", "streams_reconstruction", "ReconstructionWriter"]

RECONSTRUCTION_EXTENSIONS = (".pc2", ".mdd", *USD_EXTENSIONS)
_INT32_MAX = 2**31 - 1


def check_reconstruction_name(path: str | os.PathLike) -> str:
    """``path`` as a str when it names a .pc2, .mdd or USD file, else :class:`OutputError`.

    A USD name also needs usd-core, checked here: before the encode, not after it.
    """
    name = os.fspath(path)
    ext = os.path.splitext(name)[1].lower()
    if ext not in RECONSTRUCTION_EXTENSIONS:
        raise OutputError(f"{name!r}: famc-encode -o writes the reconstruction as a .pc2 or .mdd "
                          f"point cache or as USD ({', '.join(USD_EXTENSIONS)}); for OBJ or glTF "
                          f"decode the stream (famc-decode -b STREAM.famc -o "
                          f"{os.path.basename(name) or 'DEC.glb'})")
    if ext in USD_EXTENSIONS:
        require_usd(name)
    return name


def stream_frame_rate(data: bytes) -> float | None:
    """The frame rate a famc stream's sequence header records, or ``None``."""
    from famc.bitstream import payloads  # noqa: F401  (registers the unit syntaxes)
    from famc.bitstream.stream import DecodingContext, parse_payload
    from famc.bitstream.units import UnitType, split_units
    units = split_units(data)
    if not units or units[0].unit_type != UnitType.SEQUENCE_HEADER:
        raise OutputError("the stream does not start with a sequence header")
    seq, _ = parse_payload(data, units[0], DecodingContext())
    return seq.fps


def _checked(frames: object, name: str) -> np.ndarray:
    a = np.asarray(frames)
    if a.dtype.kind not in "fiu" or a.ndim != 3 or a.shape[2] != 3 or 0 in a.shape[:2]:
        raise OutputError(f"{name}: frames must be a non-empty real (F, V, 3) array, "
                          f"got {a.dtype} {a.shape}")
    if a.shape[0] * a.shape[1] * 3 > _INT32_MAX:
        raise OutputError(f"{name}: {a.shape[0]} frames x {a.shape[1]} vertices exceed the "
                          "int32 counts of the file header")
    return a


def write_reconstruction(path: str | os.PathLike, frames: object, fps: float | None,
                         stream: bytes | None = None) -> None:
    """Write ``frames`` (F, V, 3) to ``path`` (.pc2, .mdd or USD) as ``famc-decode`` would, atomically.

    ``fps`` is the stream's frame rate (``None``: the default 25) and only
    appears in an MDD's frame times.  A USD file also needs the ``stream``
    itself: its connectivity, surface and rate are read from it.
    """
    name = check_reconstruction_name(path)
    a = _checked(frames, name)
    if name.lower().endswith(USD_EXTENSIONS):
        if stream is None:
            raise OutputError(f"{name}: a USD reconstruction needs the stream (its connectivity)")
        write_usd_reconstruction(name, stream, a)
        return
    with atomic_write(name, "wb") as f:
        f.write(_header(name, a.shape[0], a.shape[1], fps))
        f.write(memoryview(np.ascontiguousarray(a, dtype=_body_type(name))).cast("B"))


def _header(name: str, F: int, V: int, fps: float | None) -> bytes:
    """The PC2 or MDD header (MDD: with its frame times) of F frames of V vertices."""
    if name.lower().endswith(".pc2"):
        return PC2_HEADER.pack(PC2_MAGIC, 1, V, 0.0, 1.0, F)
    rate = DEFAULT_FPS if fps is None else float(fps)
    times = (np.arange(F, dtype=np.float64) / rate).astype(">f4")
    return MDD_HEADER.pack(F, V) + times.tobytes()


def _body_type(name: str) -> str:
    return "<f4" if name.lower().endswith(".pc2") else ">f4"


def streams_reconstruction(path: str | os.PathLike) -> bool:
    """True when ``path`` (.pc2 or .mdd) is written segment by segment (:class:`ReconstructionWriter`);
    a USD stage is built from the whole animation."""
    return os.fspath(path).lower().endswith((".pc2", ".mdd"))


class ReconstructionWriter:
    """``famc-encode -o REC.pc2`` (``.mdd``) written as the segments are coded (issue 15, item 3).

    The same bytes as :func:`write_reconstruction` of the whole animation,
    without holding it: ``with ReconstructionWriter(path, F, fps) as w:`` then
    :meth:`add` each segment's positions in frame order (the ``on_segment`` of
    :func:`famc.encoder.pipeline.encode_animation`).  ``fps`` is the frame
    rate the stream will record (MDD frame times); the header is written with
    the first segment, when the vertex count is known.  The file appears
    (atomically) only if every frame was written and no exception left the block.
    """

    def __init__(self, path: str | os.PathLike, num_frames: int, fps: float | None) -> None:
        self.name = check_reconstruction_name(path)
        if not streams_reconstruction(self.name):
            raise OutputError(f"{self.name}: only a .pc2 or .mdd reconstruction is written "
                              "segment by segment")
        self.num_frames, self.fps = int(num_frames), fps
        self.written, self.num_vertices = 0, None
        self._context = self._file = None

    def __enter__(self) -> "ReconstructionWriter":
        self._context = atomic_write(self.name, "wb")
        self._file = self._context.__enter__()
        return self

    def add(self, first: int, positions: np.ndarray) -> None:
        """Frames ``first..`` as ``positions`` (n, V, 3), right after the frames written so far."""
        a = np.asarray(positions)
        if first != self.written or a.ndim != 3 or a.shape[2] != 3 \
                or first + a.shape[0] > self.num_frames:
            raise OutputError(f"{self.name}: frames {first}.. of shape {a.shape} do not follow the "
                              f"{self.written} frames written of {self.num_frames}")
        if self.num_vertices is None:
            self.num_vertices = a.shape[1]
            _checked(a, self.name)
            if self.num_frames * a.shape[1] * 3 > _INT32_MAX:
                raise OutputError(f"{self.name}: {self.num_frames} frames x {a.shape[1]} vertices "
                                  "exceed the int32 counts of the file header")
            self._file.write(_header(self.name, self.num_frames, a.shape[1], self.fps))
        elif a.shape[1] != self.num_vertices:
            raise OutputError(f"{self.name}: {a.shape[1]} vertices after {self.num_vertices}")
        self._file.write(memoryview(np.ascontiguousarray(a, dtype=_body_type(self.name))).cast("B"))
        self.written += a.shape[0]

    def __exit__(self, kind, value, tb) -> bool:
        context, self._context, self._file = self._context, None, None
        if kind is None and self.written != self.num_frames:
            error = OutputError(f"{self.name}: {self.written} of {self.num_frames} frames were "
                                "written; the file is left out")
            context.__exit__(OutputError, error, None)      # removes the temporary file
            raise error
        return bool(context.__exit__(kind, value, tb))
