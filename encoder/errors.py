"""Errors of the encoder's inputs and options.

Both are one-line messages by construction: a command line prints them after
``famc-encode: error:`` and a log keeps one record per failure, so a line
break that comes from the data (a file name, a token of a hostile file) is
written as its escape instead of breaking the message.
"""
from __future__ import annotations

import re

from famc.bitstream.errors import FamcError

# Everything str.splitlines() breaks at: \n, \r, \v, \f, \x1c-\x1e, NEL, LS, PS.
_LINE_BREAKS = re.compile("[\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029]")


def one_line(message: str) -> str:
    """``message`` with every line break replaced by its Python escape (``\\n``, ``\\x85``, ...)."""
    return _LINE_BREAKS.sub(lambda m: repr(m.group())[1:-1], message)


class _OneLineError(FamcError):
    """A :class:`FamcError` whose message never spans several lines."""

    def __init__(self, message: str) -> None:
        super().__init__(one_line(str(message)))


class InputError(_OneLineError):
    """An input animation or mesh is unusable; the message says how to fix it."""


class OptionError(_OneLineError):
    """An encoder option or configuration value is out of range."""
