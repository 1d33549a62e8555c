"""Descriptors of clause 5.2 over their full ranges, and their errors."""
from __future__ import annotations

import pytest
from hypothesis import given, strategies as st

from famc.bitstream.bitio import MAX_UE, MAX_UE_PREFIX, BitReader, BitWriter
from famc.bitstream.errors import BitstreamError, TruncatedError

u_fields = st.integers(1, 64).flatmap(lambda n: st.tuples(st.just(n), st.integers(0, (1 << n) - 1)))


@given(st.lists(u_fields, min_size=1, max_size=20))
def test_u_round_trip(fields):
    w = BitWriter()
    for n, v in fields:
        w.u(v, n)
    total = sum(n for n, _ in fields)
    w.u(0, (-total) % 8)
    r = BitReader(w.to_bytes())
    assert [r.u(n, "x") for n, _ in fields] == [v for _, v in fields]


@given(st.lists(st.integers(0, MAX_UE), min_size=1, max_size=20),
       st.lists(st.integers(-(MAX_UE // 2), MAX_UE // 2), min_size=1, max_size=20))
def test_ue_se_round_trip(ues, ses):
    w = BitWriter()
    for v in ues:
        w.ue(v)
    for v in ses:
        w.se(v)
    w.u(0, (-w.pos) % 8)
    r = BitReader(w.to_bytes())
    assert [r.ue("a") for _ in ues] == ues
    assert [r.se("b") for _ in ses] == ses


def test_ue_known_codes():
    w = BitWriter()
    for v in (0, 1, 2, 3, 7):
        w.ue(v)
    w.u(0, (-w.pos) % 8)
    # 1 010 011 00100 0001000 -> H.264 Table 9-2
    assert format(int.from_bytes(w.to_bytes(), "big"), f"0{w.pos}b").startswith("1010011001000001000")


def test_se_mapping():
    w = BitWriter()
    for v in (0, 1, -1, 2, -2):
        w.se(v)
    w.u(0, (-w.pos) % 8)
    r = BitReader(w.to_bytes())
    assert [r.ue("k") for _ in range(5)] == [0, 1, 2, 3, 4]


def test_ue_prefix_bound():
    r = BitReader(bytes(8))
    with pytest.raises(BitstreamError, match="prefix too long") as exc:
        r.ue("num_vertices")
    assert exc.value.element == "num_vertices" and exc.value.bitpos == 0
    assert MAX_UE == (1 << (MAX_UE_PREFIX + 1)) - 2


def test_overread_names_element_and_position():
    r = BitReader(b"\xff")
    r.u(5, "a")
    with pytest.raises(TruncatedError) as exc:
        r.u(4, "level_idc")
    assert exc.value.element == "level_idc" and exc.value.bitpos == 5
    assert "level_idc" in str(exc.value) and "bit 5" in str(exc.value)


def test_truncated_ue_suffix():
    w = BitWriter()
    w.ue(1000)
    w.u(0, (-w.pos) % 8)
    data = w.to_bytes()
    with pytest.raises(TruncatedError):
        BitReader(data, 0, 12).ue("x")


def test_bytes_alignment_and_bounds():
    r = BitReader(b"abc")
    r.u(1, "x")
    with pytest.raises(BitstreamError, match="aligned"):
        r.bytes(1, "payload")
    r2 = BitReader(b"abc")
    with pytest.raises(TruncatedError):
        r2.bytes(4, "payload")
    assert r2.bytes(3, "payload") == b"abc"


def test_reader_window():
    r = BitReader(b"\x0f\xf0", 4, 12)
    assert r.remaining == 8 and r.u(8, "x") == 0xFF and r.remaining == 0


def test_writer_rejects_out_of_range():
    with pytest.raises(ValueError):
        BitWriter().ue(-1)
    with pytest.raises(ValueError):
        BitWriter().ue(MAX_UE + 1)
