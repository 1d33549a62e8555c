"""Errors of the encoder's inputs and options."""
from __future__ import annotations

from famc.bitstream.errors import FamcError


class InputError(FamcError):
    """An input animation or mesh is unusable; the message says how to fix it."""


class OptionError(FamcError):
    """An encoder option or configuration value is out of range."""
