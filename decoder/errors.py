"""Errors of the decoder's options (the stream's own errors are famc.bitstream's)."""
from __future__ import annotations

from famc.bitstream.errors import FamcError


class DecodeOptionError(FamcError):
    """A decoder option is unusable for this stream (e.g. frames outside the animation)."""
