"""Errors the codec raises on purpose.

Every deliberate failure of famc is a :class:`FamcError`; a caller that wants
to tell "bad input" from "bug" catches that one class.  Bitstream errors carry
where they happened (syntax element, bit position, value, allowed range) so a
corrupt stream can be diagnosed from the message alone.
"""
from __future__ import annotations


class FamcError(Exception):
    """Base class of every error famc raises deliberately."""


class BitstreamError(FamcError):
    """A bitstream violates the syntax or the semantics of the specification.

    Attributes name the syntax ``element``, the ``bitpos`` at which it starts
    (``None`` when not known), the offending ``value`` and the ``allowed``
    range or set, each optional, so that messages stay uniform.
    """

    def __init__(self, message: str, *, element: str | None = None,
                 bitpos: int | None = None, value: object = None,
                 allowed: str | None = None) -> None:
        self.element = element
        self.bitpos = bitpos
        self.value = value
        self.allowed = allowed
        parts = [message]
        if element is not None:
            parts.append(f"element {element}")
        if bitpos is not None:
            parts.append(f"at bit {bitpos}")
        if value is not None:
            parts.append(f"value {value!r}")
        if allowed is not None:
            parts.append(f"allowed {allowed}")
        super().__init__(parts[0] + ("" if len(parts) == 1 else " (" + ", ".join(parts[1:]) + ")"))


class TruncatedError(BitstreamError):
    """The stream ended before a syntax element was complete."""


class LevelError(BitstreamError):
    """A stream claims sizes beyond what its profile/level lets a decoder allocate."""


class ChecksumError(BitstreamError):
    """A unit's CRC or the decoded-output hash does not match."""
