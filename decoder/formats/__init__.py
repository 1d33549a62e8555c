"""Writers of decoded animations (PC2, MDD, OBJ, OBJ sequences).

:func:`write_animation` dispatches on the output name:

* ``*.pc2`` / ``*.mdd``: a point cache (positions only; write the
  connectivity separately with :func:`write_obj` if the user needs it);
* a printf pattern ending in ``.obj`` (``'out/%04d.obj'``) or a directory
  (an existing one, or a name ending in ``/``): one OBJ per frame, numbered
  from 1;
* ``*.glb``: glTF 2.0 binary, mesh + one morph target per frame and an
  animation of the morph weights, for any glTF viewer
  (:mod:`famc.decoder.formats.gltf`);
* a plain ``*.obj``: a single frame (an error for F > 1, since the other
  frames would be lost).

Every file is written through :func:`famc.bitstream.fileio.atomic_write`.
"""
from __future__ import annotations

import os

from famc.bitstream.fileio import OutputError
from famc.decoder.formats.gltf import write_glb
from famc.decoder.formats.mdd import write_mdd
from famc.decoder.formats.obj import (FIRST_FRAME_NUMBER, is_pattern, write_obj,
                                      write_obj_sequence)
from famc.decoder.formats.pc2 import check_frames, write_pc2

__all__ = ["write_animation", "write_glb", "write_pc2", "write_mdd", "write_obj", "write_obj_sequence",
           "FIRST_FRAME_NUMBER"]

OUTPUT_KINDS = ("a .pc2 or .mdd cache, a .glb (glTF 2.0) file, an OBJ pattern such as 'out/%04d.obj', a directory, "
                "or an .obj for one frame")


def write_animation(output: str | os.PathLike, frames: object, faces: object, *,
                    fps: float | None = None) -> list[str]:
    """Write a decoded animation, choosing the format from ``output``; return the files written.

    ``fps`` sets the MDD sample times (default 25); the other formats have
    no frame rate field.
    """
    name = os.fspath(output)
    a = check_frames(frames, name)
    ext = os.path.splitext(name)[1].lower()
    if is_pattern(name):
        if ext != ".obj":
            raise OutputError(f"{name!r}: a numbered sequence must be of .obj files "
                              f"(e.g. 'out/%04d.obj'); got extension {ext or '(none)'!r}")
        return write_obj_sequence(name, a, faces)
    if name.endswith(("/", os.sep)) or os.path.isdir(name):
        return write_obj_sequence(name, a, faces)
    if ext == ".pc2":
        write_pc2(name, a)
    elif ext == ".mdd":
        write_mdd(name, a, 25.0 if fps is None else fps)
    elif ext == ".glb":
        write_glb(name, a, faces, fps)
    elif ext == ".obj":
        if a.shape[0] != 1:
            stem = os.path.splitext(name)[0]
            raise OutputError(f"{name!r}: one OBJ file holds one frame but the animation has "
                              f"{a.shape[0]}; use a pattern such as '{stem}_%04d.obj', a "
                              "directory, or a .pc2/.mdd cache")
        write_obj(name, a[0], faces)
    else:
        raise OutputError(f"{name!r}: unsupported output extension {ext or '(none)'!r}; "
                          f"write {OUTPUT_KINDS}")
    return [name]
