"""``ae(v)`` elements inside syntax structures: one CABAC block per payload (clause 9.1)."""
from __future__ import annotations

import random
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from famc.bitstream import BitstreamError, FamcError
from famc.bitstream.ae import EGk, FL, Flag, TU, UEGk
from famc.bitstream.bitio import BitReader, BitWriter
from famc.bitstream.syntax import SyntaxEngine, SyntaxReader, SyntaxTracer, SyntaxWriter

CTX = np.full(16, 64, dtype=np.uint8)   # equiprobable start, MPS = 1


@dataclass
class Demo:
    count: int = 0
    mode: int = 0
    flags: list = field(default_factory=list)
    small: list = field(default_factory=list)
    big: list = field(default_factory=list)
    signed: list = field(default_factory=list)


def demo(rw: SyntaxEngine, s: Demo) -> None:
    """Not registered: a structure exercising every binarisation of ae.py."""
    rw.ue(s, "count", 0, 64)
    rw.cabac_begin("demo_cabac", CTX)
    rw.ae(s, "mode", FL(3), 0, 7)
    for name, binar, lo, hi in (("flags", Flag(0), 0, 1), ("small", TU(6, 1, 3), 0, 6),
                                ("big", EGk(2), 0, 10**6), ("signed", UEGk(0, 8, 4, 4, True), -10**6, 10**6)):
        for i in rw.array(s, name, s.count):
            rw.ae(getattr(s, name), i, binar, lo, hi, name=name)
    rw.cabac_end("demo_cabac")


demos = st.integers(0, 40).flatmap(lambda n: st.builds(
    Demo, st.just(n), st.integers(0, 7),
    st.lists(st.integers(0, 1), min_size=n, max_size=n),
    st.lists(st.integers(0, 6), min_size=n, max_size=n),
    st.lists(st.integers(0, 10**6), min_size=n, max_size=n),
    st.lists(st.integers(-10**6, 10**6), min_size=n, max_size=n)))


def write(s: Demo) -> bytes:
    w = SyntaxWriter(BitWriter())
    demo(w, s)
    return w.w.to_bytes()


def read(data: bytes, engine=SyntaxReader) -> Demo:
    s = Demo()
    demo(engine(BitReader(data)), s)
    return s


@settings(max_examples=80)
@given(demos)
def test_ae_round_trip(s):
    data = write(s)
    assert read(data) == s
    assert write(read(data)) == data


def test_tracer_lists_ae_elements():
    s = Demo(2, 5, [1, 0], [3, 6], [0, 99], [-4, 7])
    tracer = SyntaxTracer(BitReader(write(s)))
    demo(tracer, Demo())
    names = [line.element for line in tracer.lines]
    assert "demo_cabac" in names and "signed[1]" in names and "mode" in names


def test_writer_range_check():
    with pytest.raises(BitstreamError, match="small"):
        write(Demo(1, 0, [0], [7], [0], [0]))


def test_corruption_and_truncation_raise_famc_errors():
    s = Demo(30, 3, [1] * 30, list(range(6)) * 5, list(range(30)), list(range(-15, 15)))
    data = write(s)
    for n in range(len(data)):
        with pytest.raises(FamcError):
            read(data[:n])
    rng = random.Random(7)
    rejected = 0
    for _ in range(300):
        buf = bytearray(data)
        buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
        try:
            read(bytes(buf))
        except FamcError:
            rejected += 1
    assert rejected > 0
