"""famc.conformance — conformance bitstreams, runner, metrics."""

from famc.bitstream.tool import version as _version

__version__ = _version()
