"""famc.bitstream — the normative part of famc.

Everything a decoder executes lives here: bit I/O, syntax structures, the
CABAC engine and the reconstruction process.  The encoder reuses these
functions so its reconstruction equals the decoder's output bit for bit.
"""
from famc.bitstream.errors import (BitstreamError, ChecksumError, FamcError,
                                   LevelError, TruncatedError)

from famc.bitstream.tool import version as _version

__version__ = _version()

__all__ = ["__version__", "FamcError", "BitstreamError", "TruncatedError", "LevelError", "ChecksumError"]
