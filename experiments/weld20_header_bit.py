"""Re-serialise a stream with vertex_copies_flag 1 and polygon_diagonals_flag 1 (c20, c22) for the
header in which welded_faces_flag is present whenever vertex_copies_flag is 1 (docs/mesh.md
7.2.1), without re-encoding it.

Such a header gains one bit, welded_faces_flag 0 after vertex_order_flag.  The fixed-length
part of the MESH unit then runs one bit longer, which the first byte alignment after it absorbs
(c20: two alignment bits before material_header( )'s names; c22: four before the CABAC block),
so the payload keeps its size and the CABAC block its bytes; only the bits in between shift and
the unit's CRC changes.  Every other unit is copied as it is.  The bit positions come from the
old decoder's trace:

    python experiments/weld20_header_bit.py OLD.famc NEW.famc /work/wt-base11/.venv/bin/famc-trace

Checked here: the bytes from the first alignment on are unchanged; ``python -m famc.conformance``
then decodes the new stream to the recorded output hash, and the new encoder regenerates it
byte for byte (``--regenerate``).
"""
from __future__ import annotations

import re
import subprocess
import sys

from famc.bitstream.units import UnitType, serialize_stream, split_units


def mesh_positions(old_trace: str, stream: str) -> tuple[int, int]:
    """(payload bit after vertex_order_flag, payload bit of the first alignment_zero_bit after it)
    in the MESH unit, from the old decoder's trace."""
    lines = subprocess.run([old_trace, stream], capture_output=True, text=True, check=True).stdout.splitlines()
    start = next(i for i, l in enumerate(lines) if l.startswith("# unit") and "MESH" in l)
    rows = [re.match(r"\s*(\d+) (\S+)", l) for l in lines[start + 1:]]
    rows = [(int(m.group(1)), m.group(2)) for m in rows if m]
    payload = next(p for p, n in rows if n == "unit_payload_size") + 32
    order = next(p for p, n in rows if n == "vertex_order_flag")
    align = next(p for p, n in rows if n == "alignment_zero_bit" and p > order)
    return order + 1 - payload, align - payload


def patched(payload: bytes, after_order: int, alignment: int) -> bytes:
    bits = "".join(f"{b:08b}" for b in payload)
    assert bits[alignment] == "0"
    bits = bits[:after_order] + "0" + bits[after_order:alignment] + bits[alignment + 1:]
    assert len(bits) == 8 * len(payload)
    out = int(bits, 2).to_bytes(len(payload), "big")
    aligned = (alignment + 7) // 8
    assert out[aligned:] == payload[aligned:], "the bytes after the alignment must not move"
    return out


def main(src: str, dst: str, old_trace: str) -> None:
    after_order, alignment = mesh_positions(old_trace, src)
    units = split_units(open(src, "rb").read())
    rows = [(u.unit_type, patched(u.payload, after_order, alignment) if u.unit_type == UnitType.MESH
             else u.payload, u.crc_present) for u in units]
    data = serialize_stream(rows)
    with open(dst, "wb") as f:
        f.write(data)
    print(f"{dst}: {len(data)} bytes (welded_faces_flag inserted at MESH payload bit {after_order})")


if __name__ == "__main__":
    main(*sys.argv[1:4])
