"""famc.encoder — the non-normative encoder: inputs, segmentation, fitting, rate control.

``encode(frames, faces, **options) -> bytes`` is the Python API (the options
of ``famc-encode``: ``qp``, ``segment_frames``, ``config`` ...).
"""
from __future__ import annotations


def encode(frames, faces, **options) -> bytes:
    """Encode an animation; see :func:`famc.encoder.pipeline.encode`."""
    from famc.encoder.pipeline import encode as _encode
    return _encode(frames, faces, **options)


from famc.bitstream.tool import version as _version

__version__ = _version()

__all__ = ["__version__", "encode"]
