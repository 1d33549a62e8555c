"""OBJ ``f`` statements: polygon corners ``v``, ``v/vt``, ``v/vt/vn`` or ``v//vn``, parsed in bulk.

The face lines are joined into one byte string and taken apart with numpy:
*corners* are the whitespace-separated tokens after the keyword, *fields*
the non-empty runs between slashes, and a field's *slot* (0 vertex, 1
texture coordinate, 2 normal) the number of slashes before it in its
corner.  Indices are parsed as decimal integers in numpy (longer than 18
digits, which only leading zeros or hostile files have, through Python's
``int``).  The normal field is never read: famc does not carry normals,
viewers recompute them from the animated positions.

Anything wrong is only *flagged* in bulk.  The first flagged line is then
checked again, alone, by :func:`line_problem` (plain Python, one rule after
the other), which words the message; so the bulk path stays branch-free and
every message names the first bad line of the file.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

__all__ = ["Corners", "parse_corners", "resolve", "line_problem", "show", "INDEX_LIMIT"]

_WS = np.zeros(256, dtype=bool)
_WS[[9, 10, 11, 12, 13, 32]] = True             # the bytes bytes.split() separates at
_DIGIT = np.zeros(256, dtype=bool)
_DIGIT[48:58] = True
_SLASH, _PLUS, _MINUS, _NEWLINE, _SPACE = 47, 43, 45, 10, 32
_MAX_DIGITS = 18                                # 10^18 < 2^63: exact in int64
_INTEGER = re.compile(rb"[+-]?[0-9]+")
#: Index magnitudes from here up are out of range whatever the file (no file has 2^62 statements).
INDEX_LIMIT = 2**62


def show(token: bytes, limit: int = 40) -> str:
    """A token for a message: decoded, quoted, and cut short (a hostile line can be megabytes)."""
    text = token[:limit].decode(errors="replace")
    return repr(text + ("..." if len(token) > limit else ""))


@dataclass
class Corners:
    """The corners of L face lines as written: raw 1-based or negative (relative) indices."""
    degrees: np.ndarray             # (L,) corners per line
    line: np.ndarray                # (C,) face line (0..L-1) of each corner
    vertex: np.ndarray              # (C,) int64 raw vertex index (unusable where ``bad``)
    texcoord: np.ndarray            # (C,) int64 raw vt index, 0 where the corner has none
    has_texcoord: np.ndarray        # (C,) bool: the corner has a (non-empty) vt field
    bad: np.ndarray                 # (C,) bool: a malformed corner (worded by line_problem)


def _integers(a: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The fields ``a[starts[i]:ends[i]]`` as integers (magnitudes capped at INDEX_LIMIT), and
    which fields are not ``[+-]?[0-9]+``.  Fields are separated by non-digits only."""
    if not len(starts):
        return np.zeros(0, np.int64), np.zeros(0, bool)
    sign = a[starts]
    begin = starts + ((sign == _PLUS) | (sign == _MINUS))
    # Digits from one field's start to the next one's: the field's own (separators have none).
    nd = np.add.reduceat(_DIGIT[a].view(np.uint8), starts, dtype=np.int64)
    bad = (nd != ends - begin) | (nd == 0)
    value = np.zeros(len(starts), dtype=np.int64)
    # Horner's rule one digit position at a time, over the fields that still have digits.
    sel = np.flatnonzero(~bad & (nd <= _MAX_DIGITS))
    pos, left = begin[sel], nd[sel]
    while sel.size:
        value[sel] = value[sel] * 10 + (a[pos] - 48)
        pos, left = pos + 1, left - 1
        more = left > 0
        sel, pos, left = sel[more], pos[more], left[more]
    for f in np.flatnonzero(~bad & (nd > _MAX_DIGITS)).tolist():
        digits = a[begin[f]:ends[f]].tobytes().lstrip(b"0")    # int() refuses 4300+ digits
        value[f] = INDEX_LIMIT if len(digits) > 19 else min(int(digits or b"0"), INDEX_LIMIT)
    return np.where(sign == _MINUS, -value, value), bad


def parse_corners(lines: list[bytes], idx: list[int]) -> Corners:
    """The corners of the face lines ``lines[i]`` for ``i`` in ``idx`` (each starting with ``f``)."""
    a = np.frombuffer(bytearray(b"\n".join([lines[i] for i in idx])), dtype=np.uint8)
    newline = a == _NEWLINE
    if len(a):
        a[0] = _SPACE                           # the keywords: every line starts with "f"
        a[1:][newline[:-1]] = _SPACE
    ws = _WS[a]
    slash = a == _SLASH
    field = ~ws & ~slash
    starts_token = ~ws
    starts_token[1:] &= ws[:-1]
    starts_field = field.copy()
    starts_field[1:] &= ~field[:-1]
    # Running counts turn "which line / corner is byte i in, after how many slashes" into lookups.
    count = np.int32 if len(a) < 2**31 else np.int64
    line_of, token_of, slashes = (np.cumsum(m, dtype=count) for m in (newline, starts_token, slash))
    token_start = np.flatnonzero(starts_token)
    f_start = np.flatnonzero(starts_field)
    f_end = np.flatnonzero(field & np.concatenate([~field[1:], [True]])) + 1
    token = token_of[f_start] - 1
    first = token_start[token]
    slot = slashes[f_start] - slashes[first] + slash[first]     # slashes before the field in its corner
    value, bad_field = _integers(a, f_start, f_end)
    C = len(token_start)
    per_token = np.bincount(token_of[slash] - 1, minlength=C)
    vertex, texcoord = np.zeros(C, np.int64), np.zeros(C, np.int64)
    has_vertex, has_texcoord, bad = (np.zeros(C, bool) for _ in range(3))
    for s, target, present in ((0, vertex, has_vertex), (1, texcoord, has_texcoord)):
        sel = slot == s
        target[token[sel]] = value[sel]
        present[token[sel]] = True
        bad[token[sel & bad_field]] = True
    bad |= ~has_vertex | (per_token > 2)
    line = line_of[token_start]
    return Corners(np.bincount(line, minlength=len(idx)), line.astype(np.int64), vertex, texcoord,
                   has_texcoord, bad)


def resolve(raw: np.ndarray, before: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """0-based indices of raw OBJ indices (``-1``: the latest of the ``before`` defined so far),
    and which are out of ``0..count-1``."""
    index = np.where(raw > 0, raw - 1, before + raw)
    return index, (raw == 0) | (index < 0) | (index >= count)


def _out_of_range(what: str, value: int, before: int, count: int, plural: str) -> str | None:
    index = value - 1 if value > 0 else before + value
    if value != 0 and 0 <= index < count:
        return None
    why = ("0 is not a valid OBJ index (indices start at 1)" if value == 0 else
           f"only {before} {plural} are defined before this line" if value < 0 else
           f"the file has {count} {plural}")
    return f"face {what} index {value} is out of range: {why}"


def line_problem(line: bytes, v_before: int, n_vertices: int, vt_before: int, n_texcoords: int,
                 texcoord_mode: tuple[bool, int] | None) -> str | None:
    """What is wrong with one face line (``f ...``), or ``None``; the rules in the order checked.

    ``texcoord_mode`` is ``(has_vt, line number)`` of the file's first corner:
    every corner must have a ``vt`` index if that one has, and none otherwise.
    """
    tokens = line.split()[1:]
    if len(tokens) < 3:
        return f"face is only {len(tokens)} vertex index(es); a face needs at least 3"
    for token in tokens:
        parts = token.split(b"/")
        if len(parts) > 3:
            return (f"face corner {show(token)} has {len(parts)} '/'-separated fields; a corner is "
                    "v, v/vt, v/vt/vn or v//vn")
        if not _INTEGER.fullmatch(parts[0]):    # also refuses int()'s "1_0" and " 1"
            return f"face vertex index {show(token)} is not an integer"
        vt = parts[1] if len(parts) > 1 and parts[1] else None
        if vt is not None and not _INTEGER.fullmatch(vt):
            return f"face texture coordinate index {show(token)} is not an integer"
        if texcoord_mode is not None and (vt is not None) != texcoord_mode[0]:
            has, where = ("has no", "has one") if texcoord_mode[0] else ("has a", "has none")
            return (f"face corner {show(token)} {has} texture coordinate index but the first face corner "
                    f"(line {texcoord_mode[1]}) {where}; write every corner as v/vt (or v/vt/vn), "
                    "or every corner without vt")
        for what, field, before, count, plural in (
                ("vertex", parts[0], v_before, n_vertices, "vertices"),
                ("texture coordinate", vt, vt_before, n_texcoords, "texture coordinates ('vt' lines)")):
            if field is None:
                continue
            digits = field.lstrip(b"+-").lstrip(b"0")
            if len(digits) > 19 or int(digits or b"0") >= INDEX_LIMIT:
                return f"face {what} index {show(field)} is out of range: the file has {count} {plural}"
            problem = _out_of_range(what, int(field), before, count, plural)
            if problem:
                return problem
    return None
