"""Writers of decoded animations (PC2, MDD, OBJ, OBJ sequences, glTF, USD).

:func:`write_animation` dispatches on the output name:

* ``*.pc2`` / ``*.mdd``: a point cache (positions only; write the
  connectivity separately with :func:`write_obj` if the user needs it);
* a printf pattern ending in ``.obj`` (``'out/%04d.obj'``) or a directory
  (an existing one, or a name ending in ``/``): one OBJ per frame, frame
  ``k`` (0-based) numbered ``k + 1``;
* ``*.glb``: glTF 2.0 binary with a morph-target animation, the targets
  quantised (``KHR_mesh_quantization``) within half the stream's grid step,
  split into meshes of at most 256 targets (:mod:`famc.decoder.formats.gltf`,
  docs/gltf.md);
* ``*.usd``, ``*.usda``, ``*.usdc``: a ``UsdGeomMesh`` with time-sampled
  points, polygons, ``primvars:st`` and material subsets
  (:mod:`famc.decoder.formats.usd`, docs/usd.md; needs ``famc[usd]``);
* a plain ``*.obj``: a single frame (an error for F > 1, since the other
  frames would be lost).

Timing: ``fps`` is the stream's frame rate, :data:`DEFAULT_FPS` (25) when it
has none; ``first_frame`` is the number of the first frame written (``A`` of
``famc-decode --frames A:B``, 0 for the whole animation), and every format
keeps it: PC2 ``startFrame`` = ``A`` with ``sampleRate`` 1.0 (PC2 counts in
frames and records no frames per second), MDD times ``(A + t) / fps``, OBJ
files numbered from ``A + 1``, glTF keys at ``(A + t) / fps`` seconds
(docs/gltf.md).

Every file is written through :func:`famc.bitstream.fileio.atomic_write`.
"""
from __future__ import annotations

import os

from famc.bitstream.fileio import OutputError
from famc.bitstream.surface import Surface
from famc.decoder.formats.gltf import write_glb
from famc.decoder.formats.mdd import write_mdd
from famc.decoder.formats.obj import (FIRST_FRAME_NUMBER, is_pattern, sequence_files, write_obj,
                                      write_obj_sequence)
from famc.decoder.formats.pc2 import check_frames, write_pc2
from famc.decoder.formats.usd import USD_EXTENSIONS, require_usd, write_usd

__all__ = ["write_animation", "output_files", "write_glb", "write_pc2", "write_mdd", "write_obj", "write_obj_sequence",
           "FIRST_FRAME_NUMBER", "DEFAULT_FPS"]

#: Frames per second of a stream that records no frame rate.
DEFAULT_FPS = 25.0

OUTPUT_KINDS = ("a .pc2 or .mdd cache, a .glb (glTF 2.0) file, a .usd/.usda/.usdc file, "
                "an OBJ pattern such as 'out/%04d.obj', a directory, "
                "or an .obj for one frame")


def _is_sequence(name: str) -> bool:
    """A numbered pattern or a directory: one OBJ file per frame."""
    return is_pattern(name) or name.endswith(("/", os.sep)) or os.path.isdir(name)


def output_files(output: str | os.PathLike, num_frames: int, first_frame: int = 0) -> list[str]:
    """The files :func:`write_animation` would write for ``num_frames`` frames, in frame order.

    ``first_frame`` numbers an OBJ sequence's files as :func:`write_animation` does.

    Raises :class:`OutputError` for a name no writer takes: a numbered pattern
    that is not ``.obj`` (``'dir/%04d.pc2'`` would otherwise be one file named
    ``%04d.pc2``), an unknown extension, or one ``.obj`` for several frames.
    """
    name = os.fspath(output)
    ext = os.path.splitext(name)[1].lower()
    if _is_sequence(name):
        if is_pattern(name) and ext != ".obj":
            raise OutputError(f"{name!r}: a numbered sequence must be of .obj files "
                              f"(e.g. 'out/%04d.obj'); a {ext or '(none)'!r} file holds every "
                              "frame, so give it a plain name")
        return sequence_files(name, num_frames, first_frame)
    if ext == ".obj" and num_frames != 1:
        stem = os.path.splitext(name)[0]
        raise OutputError(f"{name!r}: one OBJ file holds one frame but the animation has "
                          f"{num_frames}; use a pattern such as '{stem}_%04d.obj', a "
                          "directory, or a .pc2/.mdd cache")
    if ext in USD_EXTENSIONS:
        require_usd(name)                       # before any decoding: usd-core is optional
    elif ext not in (".pc2", ".mdd", ".glb", ".obj"):
        raise OutputError(f"{name!r}: unsupported output extension {ext or '(none)'!r}; "
                          f"write {OUTPUT_KINDS}")
    return [name]


def write_animation(output: str | os.PathLike, frames: object, faces: object, *,
                    fps: float | None = None, surface: Surface | None = None,
                    first_frame: int = 0) -> list[str]:
    """Write a decoded animation, choosing the format from ``output``; return the files written.

    ``fps`` (default :data:`DEFAULT_FPS`) times the MDD samples, the glTF
    keys and the USD time codes; ``first_frame`` is the number of row 0 of ``frames``, kept by every
    format (module docstring).  ``surface`` (an Asset-profile stream's
    polygons, texture coordinates and materials) goes into OBJ, glTF and USD
    output; a point cache holds positions only.
    """
    name = os.fspath(output)
    a = check_frames(frames, name)
    files = output_files(name, a.shape[0], first_frame)
    ext = os.path.splitext(name)[1].lower()
    rate = DEFAULT_FPS if fps is None else fps
    if _is_sequence(name):
        return write_obj_sequence(name, a, faces, surface=surface, first_frame=first_frame)
    if ext == ".pc2":
        write_pc2(name, a, start_frame=first_frame)
    elif ext == ".mdd":
        write_mdd(name, a, rate, first_frame=first_frame)
    elif ext == ".glb":
        write_glb(name, a, faces, rate, surface=surface, first_frame=first_frame)
    elif ext in USD_EXTENSIONS:
        write_usd(name, a, faces, rate, surface=surface, first_frame=first_frame)
    else:
        write_obj(name, a[0], faces, surface=surface)
    return files
