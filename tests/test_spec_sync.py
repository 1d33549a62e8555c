"""The syntax tables of docs/ and the syntax code are the same thing."""
from __future__ import annotations

from pathlib import Path

from famc.conformance import spec
from famc.bitstream.syntax import STRUCTURES

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_docs_tables_match_code():
    spec.load_all_structures()
    problems = spec.check(sorted(DOCS.glob("*.md")))
    assert problems == []


def test_every_element_has_a_descriptor_and_a_range():
    spec.load_all_structures()
    for name, fn in STRUCTURES.items():
        for row in spec.structure_rows(fn):
            if row.element:
                assert row.descriptor, (name, row.element)
                assert row.legal, (name, row.element)


def test_check_detects_a_stale_table(tmp_path):
    spec.load_all_structures()
    text = (DOCS / "bitstream.md").read_text(encoding="utf-8")
    stale = text.replace("| &nbsp;&nbsp;&nbsp;&nbsp;num_faces | ue(v) |", "| &nbsp;&nbsp;&nbsp;&nbsp;num_faces | u(16) |")
    assert stale != text
    path = tmp_path / "bitstream.md"
    path.write_text(stale, encoding="utf-8")
    assert any("differ" in p for p in spec.check([path]))


def test_check_detects_a_stale_stream_table(tmp_path):
    """docs/conformance.md's stream table is generated from the streams (issue 17, defect 9)."""
    text = (DOCS / "conformance.md").read_text(encoding="utf-8")
    size = (spec_streams() / "famc_c01_single_triangle.famc").stat().st_size
    row = f"| `famc_c01_single_triangle` | {size} |"
    assert row in text
    path = tmp_path / "conformance.md"
    path.write_text(text.replace(row, f"| `famc_c01_single_triangle` | {size - 2} |"), encoding="utf-8")
    spec.load_all_structures()
    assert any("differ" in p for p in spec.check([path]))


def test_stream_table_lists_every_stream_with_its_description():
    from famc.conformance.generate import SUITE
    table = spec.render_streams()
    for s in SUITE:
        assert f"| `{s.name}` |" in table
        assert s.purpose in table and all(f in table for f in s.features), s.name


def spec_streams():
    from famc.conformance.runner import package_streams
    return package_streams()


def test_tables_print_no_python():
    """Defect 6: values and specification names, never module constants or attribute paths."""
    spec.load_all_structures()
    for name in STRUCTURES:
        block = spec.render(name)
        for python in ("int(", "max(", "min(", "level.", "ctx.", "MAX_", "MD5_BYTES", "HashScope",
                       "Profile", "FAMC_", "FLOAT32", "//"):
            assert python not in block, (name, python)
    assert "| `segment_frames` | 1 .. Min(MaxSegmentFrames, num_frames, Floor(MaxSegmentSamples ÷ num_vertices)) |" \
        in spec.render("sequence_header")
    assert "| `residual_qstep` | 1 .. 65535 |" in spec.render("animation_segment")
    assert "if (hash_scope == 1) {" in spec.render("decoded_hash")


def test_payload_tables_end_as_the_decoder_reads():
    """Defect 4: every payload is its structure then byte_alignment( ) (6.3); the table shows it
    unless the payload ends with a CABAC block, and the decoder reads those bits."""
    from famc.bitstream.stream import PAYLOAD_SYNTAX, parse_stream
    spec.load_all_structures()
    for fn, _ in PAYLOAD_SYNTAX.values():
        rows = [r.syntax for r in spec.structure_rows(fn)]
        assert rows[-2].startswith("end_of_cabac_block_bin") or rows[-2].startswith("byte_alignment( )"), \
            (fn.syntax_name, rows[-2])
    data = (spec_streams() / "famc_c01_single_triangle.famc").read_bytes()
    header = parse_stream(data, trace=True).traces[0]
    assert header[-1].element == "alignment_zero_bit"    # 39 bits of elements, then 1 padding bit


def test_numbers_stated_in_the_text_match_the_code():
    """Counts and limits that the prose states (not a generated table) follow the code."""
    from famc.bitstream import limits
    from famc.bitstream.mesh import MESH_PRE_CTX_STATE
    from famc.bitstream.segment import RESIDUALS, SEGMENT_PRE_CTX_STATE, TRANSFORMS
    t, r = TRANSFORMS.num_contexts, RESIDUALS.num_contexts
    assert TRANSFORMS.ctx_base == 0 and RESIDUALS.ctx_base == t and len(SEGMENT_PRE_CTX_STATE) == t + r
    text = {name: (DOCS / name).read_text(encoding="utf-8")
            for name in ("bitstream.md", "residuals.md", "transforms.md", "mesh.md")}
    for doc, stated in {
        "bitstream.md": [f"one CABAC block with {t + r} context variables", f"ctxIdx 0 to {t - 1}",
                         f"ctxIdx {t} to {t + r - 1}", f"its ctxBase is {t}",
                         f"`residual_qstep` 1 … {limits.MAX_RESIDUAL_QSTEP}",
                         f"`transform_linear_bits` 0 … {limits.MAX_LINEAR_BITS}",
                         f"`transform_translation_bits` 0 … {limits.MAX_TRANSLATION_BITS}",
                         f"`weight_bits` 0 … {limits.MAX_WEIGHT_BITS}"],
        "residuals.md": [f"ctxBase = {t}", f"the {t} context variables of `segment_transforms( )`",
                         f"{r} context\nvariables in all, offsets 0 … {r - 1}, ctxIdx {t} … {t + r - 1}",
                         f"residual_qstep ≤ {limits.MAX_RESIDUAL_QSTEP}", f"|level| ≤ 2^{limits.LEVEL_BITS} − 1"],
        "transforms.md": [f"{t} context variables, ctxIdx ctxBase … ctxBase + {t - 1}"],
        "mesh.md": [f"{len(MESH_PRE_CTX_STATE)} context variables"],
    }.items():
        for phrase in stated:
            assert phrase in text[doc], (doc, phrase)


def test_check_detects_a_stale_bulk_table(tmp_path):
    """The bulk structures' tables are rendered from famc.conformance.bulk_syntax, which
    tests/test_bulk_syntax.py checks against the walks' traces."""
    spec.load_all_structures()
    text = (DOCS / "residuals.md").read_text(encoding="utf-8")
    row = "**coeff_gt1_flag**[ k ][ v ][ c ] | ae(v) |"
    assert row in text
    path = tmp_path / "residuals.md"
    path.write_text(text.replace(row, "**coeff_gt2_flag**[ k ][ v ][ c ] | ae(v) |"), encoding="utf-8")
    assert any("differ" in p for p in spec.check([path]))
    path.write_text(text.replace("<!-- walk: segment_residuals -->", "<!-- walk: segment_levels -->"),
                    encoding="utf-8")
    assert any("undescribed bulk structure 'segment_levels'" in p for p in spec.check([path]))
