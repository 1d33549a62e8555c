"""Seeded corruption of conformance streams: the decoder must decode or raise FamcError.

Mutations (clause 6 container aware): bit flips, byte insertions, byte
deletions, byte overwrites, and corruptions of a unit's ``unit_payload_size``
field.  :func:`without_crc` strips the CRCs first, so that mutations reach the
payload parsers instead of stopping at the container's checksum.  Every decode
is timed; an exception that is not a :class:`FamcError` is a decoder bug.
"""
from __future__ import annotations

import random
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

from famc.bitstream.errors import FamcError
from famc.bitstream.units import serialize_stream, split_units

MUTATIONS = ("bit_flip", "byte_insert", "byte_delete", "byte_overwrite", "payload_size")


def without_crc(data: bytes, keep_hashes: bool = True) -> bytes:
    """``data`` with every unit's CRC removed (and, unless ``keep_hashes``, its DECODED_HASH units)."""
    units = split_units(data)
    return serialize_stream([(u.unit_type, u.payload, False) for u in units
                             if keep_hashes or u.unit_type != 0x05])


def _size_fields(data: bytes) -> list[int]:
    """Byte offsets of every unit's ``unit_payload_size`` field of a valid stream."""
    return [u.bitpos // 8 + 2 for u in split_units(data)]


def mutate(data: bytes, rng: random.Random, kind: str, size_fields: list[int]) -> bytes:
    """One seeded mutation of ``kind`` (a member of :data:`MUTATIONS`)."""
    d = bytearray(data)
    if kind == "bit_flip":
        for _ in range(rng.choice((1, 1, 2, 3, 8))):
            p = rng.randrange(8 * len(d))
            d[p // 8] ^= 0x80 >> (p % 8)
    elif kind == "byte_insert":
        p = rng.randrange(len(d) + 1)
        d[p:p] = bytes(rng.randrange(256) for _ in range(rng.choice((1, 1, 2, 4))))
    elif kind == "byte_delete":
        p = rng.randrange(len(d))
        del d[p:p + rng.choice((1, 1, 2, 4))]
    elif kind == "byte_overwrite":
        p = rng.randrange(len(d))
        d[p] = rng.choice((0x00, 0xFF, 0x7F, 0x80, rng.randrange(256)))
    elif kind == "payload_size":
        at = rng.choice(size_fields)
        old = int.from_bytes(d[at:at + 4], "big")
        new = rng.choice((0, 1, old - 1, old + 1, old * 2, old + rng.randrange(1, 64),
                          max(old - rng.randrange(1, 64), 0), 0xFFFFFFFF, 0x7FFFFFFF,
                          rng.randrange(1 << 32)))
        d[at:at + 4] = (new & 0xFFFFFFFF).to_bytes(4, "big")
    else:
        raise ValueError(f"unknown mutation {kind!r}")
    return bytes(d)


@dataclass
class FuzzReport:
    """Outcomes of a fuzz run: counts per outcome and per mutation, slow cases, bugs."""
    outcomes: Counter = field(default_factory=Counter)      # decoded / rejected / other
    by_kind: Counter = field(default_factory=Counter)
    slow: list[tuple[str, float]] = field(default_factory=list)
    bugs: list[tuple[str, str, bytes]] = field(default_factory=list)   # (case, traceback, data)
    max_seconds: float = 0.0

    @property
    def tried(self) -> int:
        return sum(self.outcomes.values())

    def summary(self) -> str:
        o = self.outcomes
        return (f"tried {self.tried}: decoded {o['decoded']}, rejected {o['rejected']}, "
                f"other {o['other']}; slow {len(self.slow)}; slowest {self.max_seconds:.3f} s")


def run_case(decode: Callable[[bytes], object], data: bytes, case: str, report: FuzzReport,
             slow_seconds: float) -> None:
    """Decode ``data``; record decoded, rejected (FamcError) or other (a bug), and its time."""
    start = time.perf_counter()
    try:
        decode(data)
        outcome = "decoded"
    except FamcError:
        outcome = "rejected"
    except Exception:                     # noqa: BLE001  (any other exception is the bug we look for)
        outcome = "other"
        report.bugs.append((case, traceback.format_exc(limit=6), data))
    seconds = time.perf_counter() - start
    report.max_seconds = max(report.max_seconds, seconds)
    if seconds > slow_seconds:
        report.slow.append((case, seconds))
    report.outcomes[outcome] += 1


def truncations(decode: Callable[[bytes], object], streams: dict[str, bytes], report: FuzzReport,
                slow_seconds: float = 5.0) -> FuzzReport:
    """Every proper prefix of every stream (a truncated stream must be rejected)."""
    for name, data in streams.items():
        for n in range(len(data)):
            run_case(decode, data[:n], f"{name}[:{n}]", report, slow_seconds)
            report.by_kind["truncation"] += 1
    return report


def mutations(decode: Callable[[bytes], object], streams: dict[str, bytes], count: int, seed: int,
              report: FuzzReport, slow_seconds: float = 5.0) -> FuzzReport:
    """``count`` seeded mutations spread over ``streams`` and over :data:`MUTATIONS`."""
    rng = random.Random(seed)
    names = sorted(streams)
    fields_ = {n: _size_fields(streams[n]) for n in names}
    for i in range(count):
        name = names[i % len(names)]
        kind = MUTATIONS[(i // len(names)) % len(MUTATIONS)]
        data = mutate(streams[name], rng, kind, fields_[name])
        run_case(decode, data, f"{name} {kind} #{i} seed {seed}", report, slow_seconds)
        report.by_kind[kind] += 1
    return report


__all__ = ["FuzzReport", "MUTATIONS", "mutate", "mutations", "run_case", "truncations", "without_crc"]
